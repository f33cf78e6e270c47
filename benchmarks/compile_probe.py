"""Probe: does torch.compile of the ensemble MLPs speed up a DSAC update on this CPU?

Compiles the critic and actor ensemble forwards (inductor, static shapes), then times the
eager and the compiled learner interleaved, 5 rounds x 20 updates each, Hopper sizes.

    .venv/bin/python benchmarks/compile_probe.py
"""

import time
import warnings

import torch

warnings.filterwarnings("ignore")
from ovde import Config
from ovde.learners import DSAC
from ovde.replay import Batch

torch.set_num_threads(2)
g = torch.Generator().manual_seed(0)
b = 256
bt = Batch(
    torch.randn(b, 11, generator=g),
    torch.rand(b, 3, generator=g) * 2 - 1,
    torch.randn(b, generator=g),
    torch.randn(b, 11, generator=g),
    torch.zeros(b),
)
eager = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))
comp = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))
# compile only the pure forward+loss pieces: critic forward and actor forward
comp.critics.net.forward = torch.compile(comp.critics.net.forward, dynamic=False)
comp.actor.net.forward = torch.compile(comp.actor.net.forward, dynamic=False)
t = time.perf_counter()
for _ in range(3):
    comp.update(bt)
print("compile+3 updates s", round(time.perf_counter() - t, 1), flush=True)
for _ in range(5):
    eager.update(bt)
    comp.update(bt)
te = tc = 0
for r in range(5):
    t = time.perf_counter()
    for _ in range(20):
        eager.update(bt)
    te += time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(20):
        comp.update(bt)
    tc += time.perf_counter() - t
print("eager ups", 100 / te, "compiled-nets ups", 100 / tc, "ratio", te / tc)
