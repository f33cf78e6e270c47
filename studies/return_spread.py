"""How much spread the action noise puts into the true return, by the region a state is in.

    .venv/bin/python studies/return_spread.py studies/noisy_ant/runs/dsac__NoisyAnt-v0__s0

A check of the environment that needs no learner, made with a learned policy only because the
spread depends on where the policy goes. From a finished run's last checkpoint it plays the
policy's mean action tanh(mu_T(s)) in its noisy MuJoCo task. It snapshots states of both
noise regions (``--per-region`` of each, at least ``--gap`` steps apart). From every snapshot
it branches ``--rollouts`` rollouts of ``--steps`` steps with the same deterministic policy,
each with its own noise stream, and takes the discounted return (the run's gamma; a
termination ends it). With a deterministic policy the only randomness is the action noise,
so the std of those returns is the spread the noise puts into the state's return. It runs
four conditions from the same snapshots, with common noise draws (the noise wrapper draws
both its numbers every step):

- ``actual``: the task as trained, with region 0's variance where the agent is in region 0;
- ``all_high`` / ``all_low``: region 0's / region 1's variance everywhere. This is the
  spread a region that held for the whole return would give, the most heteroscedastic the
  noise could be;
- ``all_V`` for each ``--var V``: variance V everywhere. A tiny V tells whether the spread
  scales with the noise or is the dynamics amplifying any perturbation at all;
- ``off``: no gusts. Its spread must be 0 (MuJoCo is deterministic), which is the check that
  the branching works.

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
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--var", type=float, action="append", default=[],
                   help="also run with this variance everywhere (repeatable)")
    args = p.parse_args(argv)
    run = load_run(args.run)
    cfg = run.config
    noise = getattr(run.env.unwrapped, "noise", None)
    if noise is None:
        print(f"{cfg.env_id}: not a noisy MuJoCo task", file=sys.stderr)
        return 2
    gamma = float(cfg.gamma)
    long = {**cfg.env_kwargs, "horizon": 10 * (args.steps + 1000)}  # no time limit inside

    def act(obs: np.ndarray) -> np.ndarray:
        o = torch.as_tensor(obs, dtype=torch.float32).reshape(len(obs), -1)
        return policy_mean_action(run.actor, o).numpy().astype(np.float64)

    # Snapshots: play the mean policy in the task as trained, from reset seeds seed, seed+1, ...
    env = gym.make(cfg.env_id, **long)
    snaps: dict[int, list[tuple[dict[str, object], np.ndarray]]] = {0: [], 1: []}
    episode = 0
    while min(len(v) for v in snaps.values()) < args.per_region and episode < args.episodes:
        obs, _ = env.reset(seed=args.seed + episode)
        last = -args.gap
        for t in range(1000):
            r = int(obs[noise.region_index] >= noise.region_threshold)
            if t - last >= args.gap and t >= args.min_step and len(snaps[r]) < args.per_region:
                snaps[r].append((env.unwrapped.get_state(), obs.copy()))
                last = t
            obs, _, term, trunc, _ = env.step(act(obs[None])[0])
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
    for r, items in snaps.items():
        for i, (state, obs0) in enumerate(items):
            o = torch.as_tensor(obs0, dtype=torch.float32)[None]
            sig = float(action_values(run.critic, o, policy_mean_action(run.actor, o),
                                      cfg.ovd, cfg.oac, run.z_noise())["sigma_aleatoric"][0])
            row: dict[str, object] = {"region": r, "snapshot": i, "sigma_aleatoric": sig}
            for c, es in envs.items():
                obs = np.empty((args.rollouts, obs0.size))
                for j, e in enumerate(es):  # each rollout its own noise stream, common across c
                    e.reset(seed=10_000 * (args.seed + 1) + 100 * i + j + 50 * r)
                    e.unwrapped.set_state(state)
                    obs[j] = obs0
                g = np.zeros(args.rollouts)
                alive = np.ones(args.rollouts, dtype=bool)
                for t in range(args.steps):
                    a = act(obs)
                    for j, e in enumerate(es):
                        if not alive[j]:
                            continue
                        obs[j], rew, term, _, _ = e.step(a[j])
                        g[j] += gamma ** t * float(rew)
                        alive[j] = not term
                row[f"std_{c}"] = float(g.std(ddof=1))
                row[f"mean_{c}"] = float(g.mean())
            rows.append(row)
            print(f"region {r} snapshot {i}: " + " ".join(
                f"{c} {row[f'std_{c}']:.3f}" for c in envs), flush=True)

    names = list(envs)
    out = args.run.parent.parent / "return_spread"
    out.mkdir(exist_ok=True)
    fields = ["region", "snapshot", "sigma_aleatoric",
              *[f"{k}_{c}" for c in names for k in ("std", "mean")]]
    with (out / f"{args.run.name}.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    table = []
    for r in (0, 1):
        sel = [x for x in rows if x["region"] == r]
        table.append([f"region {r} (var {noise.noise_var[r]:g})", str(len(sel)),
                      *[f"{np.mean([float(x[f'std_{c}']) for x in sel]):.3f}" for c in names],
                      f"{np.mean([float(x['sigma_aleatoric']) for x in sel]):.3f}"])
    lines = [f"Spread of the discounted return (gamma {gamma:g}, {args.steps} steps, "
             f"{args.rollouts} rollouts a snapshot) that the action noise alone puts into a "
             f"state's return, by the region the state is in: the mean over snapshots of the "
             f"std over rollouts, the policy's mean action throughout. Run "
             f"{args.run.name}, env step {run.env_steps}; the critics' sigma_aleatoric at the "
             f"snapshots beside. Made by `studies/return_spread.py` (its docstring gives the "
             f"conditions).", "",
             *markdown_table(["start state", "snapshots", *[f"std, {c}" for c in names],
                              "critics' sigma_aleatoric"], table, right_from=1)]
    (out / f"{args.run.name}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
