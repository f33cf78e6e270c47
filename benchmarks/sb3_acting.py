"""Acting overhead of ovde.integrations.sb3.OVDTQC against plain sb3-contrib TQC, side by side.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/sb3_acting.py               # ~2 minutes
    PYTHONPATH=$PWD .venv/bin/python benchmarks/sb3_acting.py --quick       # smoke run

Variants, all TQC's defaults (net_arch 256x256, 25 quantiles x 2 critics, batch 256) in one
process, built with the same seed:

* ``tqc``: sb3-contrib TQC;
* ``off``: OVDTQC with explore_step = 0 (it acts through TQC's own ``_sample_action``: the
  noise floor of the comparison, its ratio should be 1);
* ``ovd``: OVDTQC with OVDConfig() (the paper's settings);
* ``oac``: OVDTQC with explorer="oac" (DOAC, OACConfig()).

Two measurements, each in interleaved rounds (tqc, off, ovd, oac, tqc, off, ...) so that drift
on a shared machine hits every variant alike; a variant's per-round time is divided by the same
round's ``tqc`` time and the JSON gives the median ratio and its min..max over the rounds:

* ``acting``: one ``_sample_action`` call (what ``collect_rollouts`` calls once per VecEnv step:
  SB3's ``predict`` for TQC; actor, explorer, eps, diagnostics for OVDTQC) at ``--n-envs``
  observations taken from a random rollout, ``--calls`` calls per round;
* ``in_loop``: ``model.learn(--steps, reset_num_timesteps=False)`` with learning_starts passed
  and train_freq = gradient_steps = 1: collection plus one TQC update per env step, one env,
  ``--loop-rounds`` rounds.

torch runs on ``--threads`` threads (1 by default: the machine is shared). Results:
benchmarks/results/sb3_acting.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

import ovde  # noqa: F401  (registers the envs)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "sb3_acting.json"
VARIANTS = ("tqc", "off", "ovd", "oac")


def make_model(variant: str, env: Any, seed: int) -> Any:
    from sb3_contrib import TQC
    from stable_baselines3.common.logger import configure

    from ovde.config import OVDConfig
    from ovde.integrations.sb3 import OVDTQC

    common = {"learning_starts": 256, "seed": seed, "device": "cpu", "buffer_size": 100_000}
    if variant == "tqc":
        model = TQC("MlpPolicy", env, **common)
    elif variant == "off":
        model = OVDTQC("MlpPolicy", env, explorer_config=OVDConfig(explore_step=0.0), **common)
    elif variant == "ovd":
        model = OVDTQC("MlpPolicy", env, explorer="ovd", **common)
    else:
        model = OVDTQC("MlpPolicy", env, explorer="oac", **common)
    model.set_logger(configure(None, []))
    return model


def rollout_observations(env_id: str, n: int, seed: int) -> np.ndarray:
    """n observations from a uniform-random rollout (resets when an episode ends)."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.asarray(out, dtype=np.float32)


def time_acting(model: Any, obs: np.ndarray, n_envs: int, calls: int) -> float:
    """ms per ``_sample_action`` call at batches of n_envs observations."""
    t0 = time.perf_counter()
    for i in range(calls):
        start = (i * n_envs) % (len(obs) - n_envs)
        model._last_obs = obs[start:start + n_envs]
        model._sample_action(learning_starts=0, n_envs=n_envs)
    return (time.perf_counter() - t0) * 1e3 / calls


def summarise(rounds: dict[str, list[float]]) -> dict[str, Any]:
    base = rounds["tqc"]
    out: dict[str, Any] = {}
    for v, ms in rounds.items():
        ratios = [a / b for a, b in zip(ms, base, strict=True)]
        out[v] = {"ms_median": statistics.median(ms), "ms_rounds": ms,
                  "ratio_to_tqc_median": statistics.median(ratios),
                  "ratio_to_tqc_min": min(ratios), "ratio_to_tqc_max": max(ratios)}
    return out


def markdown(result: dict[str, Any]) -> str:
    """The table docs/sb3.md quotes: median ms and median ratio to TQC (min..max over rounds)."""
    lines = ["| measurement | " + " | ".join(VARIANTS) + " |",
             "|---|" + "---|" * len(VARIANTS)]
    rows = [(f"`_sample_action`, {k}", v) for k, v in result["acting"].items()]
    rows.append(("env step + 1 update (in loop)", result["in_loop"]))
    for name, stats in rows:
        cells = [f"{s['ms_median']:.2f} ms, x{s['ratio_to_tqc_median']:.2f} "
                 f"({s['ratio_to_tqc_min']:.2f}..{s['ratio_to_tqc_max']:.2f})"
                 for s in (stats[v] for v in VARIANTS)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="ovde/NoisyHopper-v0")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--calls", type=int, default=200)
    p.add_argument("--n-envs", type=int, nargs="+", default=[1, 4])
    p.add_argument("--steps", type=int, default=25, help="env steps per in-loop round")
    p.add_argument("--loop-rounds", type=int, default=12)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="2 rounds of a few calls (smoke)")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args()
    if args.quick:
        args.rounds, args.calls, args.steps, args.loop_rounds = 2, 20, 10, 2
    torch.set_num_threads(args.threads)

    import sb3_contrib
    import stable_baselines3
    from stable_baselines3.common.env_util import make_vec_env

    obs = rollout_observations(args.env, 512, args.seed)
    result: dict[str, Any] = {
        "time": time.strftime("%Y-%m-%d %H:%M"), "env": args.env, "threads": args.threads,
        "rounds": args.rounds, "calls": args.calls, "steps": args.steps,
        "loop_rounds": args.loop_rounds,
        "torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__, "python": platform.python_version(),
        "machine": platform.machine(), "acting": {}, "in_loop": {},
        "models": "TQC defaults: net_arch 256x256, n_quantiles 25, n_critics 2, batch 256",
    }

    for n_envs in args.n_envs:
        env = make_vec_env(args.env, n_envs=n_envs, seed=args.seed)
        models = {v: make_model(v, env, args.seed) for v in VARIANTS}
        for v in VARIANTS:  # untimed warm-up
            time_acting(models[v], obs, n_envs, 10)
        rounds: dict[str, list[float]] = {v: [] for v in VARIANTS}
        for _ in range(args.rounds):
            for v in VARIANTS:
                rounds[v].append(time_acting(models[v], obs, n_envs, args.calls))
        result["acting"][f"n_envs={n_envs}"] = summarise(rounds)
        env.close()
        print(f"acting n_envs={n_envs}:",
              {v: round(s["ratio_to_tqc_median"], 3)
               for v, s in result["acting"][f"n_envs={n_envs}"].items()})

    env_models = {}
    for v in VARIANTS:
        env = make_vec_env(args.env, n_envs=1, seed=args.seed)
        model = make_model(v, env, args.seed)
        model.learn(total_timesteps=model.learning_starts + 20)  # warm-up past learning_starts
        env_models[v] = model
    rounds = {v: [] for v in VARIANTS}
    for _ in range(args.loop_rounds):
        for v in VARIANTS:
            t0 = time.perf_counter()
            env_models[v].learn(total_timesteps=args.steps, reset_num_timesteps=False)
            rounds[v].append((time.perf_counter() - t0) * 1e3 / args.steps)
    result["in_loop"] = summarise(rounds)
    print("in loop (ms per env step incl. one update):",
          {v: round(s["ms_median"], 2) for v, s in result["in_loop"].items()})

    print(markdown(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
