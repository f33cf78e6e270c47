"""The acting path per env step (issue 5): ``Trainer.act`` for each algorithm, interleaved.

    .venv/bin/python benchmarks/explorer_probe.py

One Trainer per configuration on Hopper-v5 (256x256, the defaults), past ``learning_starts``
so that ``act`` runs the policy and the explorer; then 16 interleaved rounds of 300 ``act``
calls on one observation each. The acting cost does not depend on training, so the networks
are the untrained ones. ``+compile`` rows set ``OVDConfig.compile`` (compiled before timing).
Prints microseconds per call (median over rounds) and writes
benchmarks/results/explorer_probe.json.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import torch

from ovde import Config
from ovde.config import OVDConfig
from ovde.train import Trainer

RESULTS = Path(__file__).resolve().parent / "results" / "explorer_probe.json"
ROWS = ("dsac", "doac", "ovde_g", "ovde_q", "ovde_g+compile", "ovde_q+compile")


def main() -> int:
    warnings.filterwarnings("ignore")
    torch.set_num_threads(2)
    acts = {}
    for row in ROWS:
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
    times: dict[str, list[float]] = {r: [] for r in ROWS}
    for r in range(16):
        for row in (ROWS if r % 2 == 0 else ROWS[::-1]):
            t = time.perf_counter()
            for _ in range(300):
                acts[row]()
            times[row].append((time.perf_counter() - t) / 300 * 1e6)
    us = {r: statistics.median(v) for r, v in times.items()}
    for r in ROWS:
        print(f"{r:16s} {us[r]:7.0f} us per act (min {min(times[r]):.0f}, max {max(times[r]):.0f})")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"time": time.strftime("%Y-%m-%d %H:%M"),
                                   "torch": torch.__version__, "us_per_act": us,
                                   "rounds_us": times}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
