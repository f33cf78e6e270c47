"""ovde inspect: the actions numbers are the explorers' own diagnostics, the maps equal direct
calls, visit windows add up to the whole-run heatmap, kept checkpoints survive, every figure
draws from a short real run (PNG, PDF, CSV), and bad input is one line with exit 2."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import study_script

import ovde
from ovde import Config, ConfigError
from ovde import ovd_math as ovd
from ovde.analysis import inspect as insp
from ovde.callbacks import StateVisits, VisitWindows
from ovde.checkpoint import find_checkpoint, kept_checkpoints, save_checkpoint
from ovde.cli import main
from ovde.config import OACConfig, OVDConfig
from ovde.errors import CheckpointError
from ovde.explorers import oac as oac_explorer
from ovde.explorers import ovd as ovd_explorer

F64 = torch.float64
TINY = dict(env_id="ovde/GridChaos-v0", hidden_sizes=(16, 16), n_quantiles=4, batch_size=16,
            learning_starts=100, total_steps=400, steps_per_epoch=100, eval_episodes=1,
            torch_threads=1)


# -- a critic with set uncertainties (as the Table 1 tests) ---------------------------------
class SetCritic:
    """Z_ik(s, a) = mu0 + s_ale(a) * Phi^-1(tau_i) + (-1)^k s_epi(a) (k = 1, 2), tau_i =
    (2i - 1) / (2N), with s_epi = 0.5 + 0.25 a0 + 0.1 s0 and s_ale = 1.5 - 0.5 a1. Then
    (population variances) sigma_epistemic^2 = s_epi^2 + var_eps, sigma_aleatoric^2 =
    s_ale^2 var(Phi^-1(tau)) + var_eps, each critic's expected value is mu0 +- s_epi (the
    Phi^-1(tau_i) sum to 0), so sigma_q = s_epi and Q_UB = mu0 + beta_UB s_epi."""

    def __init__(self, n: int = 20, mu0: float = 1.0) -> None:
        tau = (2 * torch.arange(1, n + 1, dtype=F64) - 1) / (2 * n)
        self.q = torch.special.ndtri(tau)
        self.mu0 = mu0

    def s_epi(self, obs, a):
        return 0.5 + 0.25 * a[:, 0] + 0.1 * obs[:, 0]

    def s_ale(self, obs, a):
        return 1.5 - 0.5 * a[:, 1]

    def __call__(self, obs, action):
        sign = torch.tensor([-1.0, 1.0], dtype=action.dtype)
        return (self.mu0 + self.s_ale(obs, action)[:, None, None] * self.q.to(action.dtype)
                + sign[:, None] * self.s_epi(obs, action)[:, None, None])


def _policy_inputs(b: int = 5, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    obs = torch.randn(b, 3, generator=gen, dtype=F64)
    u = 0.8 * torch.randn(b, 2, generator=gen, dtype=F64)  # pre-tanh means
    std = torch.rand(b, 2, generator=gen, dtype=F64) + 0.2
    return obs, u, std


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("mode", ["paper", "full"])
@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
def test_action_values_are_the_explorers_own_diagnostics(z_pi, mode, k):
    critic = SetCritic()
    obs, u, std = _policy_inputs()
    cfg = OVDConfig(z_pi=z_pi, ovd_gradient=mode, k_samples=k)
    out = ovd_explorer.behaviour_mean(obs, u, std, critic, cfg,
                                      generator=torch.Generator().manual_seed(7))
    # the same z-bar draws as the explorer's: randn((B, K)) from a generator seeded alike
    noise = torch.randn((5, k), generator=torch.Generator().manual_seed(7), dtype=F64) \
        if k > 1 else None
    vals = insp.action_values(critic, obs, torch.tanh(u), cfg, OACConfig(), noise)
    for key in ("sigma_epistemic", "sigma_aleatoric", "phi", "m"):
        torch.testing.assert_close(vals[key], out.diagnostics[key], rtol=1e-12, atol=1e-12)
    doac = oac_explorer.behaviour_mean(obs, u, std, critic, OACConfig())
    torch.testing.assert_close(vals["sigma_q"], doac.diagnostics["sigma_epistemic"],
                               rtol=1e-12, atol=1e-12)


def test_an_explorer_registered_with_an_inspection_hook_is_inspected(monkeypatch):
    """The columns come from the explorers' registered hooks (OVD's and OAC's built in); an
    extension's hook adds its own when its settings are given; without the hooks that give
    the figures' columns, one line naming what is inspectable."""
    from ovde.registry import register_explorer, unregister

    critic = SetCritic()
    obs, u, _ = _policy_inputs()
    assert sorted(insp.inspectable()) == ["oac", "ovd"]
    register_explorer("probe", lambda settings, ctx: None,
                      inspect=lambda q, settings, noise: {"probe": q.mean(dim=(1, 2)) * settings})
    try:
        vals = insp.action_values(critic, obs, torch.tanh(u), OVDConfig(), OACConfig(),
                                  settings={"probe": 2.0})
        torch.testing.assert_close(vals["probe"], vals["q_mean"] * 2.0)
        assert list(vals)[:8] == list(insp.COLUMNS)
    finally:
        unregister("explorer", "probe")
    monkeypatch.setattr(insp, "inspectable", lambda: {"ovd": ovde.registry.get_component(
        "explorer", "ovd")})
    with pytest.raises(ConfigError, match="no registered explorer gives 'sigma_q'.*"
                                          "inspectable: ovd"):
        insp.action_values(critic, obs, torch.tanh(u), OVDConfig(), OACConfig())


def test_action_values_by_hand():
    critic = SetCritic()
    obs = torch.tensor([[1.0, 0.0, 0.0]], dtype=F64)
    act = torch.tensor([[0.4, -0.2]], dtype=F64)
    # gaussian, pessimistic, beta 3.2, C 0.5, the absolute floor var_eps = 1e-6
    cfg = OVDConfig(var_floor="absolute", var_eps=1e-6)
    v = insp.action_values(critic, obs, act, cfg, OACConfig())
    s_epi = 0.5 + 0.25 * 0.4 + 0.1 * 1.0  # 0.7
    s_ale = 1.5 - 0.5 * -0.2  # 1.6
    var_q = float(critic.q.var(correction=0))
    sig_e, sig_a = math.sqrt(s_epi**2 + 1e-6), math.sqrt(s_ale**2 * var_q + 1e-6)
    # Eq. 13 pessimistic, K = 1: Phi = Phi_N((mu + b sig_e - (mu - b sig_e)) / sig_a)
    phi = 0.5 * (1 + math.erf(2 * 3.2 * sig_e / sig_a / math.sqrt(2)))
    expect = {"q_mean": 1.0, "sigma_epistemic": sig_e, "sigma_aleatoric": sig_a, "phi": phi,
              "m": math.log(phi / 0.5) + 1, "objective": phi * math.log(phi / 0.5),
              "sigma_q": s_epi, "q_ub": 1.0 + 4.66 * s_epi}
    for key, value in expect.items():
        assert v[key].item() == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert set(v) == set(insp.COLUMNS)


def test_compass_moves_and_perturbations():
    labels, acts = insp.compass_actions()
    assert labels == ["east", "north", "west", "south"]
    # GridChaos: angle pi * a0 -> east 0, north pi/2, west pi, south -pi/2; distance a1 = 0
    np.testing.assert_array_equal(acts, [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [-0.5, 0.0]])
    labels, acts = insp.perturbed_actions(np.array([0.2, 0.9]), 0.5)
    assert labels == ["mean", "a0+0.5", "a0-0.5", "a1+0.5", "a1-0.5"]
    np.testing.assert_allclose(acts, [[0.2, 0.9], [0.7, 0.9], [-0.3, 0.9], [0.2, 1.0],
                                      [0.2, 0.4]])  # 0.9 + 0.5 clipped to 1


def test_map_values_equal_direct_calls():
    critic = SetCritic()
    w = torch.tensor([[0.6, -0.3], [0.2, 0.8], [-0.5, 0.1]], dtype=F64)

    def actor(obs):  # a linear pre-tanh mean, constant std
        return obs @ w, torch.full((obs.shape[0], 2), 0.3, dtype=F64)

    ref = np.array([0.0, 0.0, 0.25])
    bounds = ((-1.0, 1.0), (-0.5, 1.5))
    m = insp.uncertainty_map(critic, actor, ref, (0, 1), bounds, OVDConfig(), OACConfig(),
                             n=10, dtype=F64)
    # cell centres: x_i = -1 + (i + 0.5) * 0.2, y_j = -0.5 + (j + 0.5) * 0.2
    np.testing.assert_allclose(m.xs, -1 + (np.arange(10) + 0.5) * 0.2)
    np.testing.assert_allclose(m.ys, -0.5 + (np.arange(10) + 0.5) * 0.2)
    for ix, iy in [(0, 0), (3, 7), (9, 9), (6, 2)]:
        s = torch.tensor([[m.xs[ix], m.ys[iy], 0.25]], dtype=F64)
        np.testing.assert_allclose(m.states[ix, iy], s[0].numpy())
        a = torch.tanh(s @ w)
        np.testing.assert_allclose(m.actions[ix, iy], a[0].numpy(), rtol=1e-12)
        terms = ovd.ovd_terms(critic(s, a), None, beta=3.2, c=0.5)
        assert m.values["sigma_aleatoric"][ix, iy] == pytest.approx(
            terms.sigma_aleatoric.item(), rel=1e-12)
        assert m.values["ratio"][ix, iy] == pytest.approx(
            (terms.sigma_epistemic / terms.sigma_aleatoric).item(), rel=1e-12)
        # DOAC's uncertainty is s_epi exactly (see SetCritic)
        s_epi = 0.5 + 0.25 * a[0, 0].item() + 0.1 * s[0, 0].item()
        assert m.values["sigma_q"][ix, iy] == pytest.approx(s_epi, rel=1e-12)


# -- visit windows -----------------------------------------------------------------------------
class _Env:
    """Just the position protocol of ``callbacks.position_spec``."""

    position_dims = (0, 1)
    position_bounds = ((-1.0, 1.0), (-1.0, 1.0))
    unwrapped = None

    def get_wrapper_attr(self, name):
        return getattr(self, name)


class _Trainer:
    env_steps = 0


def _feed(sv: StateVisits, trainer: _Trainer, obs: np.ndarray) -> None:
    from ovde.callbacks import Step

    for o in obs:
        trainer.env_steps += 1
        sv.on_step(trainer, Step(o, np.zeros(2), 0.0, o, False, False, {}, None))


def test_visit_windows_add_up_to_the_whole_run_and_survive_a_resume():
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (103, 2)) * rng.uniform(0, 1, (103, 1))  # denser near the centre
    whole, trainer = StateVisits(_Env(), bins=8, window=10), _Trainer()
    _feed(whole, trainer, obs)
    w = whole.windows()
    assert w.closed == 10 and w.env_steps == 103 and w.partial.sum() == 3
    np.testing.assert_array_equal(w.total(), whole.counts)
    assert sum(w.dense(k).sum() for k in range(11)) == 103
    # steps 21..50 (windows 2-4) by hand
    by_hand = np.zeros((8, 8), dtype=np.int64)
    for o in obs[20:50]:
        by_hand[whole.cell(o)] += 1
    np.testing.assert_array_equal(w.between(20, 50), by_hand)
    np.testing.assert_array_equal(w.between(100, 103), w.partial)
    np.testing.assert_array_equal(w.between(0, 103), whole.counts)
    # sparse: each window stores at most min(window, bins^2) cells
    assert all(b - a <= 10 for a, b in zip(w.offsets[:-1], w.offsets[1:], strict=True))
    # a resume mid-window: the state of step 57, then the rest, gives the same record
    first, t2 = StateVisits(_Env(), bins=8, window=10), _Trainer()
    _feed(first, t2, obs[:57])
    state = first.state_dict()
    resumed = StateVisits(_Env(), bins=8, window=10)
    resumed.load_state_dict(state)
    _feed(resumed, t2, obs[57:])
    r = resumed.windows()
    for name in ("cells", "counts", "offsets", "partial"):
        np.testing.assert_array_equal(getattr(r, name), getattr(w, name), err_msg=name)
    np.testing.assert_array_equal(StateVisits.windows_from_state(state).total(),
                                  first.counts)
    # and through the npz arrays
    back = VisitWindows.from_arrays(w.to_arrays())
    np.testing.assert_array_equal(back.between(20, 50), by_hand)
    with pytest.raises(ConfigError, match=r"--from 15: .* multiple of 10 \(e.g. 10 or 20\)"):
        w.between(15, 50)
    with pytest.raises(ConfigError, match="need 0 <= from < to <= 103"):
        w.between(50, 200)


# -- kept checkpoints --------------------------------------------------------------------------
def test_kept_checkpoints_are_never_deleted(tmp_path):
    folder = tmp_path / "ck"
    save_checkpoint(folder, {"x": torch.arange(1)}, 100, keep=True)
    save_checkpoint(folder, {"x": torch.arange(2)}, 200)
    save_checkpoint(folder, {"x": torch.arange(3)}, 300)
    assert sorted(p.name for p in folder.iterdir()) == [
        "kept.json", "latest.json", "step_000000100.pt", "step_000000300.pt"]
    assert [m["env_steps"] for m in kept_checkpoints(folder)] == [100]
    assert find_checkpoint(folder)[1]["env_steps"] == 300
    assert find_checkpoint(folder, 100)[0].name == "step_000000100.pt"
    with pytest.raises(CheckpointError, match=r"--checkpoint 200: .*there are: 100, 300"):
        find_checkpoint(folder, 200)


def test_checkpointed_runs_are_the_finished_runs_with_a_checkpoint(tmp_path):
    def run(path, summary=True, checkpoint=True):
        path.mkdir(parents=True)
        if summary:
            (path / "summary.json").write_text("{}")
        if checkpoint:
            save_checkpoint(path / "checkpoints", {"x": torch.arange(1)}, 100)
        return path

    study = tmp_path / "study"
    flat = run(study / "runs" / "b")  # one sweep
    nested = run(study / "main" / "runs" / "a")  # a folder of sweeps
    run(study / "runs" / "unfinished", summary=False)
    run(study / "runs" / "committed_copy", checkpoint=False)  # summary, no checkpoints
    (study / "runs" / "no_manifest" / "checkpoints").mkdir(parents=True)
    (study / "runs" / "no_manifest" / "summary.json").write_text("{}")
    run(study / "figures" / "b")  # not below a runs/ folder: not a run
    assert insp.checkpointed_runs(study) == sorted([flat, nested])
    assert insp.checkpointed_runs(study / "main") == [nested]
    assert insp.checkpointed_runs(tmp_path / "missing") == []


def test_region_stays_by_hand():
    # regions 0 0 1 | 1 1 0 1 1 (an episode ends after step 2): stays of region 0: [0 0], [0];
    # region 1: [1], [1 1] (not merged with the [1] before the episode end), [1 1]
    region = np.array([0, 0, 1, 1, 1, 0, 1, 1])
    end = np.array([0, 0, 1, 0, 0, 0, 0, 1], dtype=bool)
    assert insp.region_stays(region, end, (0, 1, 2)) == pytest.approx(
        {0: 1.5, 1: 5 / 3, 2: math.nan}, nan_ok=True)
    assert insp.region_stays(region, np.zeros(8, dtype=bool), (0, 1)) == {0: 1.5, 1: 2.5}
    with pytest.raises(ValueError, match="same"):
        insp.region_stays(region, end[:-1], (0, 1))


def test_replay_in_time_order_starts_a_full_buffer_at_its_write_position():
    # a full buffer of 4 written 6 times: slots hold steps 4 5 2 3, pos 2; episodes: steps 2-3
    # (terminated at 3), 4-5 (the newest step counts as an end)
    obs = torch.tensor([[4.0], [5.0], [2.0], [3.0]])
    replay = {"obs": obs, "next_obs": obs + 1, "action": torch.zeros(4, 1),
              "reward": torch.arange(4.0), "terminated": torch.tensor([0.0, 0.0, 0.0, 1.0]),
              "size": 4, "pos": 2}
    out = insp.replay_in_time_order(replay)
    assert out["obs"][:, 0].tolist() == [2.0, 3.0, 4.0, 5.0]
    assert out["reward"].tolist() == [2.0, 3.0, 0.0, 1.0]
    assert out["episode_end"].tolist() == [False, True, False, True]
    replay["next_obs"] = torch.tensor([[9.0], [6.0], [3.0], [4.0]])  # a reset between 4 and 5
    replay["terminated"] = torch.zeros(4)
    assert insp.replay_in_time_order(replay)["episode_end"].tolist() == [False, False, True, True]
    # a full buffer that has just wrapped (pos 0) is already in order; one step is one episode
    replay.update(obs=torch.tensor([[2.0], [3.0], [4.0], [5.0]]), pos=0)
    replay["next_obs"] = replay["obs"] + 1
    assert insp.replay_in_time_order(replay)["obs"][:, 0].tolist() == [2.0, 3.0, 4.0, 5.0]
    one = {k: (v[:1] if isinstance(v, torch.Tensor) else v) for k, v in replay.items()}
    one["size"] = 1
    out = insp.replay_in_time_order(one)
    assert out["episode_end"].tolist() == [True]
    assert insp.region_stays(np.array([1]), out["episode_end"], (0, 1)) == pytest.approx(
        {0: math.nan, 1: 1.0}, nan_ok=True)


def test_keep_checkpoints_must_be_epoch_ends():
    with pytest.raises(ConfigError, match=re.escape("keep_checkpoints=[150]: each step must "
                                                    "be in 1..total_steps (400)")):
        Config(**TINY, keep_checkpoints=(150,)).validate()
    with pytest.raises(ConfigError, match="keep_checkpoints"):
        Config(**TINY, keep_checkpoints=(500,)).validate()
    Config(**TINY, keep_checkpoints=(200, 400)).validate()
    with pytest.raises(ConfigError, match="visit_window=-1"):
        Config(**TINY, visit_window=-1).validate()


# -- a short real run --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("inspect")
    cfg = dict(TINY, visit_window=100, keep_checkpoints=(200,), checkpoint_every=1)
    ovde.train(Config(algo="ovde_g", **cfg), root / "sweep" / "ovde_g")
    ovde.train(Config(algo="dsac", **cfg), root / "sweep" / "dsac")
    ovde.train(Config(algo="sac", env_id="Pendulum-v1", total_steps=200, steps_per_epoch=100,
                      learning_starts=100, batch_size=16, hidden_sizes=(16, 16),
                      eval_episodes=1, torch_threads=1), root / "pendulum")
    return root


def _check_files(paths: list[Path], rows: int) -> list[dict[str, str]]:
    by_suffix = {p.suffix: p for p in paths}
    assert set(by_suffix) == {".png", ".pdf", ".csv"}
    assert by_suffix[".png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert by_suffix[".png"].stat().st_size < 200_000
    assert by_suffix[".pdf"].read_bytes()[:5] == b"%PDF-"
    with by_suffix[".csv"].open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == rows
    return table


def _wrote(out: str) -> list[Path]:
    return [Path(p) for p in out.strip().removeprefix("wrote ").split(", ")]


def test_real_run_files_kept_checkpoint_and_windows(runs):
    run = runs / "sweep" / "ovde_g"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "kept.json", "latest.json", "step_000000200.pt", "step_000000400.pt"]
    with np.load(run / "state_visits_windows.npz") as a:
        w = VisitWindows.from_arrays(a)
    whole = np.load(run / "state_visits.npy")
    assert w.closed == 4 and w.env_steps == 400
    np.testing.assert_array_equal(w.total(), whole)
    np.testing.assert_array_equal(w.between(0, 200) + w.between(200, 400), whole)
    # the kept checkpoint at 200 holds the first two windows
    early = insp.load_run(run, 200)
    assert early.env_steps == 200 and early.epoch == 2
    np.testing.assert_array_equal(early.visit_windows().total(), w.between(0, 200))


def test_loaded_runs_explorer_is_the_runs_own(runs):
    loaded = insp.load_run(runs / "sweep" / "ovde_g")
    obs = torch.tensor([[-0.7, 0.0], [0.3, -0.4]])
    with torch.no_grad():
        mean, std = loaded.actor(obs)
    ex = loaded.explorer()
    # The checkpoint's explore stream: the same draws as the functional step given a
    # generator in that state, so the same mu_E.
    gen = torch.Generator().manual_seed(0)
    gen.set_state(loaded.state["explorer"]["generator"])
    want = ovd_explorer.behaviour_mean(obs, mean, std, loaded.critic, loaded.config.ovd,
                                       generator=gen)
    got = ex.behaviour_mean(obs, mean, std, loaded.critic)
    torch.testing.assert_close(got.mean, want.mean)
    assert not torch.equal(got.mean, mean)  # OVD shifts the mean
    # dsac's explorer samples around the policy's own mean: no shift.
    d = insp.load_run(runs / "sweep" / "dsac")
    with torch.no_grad():
        dm, dstd = d.actor(obs)
    assert torch.equal(d.explorer().behaviour_mean(obs, dm, dstd, d.critic).mean, dm)


def test_real_run_actions_equal_the_explorers_diagnostics(runs):
    loaded = insp.load_run(runs / "sweep" / "ovde_g")
    obs = torch.tensor([[-0.7, 0.0], [0.3, -0.4]])
    with torch.no_grad():
        mean, std = loaded.actor(obs)
    out = ovd_explorer.behaviour_mean(obs, mean, std, loaded.critic, loaded.config.ovd)
    vals = insp.action_values(loaded.critic, obs, torch.tanh(mean), loaded.config.ovd,
                              loaded.config.oac)
    for key in ("sigma_epistemic", "sigma_aleatoric", "phi", "m"):
        torch.testing.assert_close(vals[key], out.diagnostics[key].double(), rtol=1e-6,
                                   atol=1e-7)


def test_each_figure_draws_from_a_real_run(runs, tmp_path, capsys):
    run = runs / "sweep" / "ovde_g"
    out = tmp_path / "out"
    assert main(["inspect", str(run), "--figure", "actions", "--out", str(out)]) == 0
    table = _check_files(_wrote(capsys.readouterr().out), rows=4)
    assert [r["label"] for r in table] == ["east", "north", "west", "south"]
    assert set(insp.COLUMNS) <= set(table[0])
    # the CSV's numbers are action_values at the documented state, the start box's centre
    loaded = insp.load_run(run)
    direct = insp.action_values(loaded.critic, torch.tensor([[-0.7, 0.0]]).expand(4, -1),
                                torch.tensor(insp.compass_actions()[1], dtype=torch.float32),
                                loaded.config.ovd, loaded.config.oac)
    np.testing.assert_allclose([float(r["sigma_aleatoric"]) for r in table],
                               direct["sigma_aleatoric"].numpy(), rtol=1e-12)

    assert main(["inspect", str(run), "--figure", "actions", "--checkpoint", "200",
                 "--state", "0.1,0.2", "--actions", "0,1;0.5,1;1,-1", "--out", str(out)]) == 0
    paths = _wrote(capsys.readouterr().out)
    assert paths[0].name == "actions_step200.png"
    table = _check_files(paths, rows=3)
    assert [float(table[2]["action_0"]), float(table[2]["action_1"])] == [1.0, -1.0]

    assert main(["inspect", str(run), "--figure", "uncertainty-map", "--grid", "12",
                 "--out", str(out)]) == 0
    table = _check_files(_wrote(capsys.readouterr().out), rows=144)
    r = table[0]
    assert float(r["ratio"]) == pytest.approx(float(r["sigma_epistemic"])
                                              / float(r["sigma_aleatoric"]), rel=1e-12)

    assert main(["inspect", str(run), "--figure", "visits", "--from", "100", "--to", "300",
                 "--out", str(out)]) == 0
    paths = _wrote(capsys.readouterr().out)
    assert paths[0].name == "visits_100-300.png"
    table = _check_files(paths, rows=50 * 50)
    assert sum(int(r["ovde_g"]) for r in table) == 200


def test_plot_visits_puts_runs_side_by_side(runs, tmp_path, capsys):
    assert main(["plot", str(runs / "sweep"), "--kind", "visits", "--from", "200",
                 "--out", str(tmp_path)]) == 0
    paths = _wrote(capsys.readouterr().out.split(" (")[0])
    table = _check_files(paths, rows=50 * 50)
    cols = [c for c in table[0] if c not in ("ix", "iy", "x", "y")]
    assert cols == ["dsac, seed 0", "ovde_g, seed 0"]
    for col, algo in zip(cols, ("dsac", "ovde_g"), strict=True):
        with np.load(runs / "sweep" / algo / "state_visits_windows.npz") as a:
            expect = VisitWindows.from_arrays(a).between(200, 400)
        got = np.zeros((50, 50), dtype=np.int64)
        for r in table:
            got[int(r["ix"]), int(r["iy"])] = int(r[col])
        np.testing.assert_array_equal(got, expect)


def test_visits_titles_with_long_labels_do_not_overlap(tmp_path, monkeypatch):
    """A setting-qualified label (about 90 characters) wraps, so neighbouring panels' titles
    keep apart (they ran into each other in row E's figure before)."""
    from ovde.analysis import inspect_draw

    drawn = []
    monkeypatch.setattr(inspect_draw, "save_figure",
                        lambda fig, out, **kw: drawn.append(fig) or [out.with_suffix(".png")])
    label = "ovde_g_full [explore_step=25, var_eps=1e-12, var_floor=relative], seed {}"
    panels = [(label.format(i), np.ones((10, 10))) for i in range(3)]
    inspect_draw.plot_visits(panels, (-1.0, 1.0, -1.0, 1.0), tmp_path / "v", "visits")
    (fig,) = drawn
    fig.canvas.draw()
    titles = [ax.title.get_window_extent() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 3
    for left, right in zip(titles, titles[1:], strict=False):
        assert left.x1 < right.x0, (left, right)


def test_mujoco_style_actions_are_perturbations_of_the_mean(runs, tmp_path, capsys):
    run = runs / "pendulum"
    assert main(["inspect", str(run), "--figure", "actions", "--out", str(tmp_path)]) == 0
    table = _check_files(_wrote(capsys.readouterr().out), rows=3)
    assert [r["label"] for r in table] == ["mean", "a0+0.5", "a0-0.5"]
    mean = float(table[0]["action_0"])
    assert float(table[1]["action_0"]) == pytest.approx(min(mean + 0.5, 1.0))


@pytest.mark.parametrize("args,expect", [
    (["--figure", "actions", "--checkpoint", "300"],
     "--checkpoint 300: no checkpoint at env step 300"),
    (["--figure", "actions", "--state", "1,2,3"], "the env needs 2 entries; got 3"),
    (["--figure", "actions", "--actions", "0,2"], "actions are in [-1, 1]^2"),
    (["--figure", "nope"], "--figure 'nope': choose one of actions, uncertainty-map, visits"),
    (["--figure", "visits", "--from", "50"], "--from 50: visits are recorded per window of 100"),
    (["--figure", "visits", "--to", "900"], "need 0 <= from < to <= 400"),
    (["--figure", "actions", "--from", "100"], "--from / --to: only for --figure visits"),
    (["--figure", "uncertainty-map", "pendulum"], "env 'Pendulum-v1' has no 2-D position"),
    (["--figure", "visits", "pendulum"], "env 'Pendulum-v1' has no 2-D position"),
    (["--figure", "actions", "missing"], "no such run directory"),
])
def test_bad_input_is_one_line_and_exit_2(runs, tmp_path, capsys, args, expect):
    target = {"pendulum": runs / "pendulum", "missing": tmp_path / "missing"}
    run = next((target[a] for a in args if a in target), runs / "sweep" / "ovde_g")
    args = [a for a in args if a not in target]
    assert main(["inspect", str(run), *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ovde: error:") and expect in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_kept_checkpoint_of_a_run_is_in_its_manifest(runs):
    kept = json.loads((runs / "sweep" / "ovde_g" / "checkpoints" / "kept.json").read_text())
    assert [c["env_steps"] for c in kept["checkpoints"]] == [200]


# -- studies/buffer_actions.py (docs/reproduction.md, issue 22's candidate) -------------------
def test_buffer_actions_edge_shares_windows_and_divergence_onset_by_hand(tmp_path):
    mod = study_script("buffer_actions")
    a = np.array([[0.995, 0.0], [0.5, -0.999], [-1.0, 1.0], [0.2, 0.3], [1.0, 0.0]])
    sat, corner = mod.edge_shares(a, 2, 0.99)
    np.testing.assert_allclose(sat, [1.0, 0.5, 1.0])  # windows of rows 0-1, 2-3, 4
    np.testing.assert_allclose(corner, [0.0, 0.5, 0.0])
    with pytest.raises(ValueError, match="actions"):
        mod.edge_shares(a[:, 0], 2, 0.99)
    # the last 250 of 400 steps, windows of 100 steps, 100 steps an epoch
    assert mod.window_epochs(400, 250, 100, 100) == [(1.5, 2.5), (2.5, 3.5), (3.5, 4.0)]
    assert mod.window_epochs(135_000, 100_000, 10_000, 100)[0] == (350.0, 450.0)
    m = tmp_path / "metrics.csv"
    m.write_text("epoch,q_mean\n1,\n2,nan\n3,5\n4,250\n5,300\n")
    assert mod.first_epoch_over(m, "q_mean", 200.0) == 4.0
    assert math.isnan(mod.first_epoch_over(m, "q_mean", 1000.0))
    with pytest.raises(SystemExit, match="no column 'critic_loss'"):
        mod.first_epoch_over(m, "critic_loss", 1.0)


def test_buffer_actions_on_a_real_run_whose_buffer_wrapped(tmp_path, capsys):
    mod = study_script("buffer_actions")
    study = tmp_path / "study"
    ovde.train(Config(algo="dsac", **dict(TINY, buffer_size=250)), study / "runs" / "dsac")
    assert mod.main([str(study), "--window", "100"]) == 0
    with (study / "buffer_actions.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    replay = insp.load_run(study / "runs" / "dsac").state["replay"]
    pos = int(replay["pos"])
    assert int(replay["size"]) == 250 and pos == 400 % 250
    act = torch.cat([replay["action"][pos:], replay["action"][:pos]]).numpy()  # oldest first
    assert [r["epochs"] for r in rows] == ["1.5-2.5", "2.5-3.5", "3.5-4"]
    for r, i in zip(rows, range(0, 250, 100), strict=True):
        at = np.abs(act[i:i + 100]) > 0.99
        assert float(r["saturated"]) == pytest.approx(at.any(1).mean())
        assert float(r["corner"]) == pytest.approx(at.all(1).mean())
    assert all(math.isnan(float(r["q_diverged_at"])) for r in rows)  # no mean Q above 200
    # the first window's critic values and distances, by hand from the checkpoint's networks
    run = insp.load_run(study / "runs" / "dsac")
    obs = torch.cat([replay["obs"][pos:], replay["obs"][:pos]])[:100]
    a = torch.as_tensor(act[:100])
    with torch.no_grad():
        mean_action = torch.tanh(run.actor(obs)[0])
        assert float(rows[0]["q_buffer"]) == pytest.approx(run.critic(obs, a).mean().item(),
                                                            rel=1e-5)
        assert float(rows[0]["q_policy"]) == pytest.approx(
            run.critic(obs, mean_action).mean().item(), rel=1e-5)
    assert float(rows[0]["gap"]) == pytest.approx((a - mean_action).norm(dim=1).mean().item(),
                                                  rel=1e-5)
    md = (study / "buffer_actions.md").read_text()
    assert "| dsac | dsac | 0 | 1.5 | nan | nan |" in md  # run, algo, seed, buffer from, ...
    # an edge low enough that every action is at it: saturated from the first window's start
    threads = torch.get_num_threads()
    assert mod.main([str(study), "--window", "100", "--edge", "1e-9"]) == 0
    assert torch.get_num_threads() == threads  # the script's one thread does not leak
    with (study / "buffer_actions.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {float(r["saturated_at"]) for r in rows} == {1.5}
    assert "| dsac | dsac | 0 | 1.5 | 1.5 | nan | 1 |" in (study / "buffer_actions.md").read_text()
    assert mod.main([str(tmp_path / "empty")]) == 2
    assert "no finished runs with checkpoints" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        mod.main([str(study), "--edge", "1.5"])
    assert exc.value.code == 2 and "--edge in (0, 1)" in capsys.readouterr().err


def test_by_region_keeps_the_rows_of_runs_whose_checkpoints_are_gone(tmp_path, capsys):
    """A study spans sessions and its checkpoints do not: rerun on the runs that have one,
    by_region.py keeps the other runs' rows of the old by_region.csv and replaces the rest."""
    mod = study_script("by_region")
    study = tmp_path / "study"
    ovde.train(Config(algo="dsac", **TINY), study / "runs" / "dsac")
    seed = insp.load_run(study / "runs" / "dsac").config.seed
    stale = {**{k: "0.5" for k in mod.COLS}, "algo": "dsac", "env": "ovde/GridChaos-v0",
             "seed": str(seed), "env_steps": "1", "region": "quadrant 1 (var 0)", "states": "1"}
    kept = {**stale, "algo": "ovde_g", "seed": "7", "sigma_aleatoric": "1.25",
            "shift_std": "nan"}
    with (study / "by_region.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=mod.CSV_COLS)
        w.writeheader()
        w.writerows([stale, kept])
    assert mod.main([str(study)]) == 0
    assert "kept the rows of 1 run(s)" in capsys.readouterr().err
    rows = mod.read_rows(study / "by_region.csv")
    assert [(r["algo"], r["seed"]) for r in rows] == [("dsac", seed)] * 4 + [("ovde_g", 7)]
    assert sum(int(str(r["states"])) for r in rows[:4]) == 400  # the run's whole buffer, anew
    assert rows[4]["sigma_aleatoric"] == 1.25 and math.isnan(float(str(rows[4]["shift_std"])))
    md = (study / "by_region.md").read_text()
    assert "| ovde_g | quadrant 1 (var 0) | 1 |" in md  # the kept run is in the means too
    assert mod.main([str(study), "--fresh"]) == 0
    assert {r["algo"] for r in mod.read_rows(study / "by_region.csv")} == {"dsac"}
    (study / "by_region.csv").write_text("algo,seed\ndsac,0\n")
    with pytest.raises(SystemExit, match="rerun with --fresh"):
        mod.main([str(study)])
