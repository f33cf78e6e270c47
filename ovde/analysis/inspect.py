"""What a run's critics believe: the numbers behind the paper's uncertainty figures, from a
checkpoint (docs/inspect.md).

* ``actions`` (Fig. 3c): at one state, for a set of actions, the quantities of Algorithm 1
  at (state, action): sigma_epistemic and sigma_aleatoric (Eqs. 11-12), Phi (Eq. 13 or 14), m
  (Eq. 15) and the exploration objective of Eq. 9, and DOAC's Q_UB with the std over the
  critics' expected values (Appendix D.2). Computed by ``ovde.ovd_math.ovd_terms`` and
  ``ovde.oac_math.oac_upper_bound``, the functions the explorers call, so at a = tanh(mu_T)
  they are the explorers' own diagnostics.
* ``uncertainty-map`` (Fig. 7d-f): the same at the policy's mean action tanh(mu_T(s)) over a
  grid of states spanning the env's 2-D position.
* ``visits`` (Fig. 7a-c): the state-visit heatmap of a window of env steps, from the run's
  ``ovde.callbacks.VisitWindows``.

The numbers are pure functions of a critic, an actor and states (``action_values``,
``uncertainty_map``); ``load_run`` builds the run's learner from its config and a checkpoint,
without a Trainer. The figures are drawn by ``ovde.analysis.inspect_draw`` (Matplotlib's
``Figure`` and the Agg canvas, never pyplot's global state) as PNG and PDF, the numbers as CSV.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ovde.analysis.inspect_draw import COLUMNS, plot_actions, plot_map, plot_visits
from ovde.callbacks import StateVisits, VisitWindows, position_spec
from ovde.checkpoint import find_checkpoint, find_run_checkpoint, load_checkpoint
from ovde.config import Config, ConfigError, OACConfig, OVDConfig
from ovde.registry import components

FIGURES: tuple[str, ...] = ("actions", "uncertainty-map", "visits")

COMPASS: tuple[tuple[str, float], ...] = (("east", 0.0), ("north", 0.5), ("west", 1.0),
                                          ("south", -0.5))
"""GridChaos's four compass moves (Fig. 3c) as the angle component a0 of the action: the move's
angle is pi * a0 (east 0, north pi/2, west pi, south -pi/2)."""
COMPASS_DISTANCE = 0.0
"""The distance component a1 of the compass moves: max_move * (a1 + 1) / 2 = half the longest
move (0.1 on the default map, one agent base): the middle of the distance range, away from
the action box's edge."""
PERTURBATION = 0.5
"""Envs without compass moves (MuJoCo): the actions are the policy's mean action tanh(mu_T)
and, for each action dimension j, that action with 0.5 added to and subtracted from a_j
(clipped to [-1, 1]): 1 + 2 A actions."""
MAP_GRID = 50
"""Cells per axis of the uncertainty map: the state-visit grid's (``callbacks.VISIT_BINS``),
so the maps and the heatmaps share their cells."""

CriticFn = Callable[[Tensor, Tensor], Tensor]
ActorFn = Callable[[Tensor], tuple[Tensor, Tensor]]


# -- the numbers ------------------------------------------------------------------------------
def z_bar_noise(k_samples: int, seed: int = 0, dtype: torch.dtype = torch.float32
                ) -> Tensor | None:
    """[1, K] standard-normal draws for K > 1 z-bar samples (None for K = 1), from a generator
    seeded with ``seed``: the same draws for every state and action, so that the bars and
    maps differ only by them (the explorer draws fresh ones each step)."""
    if k_samples <= 1:
        return None
    gen = torch.Generator().manual_seed(int(seed))
    return torch.randn((1, k_samples), generator=gen, dtype=dtype)


def inspectable() -> dict[str, Any]:
    """The registered explorers with an inspection hook (``register_explorer(...,
    inspect=...)``), by name: OVD's and OAC's are built in."""
    return {n: e for n, e in components("explorer").items() if e.inspect is not None}


def extension_settings(config: Config) -> dict[str, Any]:
    """The settings of the inspectable explorers that live in ``config.extensions``, by
    explorer name, read as their config classes (the hooks of the others get none)."""
    from ovde.trainer import component_settings

    return {n: component_settings(config, e.config_key, e.config_cls)
            for n, e in inspectable().items()
            if e.config_key is not None and e.config_key in config.extensions}


def action_values(critic: CriticFn, obs: Tensor, actions: Tensor, ovd: OVDConfig,
                  oac: OACConfig, noise: Tensor | None = None, *,
                  settings: dict[str, Any] | None = None) -> dict[str, Tensor]:
    """Every inspectable explorer's columns (``COLUMNS``: OVD's, then OAC's) at each
    (obs[b], actions[b]), from one call of the critic through each registered hook.

    Args:
        critic: ``(obs [B, O], action [B, A]) -> quantiles [B, E, N]``, actions in the
            critic's own units (the learner's: [-1, 1]^A).
        obs: [B, O]. actions: [B, A].
        ovd, oac: the run's settings (beta, C, Z^pi form, guards; beta_UB).
        noise: [B, K] or [1, K] (broadcast) z-bar draws for K > 1, or None (K = 1).
        settings: the settings of other inspectable explorers, by name (an extension's
            hook runs only when its settings are given).

    Returns:
        ``{column: [B]}`` detached, float64 on the CPU.
    """
    if obs.dim() != 2 or actions.dim() != 2 or obs.shape[0] != actions.shape[0]:
        raise ValueError(f"obs must be [B, O] and actions [B, A]; got {tuple(obs.shape)} and "
                         f"{tuple(actions.shape)}")
    given = {"ovd": ovd, "oac": oac, **(settings or {})}
    out: dict[str, Tensor] = {}
    with torch.no_grad():
        q = critic(obs, actions)
        for name, entry in inspectable().items():
            if name in given:
                out.update(entry.inspect(q, given[name], noise))
    missing = [c for c in COLUMNS if c not in out]
    if missing:
        raise ConfigError(f"ovde inspect: no registered explorer gives {missing[0]!r} (an "
                          "explorer is inspectable when it registers an inspection hook, "
                          "register_explorer(..., inspect=...); inspectable: "
                          f"{', '.join(inspectable()) or 'none'})")
    ordered = {**{c: out[c] for c in COLUMNS}, **out}  # the figures' columns first
    return {k: v.detach().to("cpu", torch.float64) for k, v in ordered.items()}


def policy_mean_action(actor: ActorFn, obs: Tensor) -> Tensor:
    """tanh(mu_T(s)) [B, A]: the action at which the explorers evaluate the critics."""
    with torch.no_grad():
        mean, _ = actor(obs)
    return torch.tanh(mean)


@dataclass
class MapData:
    """An uncertainty map: ``values[k][ix, iy]`` at the state with position (xs[ix], ys[iy])."""

    xs: np.ndarray
    ys: np.ndarray
    states: np.ndarray
    """[n, n, O] the states."""
    actions: np.ndarray
    """[n, n, A] the policy's mean action at each."""
    values: dict[str, np.ndarray]
    """``COLUMNS`` and ``ratio`` = sigma_epistemic / sigma_aleatoric, each [n, n]."""


def grid_states(reference: np.ndarray, dims: tuple[int, int],
                bounds: tuple[tuple[float, float], tuple[float, float]], n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xs [n], ys [n], states [n, n, O]): the centres of an n x n grid over ``bounds`` in the
    observation entries ``dims``; every other entry is ``reference``'s."""
    (x0, x1), (y0, y1) = bounds
    xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    states = np.broadcast_to(np.asarray(reference, dtype=np.float64),
                             (n, n, len(reference))).copy()
    states[:, :, dims[0]] = xs[:, None]
    states[:, :, dims[1]] = ys[None, :]
    return xs, ys, states


def uncertainty_map(critic: CriticFn, actor: ActorFn, reference: np.ndarray,
                    dims: tuple[int, int],
                    bounds: tuple[tuple[float, float], tuple[float, float]], ovd: OVDConfig,
                    oac: OACConfig, n: int = MAP_GRID, noise: Tensor | None = None,
                    dtype: torch.dtype = torch.float32, *,
                    settings: dict[str, Any] | None = None) -> MapData:
    """Fig. 7d-f: ``action_values`` at (s, tanh(mu_T(s))) for the states of ``grid_states``,
    all in one batched call of the actor and one of the critic."""
    if n < 1:
        raise ConfigError(f"--grid {n}: must be >= 1")
    xs, ys, states = grid_states(reference, dims, bounds, n)
    obs = torch.as_tensor(states.reshape(n * n, -1), dtype=dtype)
    actions = policy_mean_action(actor, obs)
    vals = action_values(critic, obs, actions, ovd, oac, noise, settings=settings)
    vals["ratio"] = vals["sigma_epistemic"] / vals["sigma_aleatoric"]
    return MapData(xs, ys, states, actions.to(torch.float64).numpy().reshape(n, n, -1),
                   {k: v.numpy().reshape(n, n) for k, v in vals.items()})


def compass_actions(distance: float = COMPASS_DISTANCE) -> tuple[list[str], np.ndarray]:
    """GridChaos's four compass moves (``COMPASS``): labels and actions [4, 2]."""
    return ([name for name, _ in COMPASS],
            np.array([[a0, distance] for _, a0 in COMPASS], dtype=np.float64))


def perturbed_actions(mean_action: np.ndarray, delta: float = PERTURBATION
                      ) -> tuple[list[str], np.ndarray]:
    """The policy's mean action and, per dimension j, it with a_j +/- delta (clipped to
    [-1, 1]): labels ``mean``, ``a0+0.5``, ``a0-0.5``, ... and actions [1 + 2 A, A]."""
    a = np.asarray(mean_action, dtype=np.float64)
    labels, rows = ["mean"], [a.copy()]
    for j in range(a.shape[0]):
        for sign in (1.0, -1.0):
            b = a.copy()
            b[j] = float(np.clip(b[j] + sign * delta, -1.0, 1.0))
            labels.append(f"a{j}{'+' if sign > 0 else '-'}{delta:g}")
            rows.append(b)
    return labels, np.stack(rows)


# -- a run ------------------------------------------------------------------------------------
@dataclass
class LoadedRun:
    """A run's config and learner restored from one checkpoint (on the CPU), and its env."""

    run_dir: Path
    config: Config
    checkpoint: Path
    env_steps: int
    epoch: int
    learner: Any
    env: Any
    state: dict[str, Any]
    """The whole checkpoint (``Trainer.state_dict``)."""

    @property
    def obs_dim(self) -> int:
        return int(self.env.observation_space.shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.env.action_space.shape[0])

    @property
    def critic(self) -> CriticFn:
        return self.learner.critic_fn  # type: ignore[no-any-return]

    @property
    def actor(self) -> ActorFn:
        return self.learner.actor  # type: ignore[no-any-return]

    def title(self, what: str) -> str:
        c = self.config
        return (f"{self.run_dir.name}: {c.algo} on {c.env_id}, seed {c.seed}, env step "
                f"{self.env_steps} (epoch {self.epoch})\n{what}")

    def z_noise(self, seed: int = 0) -> Tensor | None:
        return z_bar_noise(self.config.ovd.k_samples, seed)

    def explorer(self) -> Any:
        """The run's explorer, built through the registry as its Trainer built it, with the
        checkpoint's explorer state (RND's networks; OVD's z-bar draws go on from the run's
        explore stream where the checkpoint left it, so a given checkpoint always gives the
        same draws). ``.behaviour_mean(obs, pre_tanh_mean, std, critic)`` gives mu_E. Built
        eager (``ovd.compile`` off: compiling changes only the speed)."""
        from ovde.registry import BuildContext, get_algorithm
        from ovde.trainer import build_component

        config = dataclasses.replace(self.config,
                                     ovd=dataclasses.replace(self.config.ovd, compile=False))
        ctx = BuildContext(config, self.obs_dim, self.act_dim, "cpu",
                           torch.Generator().manual_seed(0))
        ex = build_component("explorer", get_algorithm(config.algo).explorer, config, ctx)
        ex.load_state_dict(self.state["explorer"])
        return ex

    def visit_windows(self) -> VisitWindows:
        """The state visits recorded up to this checkpoint; ConfigError if the env has no
        2-D position (then the run kept none)."""
        spec = position_spec(self.env)
        state = self.state.get("callbacks", {}).get("StateVisits")
        if spec is None or state is None:
            raise ConfigError(f"--figure visits: env {self.config.env_id!r} has no 2-D "
                              "position (position_dims / position_bounds, docs/envs.md), so "
                              "the run kept no state visits")
        (x0, x1), (y0, y1) = spec[1]
        return StateVisits.windows_from_state(state, (x0, x1, y0, y1))


def load_run(run_dir: str | Path, checkpoint: int | None = None) -> LoadedRun:
    """The run's learner from its newest checkpoint, or the newest or kept one written at env
    step ``checkpoint``; ConfigError / CheckpointError (one line) for a directory that is not
    a run or a step that has no checkpoint."""
    from ovde.registry import BuildContext, get_algorithm
    from ovde.trainer import build_component, checkpoint_config, make_env

    path = Path(run_dir)
    ck_path, manifest = find_run_checkpoint(path, checkpoint)
    state = load_checkpoint(ck_path, manifest)
    config = dataclasses.replace(checkpoint_config(state), device="cpu")
    env = make_env(config)
    obs_dim = int(env.observation_space.shape[0])  # type: ignore[index]
    act_dim = int(env.action_space.shape[0])  # type: ignore[index]
    ctx = BuildContext(config, obs_dim, act_dim, "cpu", torch.Generator().manual_seed(0))
    learner = build_component("learner", get_algorithm(config.algo).learner, config, ctx)
    learner.load_state_dict(state["learner"])
    meta = json.loads(state["meta"])
    return LoadedRun(path, config, ck_path, int(meta["env_steps"]), int(meta["epoch"]),
                     learner, env, state)


def checkpointed_runs(study: str | Path) -> list[Path]:
    """The finished runs below ``study`` that still have a checkpoint, sorted: every
    ``.../runs/<name>/`` with a ``summary.json`` and a ``checkpoints/latest.json`` manifest.
    ``study`` is one sweep directory or a folder of sweeps (at any depth); a run's checkpoints
    stay on the machine that ran it (they are never committed), so a study's committed copy
    has none. The study scripts that read checkpoints (``studies/by_region.py``,
    ``studies/shift_direction.py``, ``studies/eval_stream.py``, ``studies/buffer_actions.py``)
    find their runs with this."""
    from ovde.checkpoint import MANIFEST

    return sorted(s.parent for s in Path(study).rglob("runs/*/summary.json")
                  if (s.parent / "checkpoints" / MANIFEST).is_file())


def replay_in_time_order(replay: dict[str, Any]) -> dict[str, np.ndarray]:
    """A checkpoint's replay buffer (``state["replay"]``) as numpy arrays in the order the steps
    were taken, oldest first (a full buffer starts at its write position ``pos``), with
    ``episode_end``: True where a step is its episode's last. That is where it terminated or
    where the next stored step does not start from its ``next_obs`` (a time-limit reset); the
    newest step counts as an end."""
    n = int(replay["size"])
    start = int(replay["pos"]) if n == replay["obs"].shape[0] else 0
    order = (start + np.arange(n)) % n
    out = {k: replay[k][:n].to(torch.float64).numpy()[order]
           for k in ("obs", "action", "reward", "next_obs", "terminated")}
    end = out["terminated"] > 0.5
    if n > 1:
        end[:-1] |= np.any(out["next_obs"][:-1] != out["obs"][1:], axis=1)
    end[-1:] = True
    out["episode_end"] = end
    return out


def region_stays(region: np.ndarray, episode_end: np.ndarray, regions: Sequence[int]
                 ) -> dict[int, float]:
    """Mean length, in steps, of a stay in each region: a maximal run of consecutive steps of
    one episode in that region (``region``: per step in time order, shape (T,); ``episode_end``:
    (T,), True at each episode's last step). NaN for a region never entered. How long a
    region holds says whether its noise can show in the return distribution. A return
    discounted by gamma sums about 1 / (1 - gamma) steps, and a stay much shorter than that
    mixes the regions' noise into every state's return."""
    region = np.asarray(region)
    episode_end = np.asarray(episode_end, dtype=bool)
    if region.shape != episode_end.shape or region.ndim != 1:
        raise ValueError(f"region {region.shape} and episode_end {episode_end.shape} must be "
                         "the same (T,)")
    if region.size == 0:
        return {int(r): math.nan for r in regions}
    new_stay = np.ones(region.shape, dtype=bool)
    new_stay[1:] = (region[1:] != region[:-1]) | episode_end[:-1]
    starts = np.flatnonzero(new_stay)
    lengths = np.diff(np.append(starts, region.size))
    which = region[starts]
    return {int(r): float(lengths[which == r].mean()) if np.any(which == r) else math.nan
            for r in regions}


def default_state(run: LoadedRun) -> np.ndarray:
    """The state the ``actions`` figure uses without ``--state``: on GridChaos the centre of
    the start rectangle (``(start_low + start_high) / 2``, (-0.7, 0.0) by default); on any
    other env the first observation of ``env.reset(seed=config.seed)``, the training env's
    first state."""
    u = run.env.unwrapped
    if hasattr(u, "start_low") and hasattr(u, "start_high"):
        return 0.5 * (np.asarray(u.start_low, np.float64) + np.asarray(u.start_high, np.float64))
    obs, _ = run.env.reset(seed=run.config.seed)
    return np.asarray(obs, dtype=np.float64)


def parse_vector(text: str, size: int, what: str) -> np.ndarray:
    """``"x,y,..."`` as a float vector of ``size`` entries; ConfigError otherwise."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected comma-separated numbers") from None
    if len(values) != size:
        raise ConfigError(f"{what} {text!r}: the env needs {size} entries; got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{what} {text!r}: entries must be finite")
    return np.array(values, dtype=np.float64)


def parse_actions(text: str, act_dim: int) -> np.ndarray:
    """``"a0,a1;a0,a1;..."``: action vectors in [-1, 1]^A separated by ``;``."""
    rows = [parse_vector(part, act_dim, "--actions") for part in text.split(";") if part.strip()]
    if not rows:
        raise ConfigError(f"--actions {text!r}: no action given")
    actions = np.stack(rows)
    if np.any(np.abs(actions) > 1.0):
        raise ConfigError(f"--actions {text!r}: actions are in [-1, 1]^{act_dim} (the learner's "
                          "units; the env's box is scaled from them)")
    return actions


@dataclass
class ActionsData:
    """The ``actions`` figure's numbers: ``values[k][j]`` at (state, actions[j])."""

    state: np.ndarray
    labels: list[str]
    actions: np.ndarray
    values: dict[str, np.ndarray]


def actions_data(run: LoadedRun, state: np.ndarray | None = None,
                 actions: np.ndarray | None = None, perturbation: float = PERTURBATION,
                 seed: int = 0) -> ActionsData:
    """``action_values`` of the run's critics at one state (``default_state`` unless given)
    for ``actions`` (labels ``#1``, ``#2``, ...), else GridChaos's compass moves, else the
    perturbations of the policy's mean action (``perturbed_actions``)."""
    s = default_state(run) if state is None else np.asarray(state, dtype=np.float64)
    if s.shape != (run.obs_dim,):
        raise ConfigError(f"--state: the env's observation has {run.obs_dim} entries; got "
                          f"{s.size}")
    obs1 = torch.as_tensor(s[None], dtype=torch.float32)
    if actions is not None:
        acts = np.asarray(actions, dtype=np.float64)
        if acts.ndim != 2 or acts.shape[1] != run.act_dim:
            raise ConfigError(f"--actions: the env's actions have {run.act_dim} entries; got "
                              f"shape {acts.shape}")
        labels = [f"#{i + 1}" for i in range(acts.shape[0])]
    elif _is_grid_chaos(run.env):
        labels, acts = compass_actions()
    else:
        mean = policy_mean_action(run.actor, obs1)[0].to(torch.float64).numpy()
        labels, acts = perturbed_actions(mean, perturbation)
    obs = obs1.expand(acts.shape[0], -1)
    vals = action_values(run.critic, obs, torch.as_tensor(acts, dtype=torch.float32),
                         run.config.ovd, run.config.oac, run.z_noise(seed),
                         settings=extension_settings(run.config))
    return ActionsData(s, labels, acts, {k: v.numpy() for k, v in vals.items()})


def map_data(run: LoadedRun, state: np.ndarray | None = None, n: int = MAP_GRID,
             seed: int = 0) -> MapData:
    """``uncertainty_map`` of the run over its env's 2-D position; the other observation
    entries from ``state`` (``default_state`` unless given). ConfigError for an env without a
    2-D position."""
    spec = position_spec(run.env)
    if spec is None:
        raise ConfigError(f"--figure uncertainty-map: env {run.config.env_id!r} has no 2-D "
                          "position to map (position_dims / position_bounds, docs/envs.md; "
                          "ovde.envs.wrappers.PositionObservation adds them)")
    ref = default_state(run) if state is None else np.asarray(state, dtype=np.float64)
    if ref.shape != (run.obs_dim,):
        raise ConfigError(f"--state: the env's observation has {run.obs_dim} entries; got "
                          f"{ref.size}")
    (x0, x1), (y0, y1) = spec[1]
    return uncertainty_map(run.critic, run.actor, ref, spec[0], ((x0, x1), (y0, y1)),
                           run.config.ovd, run.config.oac, n, run.z_noise(seed),
                           settings=extension_settings(run.config))


def _is_grid_chaos(env: Any) -> bool:
    from ovde.envs.grid_chaos import GridChaos

    return isinstance(env.unwrapped, GridChaos)


def window_bounds(windows: VisitWindows, start: int | None, stop: int | None
                  ) -> tuple[int, int]:
    """``--from`` / ``--to`` with their defaults: 0 and the last recorded step."""
    return (0 if start is None else int(start),
            windows.env_steps if stop is None else int(stop))


def run_visit_windows(run_dir: Path) -> tuple[VisitWindows, dict[str, Any]]:
    """A run directory's visit windows and flattened-enough config (algo, env_id, seed):
    ``state_visits_windows.npz`` of a finished run, else its newest checkpoint's. Reads no
    networks."""
    from ovde.config import read_yaml_file

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.yaml"
    cfg = read_yaml_file(cfg_path, str(cfg_path)) if cfg_path.is_file() else {}
    npz = run_dir / "state_visits_windows.npz"
    if npz.is_file():
        with np.load(npz, allow_pickle=False) as a:
            return VisitWindows.from_arrays(a), cfg
    whole = run_dir / "state_visits.npy"
    if whole.is_file() and not (run_dir / "checkpoints" / "latest.json").is_file():
        # A finished run kept without checkpoints (e.g. committed study results) or written
        # before visit windows existed: its whole-run heatmap is the one window.
        import torch

        counts = np.load(whole, allow_pickle=False)
        return StateVisits.windows_from_state({"counts": torch.from_numpy(counts)}), cfg
    path, manifest = find_checkpoint(run_dir / "checkpoints")
    state = load_checkpoint(path, manifest).get("callbacks", {}).get("StateVisits")
    if state is None:
        raise ConfigError(f"{run_dir}: the run kept no state visits (its env "
                          f"{cfg.get('env_id')!r} has no 2-D position)")
    return StateVisits.windows_from_state(state), cfg


def inspect_run(run_dir: str | Path, figure: str, out_dir: str | Path | None = None, *,
                checkpoint: int | None = None, state: str | None = None,
                actions: str | None = None, start: int | None = None, stop: int | None = None,
                perturbation: float = PERTURBATION, grid: int = MAP_GRID,
                seed: int = 0) -> list[Path]:
    """``ovde inspect``: draw ``figure`` of a run into ``out_dir`` (default: inspect/<run name>
    in the current directory):
    ``actions_step<N>``, ``uncertainty_map_step<N>`` or ``visits_<from>-<to>``, each .png,
    .pdf and .csv. ``state`` and ``actions`` are the command line's text."""
    from ovde.analysis.tables import check_choice

    check_choice("--figure", figure, FIGURES)
    if grid < 1:
        raise ConfigError(f"--grid {grid}: must be >= 1")
    if not (perturbation > 0 and math.isfinite(perturbation)):
        raise ConfigError(f"--perturbation {perturbation}: must be > 0")
    if figure != "visits" and (start is not None or stop is not None):
        raise ConfigError("--from / --to: only for --figure visits")
    run = load_run(run_dir, checkpoint)
    out = (Path(out_dir) if out_dir is not None  # never into the run directory itself
           else Path("inspect", run.run_dir.resolve().name))
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    s = parse_vector(state, run.obs_dim, "--state") if state is not None else None
    if figure == "actions":
        acts = parse_actions(actions, run.act_dim) if actions is not None else None
        data = actions_data(run, s, acts, perturbation, seed)
        return plot_actions(data, out / f"actions_step{run.env_steps}",
                            run.title("per-action uncertainty and exploration objective "
                                      "(Fig. 3c)"))
    if actions is not None:
        raise ConfigError("--actions: only for --figure actions")
    if figure == "uncertainty-map":
        m = map_data(run, s, grid, seed)
        return plot_map(m, out / f"uncertainty_map_step{run.env_steps}",
                        run.title("at the policy's mean action tanh(mu_T(s)) (Fig. 7d-f)"),
                        run.env.unwrapped)
    windows = run.visit_windows()
    a, b = window_bounds(windows, start, stop)
    counts = windows.between(a, b)
    return plot_visits([(run.config.algo, counts)], windows.extent, out / f"visits_{a}-{b}",
                       run.title(f"state visits, env steps {a + 1}-{b} (Fig. 7a-c)"),
                       run.env.unwrapped)


__all__: Sequence[str] = [
    "COLUMNS", "COMPASS", "COMPASS_DISTANCE", "FIGURES", "MAP_GRID", "PERTURBATION",
    "ActionsData", "LoadedRun", "MapData", "action_values", "actions_data", "compass_actions",
    "default_state", "grid_states", "inspect_run", "load_run", "map_data", "perturbed_actions",
    "plot_actions", "plot_map", "plot_visits", "policy_mean_action", "run_visit_windows",
    "uncertainty_map", "z_bar_noise",
]
