"""GridChaos stepping speed for one env (issue 3: at least 20,000 steps/s).

Two policies, since a stuck agent skips the collision sweep: uniformly random actions (most
episodes end stuck on a wall, as in early training), and a scripted policy that flies the
noise-free preset E to the goal (every step sweeps). Actions are drawn before timing; the
timed loop is ``env.step`` plus resets. Writes benchmarks/results/env_speed.json.

    .venv/bin/python benchmarks/env_speed.py [--steps 200000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ovde  # noqa: F401  (registers the envs)
from ovde.envs.grid_chaos import GridChaos


def _random(steps: int, seed: int, wrapped: bool = False) -> float:
    env = gym.make("ovde/GridChaos-v0") if wrapped else GridChaos(noise="S")
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 2)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def _scripted(steps: int, seed: int) -> float:
    env = GridChaos(noise="E")
    obs, _ = env.reset(seed=seed)
    below = (env.gate_x, env.chamber_floor_y - env.agent_base)
    done = 0
    elapsed = 0.0
    while done < steps:
        x, y = float(obs[0]), float(obs[1])
        aligned = abs(x - env.gate_x) < 1e-6 and y >= below[1] - 1e-6
        tx, ty = env.goal if aligned else below
        d = math.hypot(tx - x, ty - y)
        a = np.array([math.atan2(ty - y, tx - x) / math.pi,
                      2 * min(d, env.max_move) / env.max_move - 1], dtype=np.float32)
        start = time.perf_counter()
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            obs, _ = env.reset()
        elapsed += time.perf_counter() - start
        done += 1
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "env_speed.json")
    args = parser.parse_args()
    result = {
        "env": "ovde/GridChaos-v0 (GridChaos class, no gym.make wrappers)",
        "steps": args.steps,
        "repeats": args.repeats,
        "random_policy_steps_per_s": max(_random(args.steps, s) for s in range(args.repeats)),
        "random_policy_gym_make_steps_per_s": max(_random(args.steps, s, wrapped=True)
                                                  for s in range(args.repeats)),
        "scripted_policy_steps_per_s": max(_scripted(args.steps, s)
                                           for s in range(args.repeats)),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
