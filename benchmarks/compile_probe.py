"""Probe: does torch.compile of the ensemble MLPs speed up a DSAC update on this CPU?

Compiles the critic and actor ensemble forwards (inductor, static shapes), then times the
eager and the compiled learner interleaved, 5 rounds x 20 updates each, Hopper sizes
(obs 11, act 3), 256x256, batch 256, 2 threads.

    .venv/bin/python benchmarks/compile_probe.py
"""

import time
import warnings

import torch

from ovde import Config
from ovde.learners import DSAC
from ovde.replay import Batch


def main() -> None:
    warnings.filterwarnings("ignore")
    torch.set_num_threads(2)
    g = torch.Generator().manual_seed(0)
    b = 256
    batch = Batch(torch.randn(b, 11, generator=g), torch.rand(b, 3, generator=g) * 2 - 1,
                  torch.randn(b, generator=g), torch.randn(b, 11, generator=g), torch.zeros(b))
    eager = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))
    comp = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))
    comp.critics.net.forward = torch.compile(comp.critics.net.forward, dynamic=False)
    comp.actor.net.forward = torch.compile(comp.actor.net.forward, dynamic=False)
    t = time.perf_counter()
    for _ in range(3):
        comp.update(batch)
    print(f"compile + 3 updates: {time.perf_counter() - t:.1f} s", flush=True)
    for _ in range(5):
        eager.update(batch)
        comp.update(batch)
    t_eager = t_comp = 0.0
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(20):
            eager.update(batch)
        t_eager += time.perf_counter() - t
        t = time.perf_counter()
        for _ in range(20):
            comp.update(batch)
        t_comp += time.perf_counter() - t
    print(f"eager {100 / t_eager:.1f} updates/s, compiled nets {100 / t_comp:.1f} updates/s, "
          f"ratio compiled/eager {t_eager / t_comp:.2f}")


if __name__ == "__main__":
    main()
