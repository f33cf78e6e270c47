"""Interleaved A/B: a DSAC update with FastAdam's direct fused-kernel step against the stock
``torch.optim.Adam(fused=True).step`` (the same numbers bit for bit; only the time differs).

    .venv/bin/python benchmarks/adam_ab.py [--rounds 30] [--updates 50]

One learner (256x256 networks, 20 quantiles, batch 256, Hopper's sizes: 11-d observations,
3-d actions, one torch thread) alternates the two modes in rounds of ``--updates`` updates,
the order flipping every round so that load drift hits both alike. Writes per-round times and
the ratio stock / fast (> 1: FastAdam is faster) with its median and quartiles to
benchmarks/results/adam_ab.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch

from ovde import Config
from ovde.learners import base
from ovde.learners.dsac import DSAC
from ovde.replay import Batch


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=30)
    p.add_argument("--updates", type=int, default=50)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "adam_ab.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg = Config(algo="dsac", env_id="Hopper-v5")
    gen = torch.Generator().manual_seed(0)
    learner = DSAC(cfg, 11, 3, gen)
    data = torch.Generator().manual_seed(1)

    def batch() -> Batch:
        b = 256
        return Batch(obs=torch.randn(b, 11, generator=data),
                     action=torch.rand(b, 3, generator=data) * 2 - 1,
                     reward=torch.randn(b, generator=data),
                     next_obs=torch.randn(b, 11, generator=data),
                     terminated=torch.zeros(b))

    batches = [batch() for _ in range(args.updates)]
    for b in batches[:20]:  # warm-up: optimiser state exists, allocator warm
        learner.update(b)

    def timed(fast: bool) -> float:
        base.FAST_ADAM = fast
        t0 = time.perf_counter()
        for b in batches:
            learner.update(b)
        return (time.perf_counter() - t0) / len(batches)

    fast_s, stock_s = [], []
    try:
        for r in range(args.rounds):
            order = (True, False) if r % 2 == 0 else (False, True)
            for mode in order:
                (fast_s if mode else stock_s).append(timed(mode))
    finally:
        base.FAST_ADAM = True
    ratio = np.array(stock_s) / np.array(fast_s)
    q1, med, q3 = (float(x) for x in np.percentile(ratio, [25, 50, 75]))
    out = {
        "what": "DSAC update time, stock Adam(fused=True).step / FastAdam direct kernel call",
        "rounds": args.rounds, "updates_per_round": args.updates,
        "fast_ms_median": 1e3 * float(np.median(fast_s)),
        "stock_ms_median": 1e3 * float(np.median(stock_s)),
        "ratio_median": med, "ratio_q1": q1, "ratio_q3": q3,
        "ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()),
        "rounds_fast_won": int((ratio > 1).sum()),
        "per_round_fast_ms": [1e3 * x for x in fast_s],
        "per_round_stock_ms": [1e3 * x for x in stock_s],
        "torch": torch.__version__, "machine": platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"stock / fast: median {med:.3f} (quartiles {q1:.3f}-{q3:.3f}, "
          f"min {ratio.min():.3f}, max {ratio.max():.3f}); fast won {out['rounds_fast_won']} "
          f"of {args.rounds} rounds; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
