"""How much spread the action noise puts into the true return, by the region a state is in.

    .venv/bin/python studies/return_spread.py studies/noisy_ant/runs/dsac__NoisyAnt-v0__s0

A check of the environment that needs no learner, made with a learned policy only because the
spread depends on where the policy goes. From a finished run's last checkpoint it plays the
policy's mean action tanh(mu_T(s)) in its noisy MuJoCo task. It snapshots states of both noise
regions (``--per-region`` of each, at least ``--gap`` steps apart, at steps ``--min-step`` up to
the trained horizon: start states only from the episodes it was trained on; at most
``--per-episode`` of a region from one episode, 0: no cap). From every snapshot it branches
``--rollouts`` rollouts of ``--steps`` steps with the same deterministic policy, each with its
own noise stream, and takes the discounted return (the run's gamma; a termination ends it; no
time limit inside, so a rollout from step t runs past the trained horizon when t + ``--steps``
exceeds it). With a deterministic policy the only randomness is the action noise, so the std of
those returns is the spread the noise puts into the state's return (``--policy sample`` rolls
out the policy's own samples instead, closer to the return the critics model; the policy's draws
are common across the conditions). It also records the share of rollouts that terminated. It
runs these conditions from the same snapshots, with common noise draws (the noise wrapper draws
both its numbers every step):

- ``actual``: the task as trained, with region 0's variance where the agent is in region 0;
- ``all_high`` / ``all_low``: region 0's / region 1's variance everywhere. This is the
  spread a region that held for the whole return would give, the most heteroscedastic the
  noise could be;
- ``all_V`` for each ``--var V``: variance V everywhere. A tiny V tells whether the spread
  scales with the noise or is the dynamics amplifying any perturbation at all;
- ``off``: no gusts. Its spread must be 0 (MuJoCo is deterministic): the branches agree
  with each other. That they continue the snapshot's own trajectory is checked apart: where
  the step after a snapshot had no gust, a restored env without gusts must repeat it (the
  same action, the same next observation).

Snapshots of one episode are not independent starts, so the report gives how many episodes
each region's snapshots come from and the standard error of the mean std clustered by
episode (the plain standard error when each episode gives one snapshot).

If ``actual`` gives the same spread from both regions' states while ``all_high`` and
``all_low`` differ, the region rule makes the noise homoscedastic in the return, and no
critic could see it. If ``actual`` differs by region, the noise is visible in principle, and
the critics' failure to show it (``studies/by_region.py``) is theirs. The critics'
sigma_aleatoric at the snapshots is printed beside. Writes STUDY/return_spread/RUN.md and
RUN.csv (STUDY: the folder above the run's ``runs/``). A pure function of the checkpoint
and the seeds.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import ovde.envs  # noqa: F401  (registers the ovde/ ids)
from ovde.analysis.inspect import action_values, load_run, policy_mean_action
from ovde.analysis.report import markdown_table
from ovde.config import ConfigError


def conditions(noise_var: tuple[float, float], noise_prob: float, extra: list[float]
               ) -> dict[str, dict[str, object]]:
    """The env_kwargs each condition adds to the run's; a run trained without gusts (a
    noise-off control) gets the task's default probability 0.5 in the ``all_*`` conditions."""
    hi, lo = noise_var
    prob = noise_prob or 0.5
    return {"actual": {}, "all_high": {"noise_var": (hi, hi), "noise_prob": prob},
            "all_low": {"noise_var": (lo, lo), "noise_prob": prob},
            **{f"all_{v:g}": {"noise_var": (v, v), "noise_prob": prob} for v in extra},
            "off": {"noise_prob": 0.0}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("--per-region", type=int, default=24)
    p.add_argument("--rollouts", type=int, default=16)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--gap", type=int, default=5)
    p.add_argument("--min-step", type=int, default=10,
                   help="no snapshot before this step of an episode")
    p.add_argument("--episodes", type=int, default=200,
                   help="at most this many episodes to find the snapshots in")
    p.add_argument("--per-episode", type=int, default=0,
                   help="at most this many snapshots of a region from one episode (0: no cap)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", choices=("mean", "sample"), default="mean",
                   help="roll out the mean action (the noise is the only randomness) or the "
                        "policy's own samples (the return the critics model, less the entropy)")
    p.add_argument("--tag", default="", help="appended to the output files' names")
    p.add_argument("--var", type=float, action="append", default=[],
                   help="also run with this variance everywhere (repeatable)")
    args = p.parse_args(argv)
    if not 2 <= args.rollouts <= 50 or not 1 <= args.per_region <= 100:
        p.error("--rollouts must be in 2..50 (a std over rollouts) and --per-region in 1..100 "
                "(the noise streams 10000 (seed + 1) + 100 snapshot + 50 region + rollout "
                "would collide)")
    try:
        run = load_run(args.run)
    except ConfigError as exc:  # no such run, no checkpoint: one line, not a traceback
        print(f"return_spread.py: {exc}", file=sys.stderr)
        return 2
    cfg = run.config
    noise = getattr(run.env.unwrapped, "noise", None)
    if noise is None:
        print(f"{cfg.env_id}: not a noisy MuJoCo task", file=sys.stderr)
        return 2
    gamma = float(cfg.gamma)
    trained = int(cfg.env_kwargs.get("horizon", 100))  # the episode length it was trained on
    long = {**cfg.env_kwargs, "horizon": trained + args.steps + 1}  # no time limit inside

    def act(obs: np.ndarray, eps: np.ndarray | None = None) -> np.ndarray:
        """The mean action tanh(mu_T); with ``eps`` (standard normals, one row per obs) the
        policy's own sample tanh(mu_T + std * eps)."""
        o = torch.as_tensor(obs, dtype=torch.float32).reshape(len(obs), -1)
        if eps is None:
            return policy_mean_action(run.actor, o).numpy().astype(np.float64)
        with torch.no_grad():
            mean, std = run.actor(o)
        return np.tanh(mean.numpy().astype(np.float64) + std.numpy() * eps)

    # Snapshots: play the mean policy in the task as trained, from reset seeds seed, seed+1, ...
    env = gym.make(cfg.env_id, **long)
    # A snapshot: (state, obs, t, episode, next): ``next`` is (action, next obs) when the step
    # after it had no gust (the trajectory a restored env without gusts must repeat), else None.
    snaps: dict[int, list[list[object]]] = {0: [], 1: []}
    episode = 0
    while min(len(v) for v in snaps.values()) < args.per_region and episode < args.episodes:
        obs, _ = env.reset(seed=args.seed + episode)
        last = -args.gap
        taken = [0, 0]
        for t in range(trained):  # only states of the episodes it was trained on
            r = int(obs[noise.region_index] >= noise.region_threshold)
            new = None
            if (t - last >= args.gap and t >= args.min_step and len(snaps[r]) < args.per_region
                    and (args.per_episode == 0 or taken[r] < args.per_episode)):
                new = [env.unwrapped.get_state(), obs.copy(), t, episode, None]
                snaps[r].append(new)
                last = t
                taken[r] += 1
            a = act(obs[None])[0]
            obs, _, term, trunc, info = env.step(a)
            if new is not None and not info["noise_applied"]:
                new[4] = (a, obs.copy())
            if term or trunc:
                break
        episode += 1
    if min(len(v) for v in snaps.values()) < args.per_region:
        print(f"found only {[len(v) for v in snaps.values()]} snapshots of regions 0, 1 in "
              f"{episode} episodes (try --min-step, --gap, --episodes, --per-region)",
              file=sys.stderr)
        return 2

    envs = {c: [gym.make(cfg.env_id, **{**long, **kw}) for _ in range(args.rollouts)]
            for c, kw in conditions(tuple(noise.noise_var), noise.noise_prob, args.var).items()}
    rows = []
    calm = gym.make(cfg.env_id, **{**long, "noise_prob": 0.0})
    restore_err, checked = 0.0, 0
    for r, items in snaps.items():
        for i, (state, obs0, t0, ep, after) in enumerate(items):
            if after is not None:  # the restored state repeats the original's calm step
                calm.reset(seed=10**6 + i + 1000 * r)  # another history, overwritten by the state
                calm.unwrapped.set_state(state)
                repeat, *_ = calm.step(after[0])
                restore_err = max(restore_err, float(np.max(np.abs(repeat - after[1]))))
                checked += 1
            o = torch.as_tensor(obs0, dtype=torch.float32)[None]
            sig = float(action_values(run.critic, o, policy_mean_action(run.actor, o),
                                      cfg.ovd, cfg.oac, run.z_noise())["sigma_aleatoric"][0])
            row: dict[str, object] = {"region": r, "snapshot": i, "t": t0, "episode": ep,
                                      "sigma_aleatoric": sig}
            for c, es in envs.items():
                obs = np.empty((args.rollouts, obs0.size))
                stream = 10_000 * (args.seed + 1) + 100 * i + 50 * r
                for j, e in enumerate(es):  # each rollout its own noise stream, common across c
                    e.reset(seed=stream + j)
                    e.unwrapped.set_state(state)
                    # The first observation is the snapshot's own: some entries (the Ant's
                    # contact forces) are computed by a step, not by restoring the state.
                    obs[j] = obs0
                pol = np.random.default_rng(stream)  # the policy's own draws, common across c
                g = np.zeros(args.rollouts)
                alive = np.ones(args.rollouts, dtype=bool)
                for t in range(args.steps):
                    eps = pol.standard_normal((args.rollouts, run.act_dim))
                    a = act(obs, eps if args.policy == "sample" else None)
                    for j, e in enumerate(es):
                        if not alive[j]:
                            continue
                        obs[j], rew, term, _, _ = e.step(a[j])
                        g[j] += gamma ** t * float(rew)
                        alive[j] = not term
                row[f"std_{c}"] = float(g.std(ddof=1))
                row[f"mean_{c}"] = float(g.mean())
                row[f"ended_{c}"] = float(np.mean(~alive))
            rows.append(row)
            print(f"region {r} snapshot {i}: " + " ".join(
                f"{c} {row[f'std_{c}']:.3f}" for c in envs), flush=True)

    names = list(envs)
    out = args.run.parent.parent / "return_spread"
    out.mkdir(exist_ok=True)
    stem = (args.run.name + ("" if args.policy == "mean" else f"__{args.policy}")
            + (f"__{args.tag}" if args.tag else ""))
    fields = ["region", "snapshot", "t", "episode", "sigma_aleatoric",
              *[f"{k}_{c}" for c in names for k in ("std", "mean", "ended")]]
    with (out / f"{stem}.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)

    def col(sel: list[dict[str, object]], key: str) -> str:
        return f"{np.mean([float(x[key]) for x in sel]):.4g}"  # type: ignore[arg-type]

    def by_episode(sel: list[dict[str, object]], key: str) -> str:
        """The mean of ``key`` over the snapshots +- its standard error clustered by episode:
        sqrt(E / (E - 1) * sum_e (sum of the deviations from the mean in episode e)^2) / N,
        for N snapshots from E episodes (the plain standard error when each episode gives
        one snapshot)."""
        x = np.array([float(r[key]) for r in sel])  # type: ignore[arg-type]
        ep = np.array([int(r["episode"]) for r in sel])  # type: ignore[call-overload]
        groups = np.unique(ep)
        dev = np.array([np.sum(x[ep == e] - x.mean()) for e in groups])
        n_e = groups.size
        se = (np.sqrt(n_e / (n_e - 1) * np.sum(dev**2)) / x.size if n_e > 1
              else float("nan"))
        return f"{x.mean():.4g} ± {se:.2g}"

    spread, level = [], []
    for r in (0, 1):
        sel = [x for x in rows if x["region"] == r]
        name = f"region {r} (var {noise.noise_var[r]:g})"
        n_eps = len({x["episode"] for x in sel})
        spread.append([name, str(len(sel)), str(n_eps), col(sel, "t"),
                       *[by_episode(sel, f"std_{c}") for c in names],
                       col(sel, "sigma_aleatoric")])
        level.append([name, *[f"{col(sel, f'mean_{c}')} / {col(sel, f'ended_{c}')}"
                              for c in names]])
    what = ("the policy's mean action throughout, so the action noise is the only randomness"
            if args.policy == "mean" else "the policy's own sampled actions (common draws "
            "across the conditions), so the spread is the policy's and the noise's together")
    lines = [f"Spread of the discounted return (gamma {gamma:g}, {args.steps} steps, "
             f"{args.rollouts} rollouts a snapshot) from a state, by the region the state is "
             f"in: the mean over snapshots of the std over rollouts; {what}. Snapshots at "
             f"steps {args.min_step}..{trained - 1} of the trained episodes (t: their mean "
             f"step). Run {args.run.name}, env step {run.env_steps}; the critics' "
             f"sigma_aleatoric at the snapshots beside (it models the stochastic policy's "
             f"soft return over an unbounded horizon, a different quantity); ± the standard "
             f"error over the episodes the snapshots are of (at most {args.per_episode or 'any'} "
             f"of a region an episode). "
             + (f"A restored state repeated the original's next step (no gust) at {checked} of "
                f"{sum(map(len, snaps.values()))} snapshots, to {restore_err:.1e} in the "
                "observation." if checked else "The restore was not checked: no snapshot was "
                "followed by a step without a gust.")
             + " Made by `studies/return_spread.py` (its docstring gives the conditions).", "",
             *markdown_table(["start state", "snapshots", "episodes", "t",
                              *[f"std, {c}" for c in names], "critics' sigma_aleatoric"],
                             spread, right_from=1),
             "", "Mean return / share of rollouts that terminated within the steps:", "",
             *markdown_table(["start state", *names], level, right_from=1)]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
