"""Where a study's behaviour actions sat in the action box, window by window of its replay buffer.

    .venv/bin/python studies/buffer_actions.py studies/gridchaos_E_1250

For every finished run below the study that still has its checkpoints (``checkpointed_runs``),
reads the replay buffer of its newest checkpoint in the order the steps were taken
(``replay_in_time_order``: a full buffer holds the last ``buffer_size`` steps) and cuts it into
windows of ``--window`` env steps. Per window:

- ``saturated``: the share of stored actions with some coordinate at the box's edge
  (|a_i| > ``--edge`` in the policy's [-1, 1] units); ``corner``: the share with every
  coordinate there;
- ``q_buffer`` and ``q_policy``: the critics' mean Q (over both critics' quantiles) at the
  window's states, at the stored actions and at the policy's mean action tanh(mu_T(s)). The
  critic is trained at the first and bootstraps near the second;
- ``policy_saturated``: the share of the window's states where that mean action is at the
  edge; ``gap``: the mean Euclidean distance between the stored action and it. Both use the
  checkpoint's policy, not the one that acted.

Per run (one row a run directory): the epoch at which its buffer starts (a saturation that
the first window already shows may have begun before it); from its metrics.csv, the first
epoch at which the training batches' mean Q (``q_mean``) exceeded ``--q-limit`` (the
divergence as docs/reproduction.md counts it; nan if never); and the first window start at
which ``saturated`` exceeded one half.

The question (issue 22's candidate, docs/reproduction.md): does the critic diverge once the
behaviour actions leave the policy's support for the edges of the box, and do the runs whose
critics stay bounded keep their actions inside? Writes STUDY/buffer_actions.md and .csv. A
pure function of the checkpoints and metrics.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
import torch

from ovde.analysis.inspect import (
    checkpointed_runs,
    load_run,
    policy_mean_action,
    replay_in_time_order,
)
from ovde.analysis.report import fmt_cell, markdown_table, setting_of

COLS = ("run", "algo", "env", "seed", "epochs", "saturated", "corner", "policy_saturated", "gap",
        "q_buffer", "q_policy", "saturated_at", "q_diverged_at")


def edge_shares(actions: np.ndarray, window: int, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Per consecutive window of ``window`` rows of ``actions`` [T, A] (the last one may be
    shorter): the share of rows with any |a_i| > edge, and the share with all |a_i| > edge."""
    if actions.ndim != 2 or window < 1:
        raise ValueError(f"actions [T, A] and window >= 1; got {actions.shape} and {window}")
    at = np.abs(actions) > edge
    starts = range(0, len(actions), window)
    return (np.array([at[i:i + window].any(1).mean() for i in starts]),
            np.array([at[i:i + window].all(1).mean() for i in starts]))


def window_epochs(env_steps: int, stored: int, window: int, steps_per_epoch: int
                  ) -> list[tuple[float, float]]:
    """The (start, end) epoch of each window of a buffer holding the last ``stored`` of a
    run's ``env_steps`` steps in time order (the oldest stored step is env step
    ``env_steps - stored + 1``, so a window's start is the epochs completed before it)."""
    first = env_steps - stored
    return [((first + i) / steps_per_epoch, (first + min(i + window, stored)) / steps_per_epoch)
            for i in range(0, stored, window)]


def first_epoch_over(metrics: Path, column: str, limit: float) -> float:
    """The first ``epoch`` of a metrics.csv whose ``column`` exceeds ``limit`` (nan: never; a
    nan value never counts). A metrics.csv without the column is an error, not a "never"."""
    with metrics.open() as fh:
        reader = csv.DictReader(fh)
        if column not in (reader.fieldnames or []):
            raise SystemExit(f"{metrics}: no column {column!r}")
        for row in reader:
            v = row[column]
            if v not in ("", "nan") and float(v) > limit:
                return float(row["epoch"])
    return math.nan


def run_rows(run_dir: Path, window: int, edge: float, q_limit: float
             ) -> list[dict[str, object]]:
    run = load_run(run_dir)
    timed = replay_in_time_order(run.state["replay"])
    obs, act = timed["obs"], timed["action"]
    sat, corner = edge_shares(act, window, edge)
    epochs = window_epochs(run.env_steps, len(act), window, run.config.steps_per_epoch)
    onset = first_epoch_over(run_dir / "metrics.csv", "q_mean", q_limit)
    over = np.flatnonzero(sat > 0.5)
    sat_onset = epochs[int(over[0])][0] if len(over) else math.nan
    rows = []
    for w, i in enumerate(range(0, len(act), window)):
        o = torch.as_tensor(obs[i:i + window], dtype=torch.float32)
        a = torch.as_tensor(act[i:i + window], dtype=torch.float32)
        pa = policy_mean_action(run.actor, o)
        with torch.no_grad():
            q_buf = run.critic(o, a).mean().item()
            q_pol = run.critic(o, pa).mean().item()
        rows.append({"run": run_dir.name, "algo": setting_of(run_dir, run.config.algo),
                     "env": run.config.env_id,
                     "seed": run.config.seed, "epochs": f"{epochs[w][0]:g}-{epochs[w][1]:g}",
                     "saturated": float(sat[w]), "corner": float(corner[w]),
                     "policy_saturated": (pa.abs() > edge).any(1).double().mean().item(),
                     "gap": (a - pa).norm(dim=1).mean().item(),
                     "q_buffer": q_buf, "q_policy": q_pol,
                     "saturated_at": sat_onset, "q_diverged_at": onset})
    return rows


def report_lines(rows: list[dict[str, object]], window: int, edge: float, q_limit: float
                 ) -> list[str]:
    """buffer_actions.md's lines: one summary row per run, then every window's row."""
    runs: dict[object, list[dict[str, object]]] = {}
    for r in rows:  # by run directory: two rows' runs share algo, env id and seed
        runs.setdefault(r["run"], []).append(r)

    def peak(rs: list[dict[str, object]], k: str) -> str:
        return fmt_cell(max(float(x[k]) for x in rs))  # type: ignore[arg-type]

    per_run = [[str(name), str(rs[0]["algo"]), str(rs[0]["seed"]),
                str(rs[0]["epochs"]).split("-")[0], fmt_cell(rs[0]["saturated_at"]),
                fmt_cell(rs[0]["q_diverged_at"]), peak(rs, "saturated"), peak(rs, "corner"),
                fmt_cell(rs[-1]["q_buffer"]), fmt_cell(rs[-1]["q_policy"])]
               for name, rs in runs.items()]
    cols = list(COLS[:-2])
    return [f"Per run: the epoch at which its buffer starts (the oldest stored step; a "
            "saturation that the first window already shows may have begun earlier); the start "
            f"epoch of the first buffer window of {window} steps with more "
            f"than half its actions at the box's edge (some |a_i| > {edge:g}); the first epoch "
            f"(metrics.csv's, counted from 1) at which the training batches' mean Q exceeded "
            f"{q_limit:g} (q_mean; nan: never); the largest window shares at the edge and at a "
            "corner (every |a_i| there); and the newest window's mean Q at the stored actions "
            "and at the policy's mean action. Made by `studies/buffer_actions.py` from each "
            "run's last checkpoint: its buffer holds the last buffer_size steps, and every "
            "window's Q, gap and policy_saturated come from that checkpoint's networks, not "
            "from those that acted then.", "",
            *markdown_table(["run", "algorithm", "seed", "buffer from", "saturated from",
                             "Q over limit from", "max saturated", "max corner",
                             "q_buffer (newest)", "q_policy (newest)"], per_run, right_from=3),
            "", "Per window:", "",
            *markdown_table(cols, [[fmt_cell(r[k]) for k in cols] for r in rows])]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", type=Path)
    p.add_argument("--window", type=int, default=10_000, help="env steps a window (10000)")
    p.add_argument("--edge", type=float, default=0.99, help="|a_i| above this is the edge")
    p.add_argument("--q-limit", type=float, default=200.0,
                   help="mean Q above this counts as diverged (200, docs/reproduction.md)")
    args = p.parse_args(argv)
    if args.window < 1 or not 0.0 < args.edge < 1.0:
        p.error("--window must be >= 1 and --edge in (0, 1)")
    runs = checkpointed_runs(args.study)
    if not runs:
        print(f"{args.study}: no finished runs with checkpoints", file=sys.stderr)
        return 2
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small batches: one thread is fastest, and fair to a sweep
    try:
        rows = [row for r in runs for row in run_rows(r, args.window, args.edge, args.q_limit)]
    finally:
        torch.set_num_threads(threads)
    with (args.study / "buffer_actions.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLS)
        w.writeheader()
        w.writerows(rows)
    lines = report_lines(rows, args.window, args.edge, args.q_limit)
    (args.study / "buffer_actions.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:lines.index("Per window:") - 1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
