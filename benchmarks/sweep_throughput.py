"""Sweep throughput on this machine: 2 workers against 1, and 1 thread per run against 2.

The same small sweep (dsac and ovde_g on GridChaos, seeds 0 and 1: 4 runs of ``--steps`` env
steps with 64-unit networks) is run three ways through ``ovde.sweep.run_sweep``:

- ``1w x 1t``: one worker, one torch thread per run (the runs one after another);
- ``2w x 1t``: two workers, one thread each (the sweep default on 2 cores);
- ``1w x 2t``: one worker, two threads per run (one after another at two threads).

Runs per hour = 4 runs * 3600 / the sweep's wall seconds (from the call to its return, worker
start-up included). ``train_steps_per_s`` is each run's env steps / its own ``wall_s``
(training and evaluation only). The cost part runs dsac and ovde_g with the paper's networks
(256 x 256, 20 quantiles, batch 256) on GridChaos and Noisy Ant, two workers at once, and
measures each worker's env steps/s after ``learning_starts`` from metrics.csv; see
docs/experiments.md for the extrapolation.

    python benchmarks/sweep_throughput.py --repeats 2   # -> benchmarks/results/

The machine is shared: every mode records the load average before and after it.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

from ovde import sweep as lib

SMALL = {"hidden_sizes": [64, 64], "n_quantiles": 8, "batch_size": 64, "learning_starts": 300,
         "steps_per_epoch": 100, "eval_episodes": 1, "checkpoint_every": 5,
         "buffer_size": 100_000}
MODES = (("1w x 1t", 1, 1), ("2w x 1t", 2, 1), ("1w x 2t", 1, 2))
"""(name, workers, torch threads per run)."""
PAPER = {"learning_starts": 300, "eval_episodes": 1, "checkpoint_every": 0}


def _run(tmp: Path, name: str, spec: dict, workers: int) -> dict:
    sweep_dir = tmp / name
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    result = lib.run_sweep(sweep_dir, lib.spec_from_dict(spec), workers=workers, quiet=True)
    wall = time.perf_counter() - t0
    if not result.ok:
        raise SystemExit(f"{name}: a run failed: {result.index['runs']}")
    runs = {}
    for run_id in result.index["runs"]:
        summary = json.loads((sweep_dir / "runs" / run_id / "summary.json").read_text())
        with (sweep_dir / "runs" / run_id / "metrics.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        runs[run_id] = {"wall_s": summary["wall_s"], "env_steps": summary["env_steps"],
                        "rows": [(float(r["env_steps"]), float(r["wall_s"])) for r in rows]}
    n = len(runs)
    return {"workers": workers, "runs": n, "sweep_wall_s": wall, "runs_per_hour": n * 3600 / wall,
            "train_steps_per_s": {k: v["env_steps"] / v["wall_s"] for k, v in runs.items()},
            "loadavg_before": load0, "loadavg_after": os.getloadavg(), "_runs": runs}


def _after_learning_starts(rows: list[tuple[float, float]], start: int) -> float:
    """env steps / s between the first epoch boundary >= learning_starts and the last."""
    pts = [(s, w) for s, w in rows if s >= start]
    (s0, w0), (s1, w1) = pts[0], pts[-1]
    return (s1 - s0) / (w1 - w0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1500, help="env steps per run (default 1500)")
    p.add_argument("--cost-steps", type=int, default=800,
                   help="env steps per cost run (default 800)")
    p.add_argument("--repeats", type=int, default=1,
                   help="rounds of the three modes, interleaved; medians are reported")
    p.add_argument("--skip-cost", action="store_true")
    p.add_argument("--out", default="benchmarks/results/sweep_throughput.json")
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="ovde_sweep_bench_"))
    base = {"algos": ["dsac", "ovde_g"], "envs": ["ovde/GridChaos-v0"], "seeds": [0, 1],
            "budget": args.steps}
    modes = {}
    try:
        for rep in range(args.repeats):  # interleaved: every mode once per round
            for name, workers, threads in MODES:
                spec = {**base, "set": {**SMALL, "torch_threads": threads}}
                m = _run(tmp, f"{name.replace(' ', '')}_{rep}", spec, workers)
                m.pop("_runs")
                modes.setdefault(name, []).append(m)
                print(f"round {rep + 1} {name}: {m['sweep_wall_s']:.1f} s, "
                      f"{m['runs_per_hour']:.0f} runs/h, load {m['loadavg_before'][0]:.1f} -> "
                      f"{m['loadavg_after'][0]:.1f}", flush=True)
        cost = None
        if not args.skip_cost:
            spec = {"algos": ["dsac", "ovde_g"], "seeds": [0], "budget": args.cost_steps,
                    "envs": [{"env_id": "ovde/GridChaos-v0", "set": {"steps_per_epoch": 100}},
                             {"env_id": "ovde/NoisyAnt-v0",
                              "set": {"env_kwargs": {"horizon": 100}, "steps_per_epoch": 100}}],
                    "set": PAPER}
            c = _run(tmp, "cost", spec, 2)
            cost = {"note": "paper networks (256x256, 20 quantiles, batch 256), 1 torch thread, "
                            "2 workers running at once; env steps/s after learning_starts",
                    "steps_per_s_per_worker": {
                        k: _after_learning_starts(v["rows"], PAPER["learning_starts"])
                        for k, v in c["_runs"].items()},
                    "loadavg_before": c["loadavg_before"], "loadavg_after": c["loadavg_after"]}
            for k, v in cost["steps_per_s_per_worker"].items():
                print(f"cost {k}: {v:.1f} env steps/s per worker", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    median = {k: statistics.median(m["runs_per_hour"] for m in v) for k, v in modes.items()}
    one, two, thr = (median[k] for k in ("1w x 1t", "2w x 1t", "1w x 2t"))
    out = {
        "meta": {"command": "python " + " ".join(sys.argv), "steps_per_run": args.steps,
                 "repeats": args.repeats,
                 "runs": "dsac, ovde_g x seeds 0, 1 on ovde/GridChaos-v0", "settings": SMALL,
                 "torch": torch.__version__, "machine": f"{platform.machine()}, "
                 f"{os.cpu_count()} cores", "time": time.strftime("%Y-%m-%d %H:%M"),
                 "caveat": "the machine is shared with other engineers' jobs: see loadavg"},
        "modes": modes,
        "median_runs_per_hour": median,
        "ratio_2_workers_vs_1": two / one,
        "ratio_2x1_thread_vs_1x2_threads": two / thr,
        "goal_2_workers_vs_1": 1.8,
        "cost": cost,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"2 workers / 1: {two / one:.2f}x; 2 workers x 1 thread / 1 worker x 2 threads: "
          f"{two / thr:.2f}x; written {args.out}")


if __name__ == "__main__":
    main()
