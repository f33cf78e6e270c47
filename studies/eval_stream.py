"""Are a GridChaos study's evaluation successes the policy's or the evaluation stream's?

    .venv/bin/python studies/eval_stream.py studies/gridchaos_S_1250 --seeds 0,3

A run of seed s seeds its evaluation env once, with ``s + EVAL_SEED_OFFSET``
(``ovde.trainer``), and then plays ``eval_episodes`` deterministic episodes per epoch. Every
episode draws its start (2 uniforms) and 2 normals per step whatever the actions
(``GridChaos.step``), until it reaches the goal. So until a run's first evaluation success,
epoch e's evaluation episodes have the same starts and the same noise in every run of seed s,
whatever the algorithm: common random numbers.

This script replays those streams. For each seed it advances a fresh evaluation env through
every epoch's episodes with an action that does not move (the draws are the same), keeping the
generator's state at the start of each epoch's evaluation. Then every policy of the study (each
run's last checkpoint, acting with tanh(mu_T) as the evaluation does) plays each epoch's
episodes from that state. Per seed it reports, for each epoch at which one of that seed's runs
had an evaluation success, how many of the policies reach the goal on that epoch's stream,
against the base rate (the mean share of policies that reach it, over all epochs). If the
successes are the stream's, many policies succeed there; if they are the policy's of that
epoch, the replayed policies do no better than their base rate.

Check: a run whose evaluations never reached the goal ends with its evaluation env's generator
where this replay's ends; the script compares the two and stops if they differ.

Writes STUDY/eval_stream.md and STUDY/eval_stream.csv (one row per seed and epoch: how many
policies reached the goal). A pure function of the checkpoints; uses the CPU only.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import sys
from pathlib import Path

import numpy as np
import torch

from ovde.analysis.inspect import checkpointed_runs, load_run, policy_mean_action
from ovde.analysis.report import markdown_table
from ovde.envs.state import env_state, restore_env_state
from ovde.trainer import EVAL_SEED_OFFSET, make_env


def eval_success_epochs(run_dir: Path) -> list[int]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [int(r["epoch"]) for r in csv.DictReader(f) if float(r["reached_goal"]) > 0]


def epoch_states(env, seed: int, epochs: int, episodes: int) -> list[dict]:  # type: ignore[no-untyped-def]
    """The evaluation env's state at the start of epochs 1..epochs (index e - 1), for a run
    whose earlier evaluations never reached the goal; the last item is the state after all."""
    still = np.array([0.0, -1.0], dtype=env.action_space.dtype)  # distance 0: only noise moves
    env.reset(seed=seed + EVAL_SEED_OFFSET)
    states = []
    for _ in range(epochs):
        states.append(env_state(env))
        for _ in range(episodes):
            env.reset()
            done = False
            while not done:
                _, _, term, trunc, info = env.step(still)
                if term:
                    raise SystemExit("the non-moving action reached the goal: the replay's "
                                     "alignment assumption fails")
                done = trunc
    states.append(env_state(env))
    return states


def replay(policy, env, states: list[dict], episodes: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Goals reached [epochs] by ``policy`` (obs [B, 2] -> action in [-1, 1]^2 [B, 2]) on each
    epoch's episodes, all epochs played side by side."""
    low = env.action_space.low.astype(np.float64)
    span = env.action_space.high.astype(np.float64) - low
    envs = []
    for s in states:
        e = copy.deepcopy(env)
        restore_env_state(e, s)
        envs.append(e)
    n = len(envs)
    obs = np.stack([e.reset()[0] for e in envs])
    left = np.full(n, episodes)
    goals = np.zeros(n, dtype=int)
    active = np.ones(n, dtype=bool)
    while active.any():
        idx = np.flatnonzero(active)
        act = policy(torch.as_tensor(obs[idx], dtype=torch.float32)).numpy().astype(np.float64)
        act = (low + (act + 1.0) * 0.5 * span).astype(env.action_space.dtype)
        for j, i in enumerate(idx):
            o, _, term, trunc, info = envs[i].step(act[j])
            obs[i] = o
            if term or trunc:
                goals[i] += int(bool(info["reached_goal"]))
                left[i] -= 1
                if left[i] == 0:
                    active[i] = False
                else:
                    obs[i] = envs[i].reset()[0]
    return goals


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", type=Path)
    p.add_argument("--seeds", default=None,
                   help="comma-separated seeds whose streams to replay (default: every seed "
                        "of a run with an evaluation success)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    runs = checkpointed_runs(args.study)
    if not runs:
        raise SystemExit(f"{args.study}: no finished run with checkpoints")
    loaded = [load_run(d) for d in runs]
    cfg0 = loaded[0].config
    for r in loaded:
        if (r.config.env_id, r.config.env_kwargs, r.config.eval_episodes) != \
                (cfg0.env_id, cfg0.env_kwargs, cfg0.eval_episodes):
            raise SystemExit(f"{r.run_dir}: another env or evaluation than {runs[0]}'s")
    successes = {r.run_dir.name: (r.config.seed, eval_success_epochs(r.run_dir)) for r in loaded}
    seeds = sorted({s for s, ep in successes.values() if ep}) if args.seeds is None else \
        [int(s) for s in args.seeds.split(",")]
    epochs = max(r.epoch for r in loaded)
    # The base env: GridChaos truncates itself (no TimeLimit is registered), and the
    # wrappers gym.make adds only check the calls; skipping them makes the replay ~3x faster.
    env = make_env(cfg0).unwrapped
    md = ["Evaluation successes against the evaluation stream: each seed's evaluation env "
          "replayed, every policy of the study (each run's last checkpoint, tanh(mu_T)) "
          f"playing each epoch's {cfg0.eval_episodes} episodes from the state a run without "
          "an earlier evaluation success had there. `reached`: how many of the policies "
          "reached the goal in at least one of that epoch's episodes; base rate: the mean of "
          "that share over all epochs. Made by `studies/eval_stream.py`.", ""]
    rows_md: list[list[str]] = []
    csv_rows: list[dict[str, object]] = []
    for seed in seeds:
        states = epoch_states(env, seed, epochs, cfg0.eval_episodes)
        checked = 0
        for r in loaded:
            if r.config.seed == seed and not successes[r.run_dir.name][1] \
                    and r.epoch == epochs:
                saved = json.loads(r.state["meta"])["eval_env"]["np_random"]
                if saved != states[-1]["np_random"]:
                    raise SystemExit(f"{r.run_dir}: its evaluation env's generator is not "
                                     "where the replay's is; the replay is not that run's stream")
                checked += 1
        print(f"seed {seed}: {checked} runs without an evaluation success end with their "
              "evaluation env's generator where the replay's ends", file=sys.stderr, flush=True)
        hits = np.zeros((len(loaded), epochs), dtype=bool)
        for k, r in enumerate(loaded):
            goals = replay(lambda o, r=r: policy_mean_action(r.actor, o), env, states[:-1],
                           cfg0.eval_episodes)
            hits[k] = goals > 0
            print(f"seed {seed}: {r.run_dir.name}: goal in {int(hits[k].sum())} of {epochs} "
                  "epochs", file=sys.stderr, flush=True)
        share = hits.mean(axis=0)
        for e in range(epochs):
            csv_rows.append({"seed": seed, "epoch": e + 1, "policies": len(loaded),
                             "reached": int(hits[:, e].sum()),
                             "who": " ".join(r.run_dir.name for k, r in enumerate(loaded)
                                             if hits[k, e])})
        for name, (s, eps) in successes.items():
            if s != seed:
                continue
            for e in eps:
                rows_md.append([str(seed), name, str(e), f"{int(hits[:, e - 1].sum())}/"
                                f"{len(loaded)}", f"{share.mean():.4f}", str(checked)])
        top = np.argsort(-share, kind="stable")[:5]
        rows_md.append([str(seed), "(the 5 epochs most policies pass)", " ".join(
            str(e + 1) for e in top), " ".join(f"{int(hits[:, e].sum())}" for e in top),
            f"{share.mean():.4f}", str(checked)])
    md += markdown_table(["seed", "run with an evaluation success", "epoch", "reached",
                          "base rate", "runs checked"], rows_md)
    (args.study / "eval_stream.md").write_text("\n".join(md) + "\n")
    with open(args.study / "eval_stream.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(csv_rows[0]))
        w.writeheader()
        w.writerows(csv_rows)
    print(f"wrote {args.study / 'eval_stream.md'} and .csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
