"""The acting path per env step (issue 5): ``Trainer.act`` for each algorithm, interleaved.

    .venv/bin/python benchmarks/explorer_probe.py

One Trainer per configuration on Hopper-v5 (256x256, the defaults), past ``learning_starts``
so that ``act`` runs the policy and the explorer; then 16 interleaved rounds of 300 ``act``
calls on one observation each. The acting cost does not depend on training, so the networks
are the untrained ones. ``+compile`` rows set ``OVDConfig.compile`` (compiled before timing).
``--in-loop`` measures instead what an explorer adds to a whole training step: one
ovde_g / ovde_q Trainer (Hopper-v5, past learning_starts), ``Trainer.run_steps(100)`` with its
OVD explorer and with the sampling explorer swapped in, 12 interleaved rounds each, same
data and networks; the ratio is the median of per-round ratios (the issue's <= 1.10x target
is about this, against dsac, whose explorer is the sampling one).
Prints microseconds per call (median over rounds) and writes
benchmarks/results/explorer_probe.json (``--out``). ``--rows`` picks configurations, e.g. the
eager ones only, to run the same script against an older checkout (``PYTHONPATH=<checkout>``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import torch

from ovde import Config
from ovde.config import OVDConfig
from ovde.trainer import Trainer

RESULTS = Path(__file__).resolve().parent / "results" / "explorer_probe.json"
ROWS = ("dsac", "doac", "ovde_g", "ovde_q", "ovde_g+compile", "ovde_q+compile")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--rows", nargs="+", choices=ROWS, default=list(ROWS))
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--in-loop", action="store_true")
    args = p.parse_args(argv)
    if args.in_loop:
        return in_loop(args.out.with_name("explorer_in_loop.json") if args.out == RESULTS
                       else args.out)
    rows = tuple(args.rows)
    warnings.filterwarnings("ignore")
    torch.set_num_threads(2)
    acts = {}
    for row in rows:
        algo = row.removesuffix("+compile")
        extra = {"ovd": OVDConfig(compile=True)} if row.endswith("+compile") else {}
        cfg = Config(algo=algo, env_id="Hopper-v5", total_steps=10**6, steps_per_epoch=200,
                     learning_starts=200, eval_episodes=0, buffer_size=1000, **extra)
        tr = Trainer(cfg)
        tr.run_epoch()  # the uniform warm-up; from here on act() uses the explorer
        obs = tr.obs
        for _ in range(5):  # compiles where asked
            tr.act(obs)
        acts[row] = (lambda tr=tr, obs=obs: tr.act(obs))
    times: dict[str, list[float]] = {r: [] for r in rows}
    for r in range(16):
        for row in (rows if r % 2 == 0 else rows[::-1]):
            t = time.perf_counter()
            for _ in range(300):
                acts[row]()
            times[row].append((time.perf_counter() - t) / 300 * 1e6)
    us = {r: statistics.median(v) for r, v in times.items()}
    for r in rows:
        print(f"{r:16s} {us[r]:7.0f} us per act (min {min(times[r]):.0f}, max {max(times[r]):.0f})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"time": time.strftime("%Y-%m-%d %H:%M"),
                                   "torch": torch.__version__, "us_per_act": us,
                                   "rounds_us": times}, indent=1) + "\n")
    return 0


def in_loop(out: Path) -> int:
    from ovde.explorers.sampling import SamplingExplorer

    warnings.filterwarnings("ignore")
    torch.set_num_threads(2)
    results = {}
    for row in ("ovde_g", "ovde_q", "ovde_g+compile", "ovde_q+compile"):
        compiled = row.endswith("+compile")
        cfg = Config(algo=row.removesuffix("+compile"), env_id="Hopper-v5", total_steps=10**6,
                     steps_per_epoch=1000, learning_starts=1000, eval_episodes=0,
                     buffer_size=100_000, ovd=OVDConfig(compile=compiled))
        tr = Trainer(cfg)
        tr.run_epoch()
        tr.run_steps(100)  # compiles where asked; allocator and Adam state warm
        explorers = {"sampling": SamplingExplorer(), "ovd": tr.explorer}
        ms: dict[str, list[float]] = {"sampling": [], "ovd": []}
        for r in range(12):
            for k in (("ovd", "sampling") if r % 2 == 0 else ("sampling", "ovd")):
                tr.explorer = explorers[k]
                t = time.perf_counter()
                tr.run_steps(100)
                ms[k].append((time.perf_counter() - t) / 100 * 1e3)
        tr.close()
        ratio = statistics.median([o / s for o, s in zip(ms["ovd"], ms["sampling"], strict=True)])
        results[row] = {"ms_per_step": {k: statistics.median(v) for k, v in ms.items()},
                        "ratio_ovd_over_sampling": ratio, "rounds_ms": ms}
        print(f"{row:16s} {statistics.median(ms['sampling']):6.2f} ms/step with sampling, "
              f"{statistics.median(ms['ovd']):6.2f} with OVD: {ratio:.3f}x")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"time": time.strftime("%Y-%m-%d %H:%M"),
                               "torch": torch.__version__, **results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
