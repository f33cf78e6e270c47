"""How hard is each GridChaos noise preset, under each noise model, for a map-aware controller?

An upper-bound-style reference for learning curves: the fraction of episodes that reach the
goal for :class:`ovde.envs.grid_chaos_oracle.GateCreepOracle` (knows the map, closed loop,
steps limited by its clearance to the walls, so it creeps through the gate; the same for every
preset) and for uniformly random actions, for the presets S and A-J of Tables 5 and 6. Not an
ovde algorithm. Each (model, preset, policy) runs ``--episodes`` episodes on one env seeded
``--seed`` at the first reset (the random policy's actions come from its own generator, seeded
the same). Per preset: the oracle's fraction reaching the goal, its fraction ending stuck on a
wall, its mean steps to the goal (episodes that reach it), and random actions' fraction
reaching the goal. Writes benchmarks/results/gridchaos_difficulty.json; with one
``--noise-model`` only that model's entry is replaced.

    .venv/bin/python benchmarks/gridchaos_difficulty.py                      # both models, 500
    .venv/bin/python benchmarks/gridchaos_difficulty.py --noise-model mapped --episodes 200
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ovde  # noqa: F401  (registers the envs)
from ovde.envs.grid_chaos import NOISE_MODELS, NOISE_PRESETS
from ovde.envs.grid_chaos_oracle import GateCreepOracle

OUT = Path(__file__).parent / "results" / "gridchaos_difficulty.json"


def success_rate(noise: str, noise_model: str, episodes: int, policy: str,
                 seed: int = 0) -> tuple[float, float, float | None]:
    """(Fraction of episodes that reach the goal, fraction that end stuck on a wall, mean
    steps of the episodes that reach it or None)."""
    env = gym.make("ovde/GridChaos-v0", noise=noise, noise_model=noise_model)
    oracle = GateCreepOracle(env)
    rng = np.random.default_rng(seed)
    hits = stuck = 0
    steps_to_goal = []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        t = 0
        while True:
            t += 1
            action = (oracle(obs) if policy == "oracle"
                      else rng.uniform(-1.0, 1.0, 2).astype(np.float32))
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                break
        hits += bool(info["reached_goal"])
        stuck += bool(info["stuck"])
        if info["reached_goal"]:
            steps_to_goal.append(t)
        obs, _ = env.reset()
    mean_steps = round(float(np.mean(steps_to_goal)), 1) if steps_to_goal else None
    return hits / episodes, stuck / episodes, mean_steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-model", choices=[*NOISE_MODELS, "both"], default="both")
    args = ap.parse_args()
    models = list(NOISE_MODELS) if args.noise_model == "both" else [args.noise_model]
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    if "models" not in data:  # the file's layout before the noise models
        data = {"models": {}}
    for model in models:
        t0 = time.perf_counter()
        rows = {}
        for name, variances in NOISE_PRESETS.items():
            oracle, oracle_stuck, oracle_steps = success_rate(name, model, args.episodes,
                                                              "oracle", args.seed)
            rand, _, _ = success_rate(name, model, args.episodes, "random", args.seed)
            rows[name] = {"variances": list(variances), "oracle": oracle,
                          "oracle_stuck": oracle_stuck, "oracle_steps_to_goal": oracle_steps,
                          "random": rand}
            print(f"{model} {name}: variances {variances}  oracle {oracle:.3f} "
                  f"(stuck {oracle_stuck:.3f}, {oracle_steps} steps)  random {rand:.3f}",
                  flush=True)
        data["models"][model] = {"episodes": args.episodes, "seed": args.seed,
                                 "wall_s": round(time.perf_counter() - t0, 1), "presets": rows}
    data["command"] = ("benchmarks/gridchaos_difficulty.py --noise-model <model> "
                       "--episodes <episodes> --seed <seed>, per entry of models")
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
