"""A study's own rate on this machine, and what its full budget then costs.

Runs a short version of a study spec (its preset, settings and envs; seed 0 of each algorithm,
``--steps`` env steps after the spec's warm-up) through ``ovde.sweep.run_sweep`` with
``--workers`` workers, as the study itself would run, and reads each run's metrics.csv:

- ``train_steps_per_s``: env steps per second over the training epochs after the first one
  (the first one after the warm-up holds the compile of the compiled paths; it is reported
  apart as ``first_epoch_s``);
- ``warmup_s``: the wall time of the warm-up epochs (random actions, evaluations, no update);
- ``run_s_at_budget``: warmup_s + first_epoch_s + (the spec's total_steps - the warm-up) /
  train_steps_per_s, the estimate of one full run; and the study's estimate, all its runs at
  ``--study-workers`` (default ``--workers``) at once: sum over its runs / workers.

    python benchmarks/study_rates.py --spec studies/noisy_ant.yaml --steps 3000 \
        --out benchmarks/results/study_rates_noisy_ant.json

Run it on an otherwise idle machine: another job on the cores slows every number here. The
load average before and after is recorded.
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


def _rates(run_dir: Path, warmup_epochs: int) -> dict[str, float]:
    with (run_dir / "metrics.csv").open() as fh:
        rows = [{k: float(v) for k, v in r.items() if k in ("epoch", "env_steps", "wall_s")}
                for r in csv.DictReader(fh)]
    if len(rows) < warmup_epochs + 2 or warmup_epochs < 1:
        raise SystemExit(f"{run_dir}: needs a warm-up and 2 training epochs; raise --steps")
    warm, first, last = rows[warmup_epochs - 1], rows[warmup_epochs], rows[-1]
    return {"warmup_s": warm["wall_s"], "first_epoch_s": first["wall_s"] - warm["wall_s"],
            "train_steps_per_s": (last["env_steps"] - first["env_steps"])
            / (last["wall_s"] - first["wall_s"]),
            "training_epochs_timed": len(rows) - warmup_epochs - 1}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", required=True, help="a study's YAML spec (ovde sweep --spec)")
    p.add_argument("--algos", default=None, help="comma-separated subset (default: the spec's)")
    p.add_argument("--steps", type=int, default=3000,
                   help="env steps after the warm-up per short run (default 3000)")
    p.add_argument("--workers", type=int, default=2, help="runs at once (default 2)")
    p.add_argument("--study-workers", type=int, default=None,
                   help="the workers of the study's estimate (default: --workers; e.g. 2 "
                        "after measuring with --workers 1 beside one other run)")
    p.add_argument("--out", required=True, help="the JSON file to write")
    args = p.parse_args()
    data = lib.load_spec_file(args.spec)
    plans = lib.expand(lib.spec_from_dict(data, args.spec))  # the study's runs, resolved
    cfg = plans[0].config
    learning_starts, spe, total = cfg.learning_starts, cfg.steps_per_epoch, cfg.total_steps
    if any((pl.config.learning_starts, pl.config.steps_per_epoch, pl.config.total_steps)
           != (learning_starts, spe, total) for pl in plans):
        raise SystemExit(f"{args.spec}: its runs differ in warm-up or budget; one rate each")
    if args.algos:
        data["algos"] = [a.strip() for a in args.algos.split(",") if a.strip()]
    data["seeds"] = [0]
    data.pop("grid", None)  # one point of a grid: the rate does not depend on its values
    warmup_epochs = learning_starts // spe
    data["budget"] = learning_starts + args.steps
    spec = lib.spec_from_dict(data, args.spec)
    tmp = Path(tempfile.mkdtemp(prefix="ovde-rates-"))
    try:
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        result = lib.run_sweep(tmp / "sweep", spec, workers=args.workers, quiet=True)
        wall = time.perf_counter() - t0
        load1 = os.getloadavg()
        if not result.ok:
            raise SystemExit(f"a run failed: {result.index['runs']}")
        runs = {}
        for run_id in result.index["runs"]:
            r = _rates(tmp / "sweep" / "runs" / run_id, warmup_epochs)
            r["run_s_at_budget"] = (r["warmup_s"] + r["first_epoch_s"]
                                    + (total - learning_starts - spe) / r["train_steps_per_s"])
            runs[run_id] = r
            print(f"{run_id}: {r['train_steps_per_s']:.1f} env steps/s after the first training "
                  f"epoch ({r['first_epoch_s']:.0f} s), warm-up {r['warmup_s']:.0f} s; "
                  f"a {total}-step run ~{r['run_s_at_budget'] / 60:.0f} min", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    by_algo = {rid.split("__")[0]: r["run_s_at_budget"] for rid, r in runs.items()}
    fallback = statistics.mean(by_algo.values())  # algorithms left out of --algos
    study_workers = args.study_workers or args.workers
    study_s = sum(by_algo.get(pl.algo, fallback) for pl in plans) / study_workers
    n_runs = len(plans)
    out = {"meta": {"command": "python " + " ".join(sys.argv), "spec": args.spec,
                    "steps_after_warmup": args.steps, "workers": args.workers,
                    "spec_total_steps": total, "learning_starts": learning_starts,
                    "torch": torch.__version__,
                    "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                    "time": time.strftime("%Y-%m-%d %H:%M"), "sweep_wall_s": wall,
                    "loadavg_before": load0, "loadavg_after": load1},
           "runs": runs,
           "study_runs": n_runs, "study_workers": study_workers,
           "study_s_estimate": study_s}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"the study ({n_runs} runs at {study_workers} at once): "
          f"~{study_s / 3600:.1f} h; written {args.out}")


if __name__ == "__main__":
    main()
