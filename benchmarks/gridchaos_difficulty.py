"""How hard is each GridChaos noise preset for a hand-written closed-loop controller?

An upper-bound-style reference for learning curves: it knows the map and steers by waypoints
(below the gate, up through it, to the goal), taking shorter steps where precision matters.
It is not tuned per preset and it is not an ovde algorithm. Also reports uniformly random
actions. Writes benchmarks/results/gridchaos_difficulty.json.

    .venv/bin/python benchmarks/gridchaos_difficulty.py [--episodes 500]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import ovde  # noqa: F401  (registers the envs)
from ovde.envs.grid_chaos import NOISE_PRESETS


def controller(env, obs: np.ndarray) -> np.ndarray:
    """Waypoint steering in [-1, 1]^2 action units (angle / pi, distance mapped to [-1, 1])."""
    e = env.unwrapped
    x, y = float(obs[0]), float(obs[1])
    below_gate = (e.gate_x, e.chamber_floor_y - 0.08)
    if y < e.chamber_floor_y - 0.06:
        tx, ty = below_gate
        if abs(x - tx) < 0.01 and abs(y - ty) < 0.03:  # aligned: go up through the gate
            tx, ty = e.gate_x, e.goal[1]
    else:
        tx, ty = e.gate_x if y < e.chamber_floor_y + 0.06 else e.goal[0], e.goal[1]
    dx, dy = tx - x, ty - y
    dist = math.hypot(dx, dy)
    near_gate = abs(y - e.chamber_floor_y) < 0.12 and abs(x - e.gate_x) < 0.1
    step = min(dist, 0.03 if near_gate and abs(dx) > 0.005 else e.max_move)
    angle = math.atan2(dy, dx)
    return np.array([angle / math.pi, 2.0 * step / e.max_move - 1.0], dtype=np.float32)


def success_rate(noise: str, episodes: int, policy: str, seed: int = 0) -> float:
    env = gym.make("ovde/GridChaos-v0", noise=noise)
    rng = np.random.default_rng(seed)
    hits = 0
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        done = False
        while not done:
            action = (controller(env, obs) if policy == "controller"
                      else rng.uniform(-1, 1, 2).astype(np.float32))
            obs, r, term, trunc, info = env.step(action)
            done = term or trunc
        hits += bool(info["reached_goal"])
        obs, _ = env.reset()
    return hits / episodes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=500)
    args = ap.parse_args()
    rows = {}
    for name in NOISE_PRESETS:
        rows[name] = {"variances": NOISE_PRESETS[name],
                      "controller": success_rate(name, args.episodes, "controller"),
                      "random": success_rate(name, args.episodes, "random")}
        print(f"{name}: variances {NOISE_PRESETS[name]}  controller "
              f"{rows[name]['controller']:.3f}  random {rows[name]['random']:.3f}")
    out = Path(__file__).parent / "results" / "gridchaos_difficulty.json"
    out.write_text(json.dumps({"episodes": args.episodes, "presets": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
