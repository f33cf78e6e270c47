"""A peer's learning level on one of our tasks: Stable-Baselines3 SAC (or sb3-contrib TQC).

Our DSAC's level on N-Pusher, with the noise and without it, is 11-16 below Table 3's noisy
DSAC (docs/reproduction.md, "N-Pusher on v1, first runs"). That leaves two explanations that a
run of a trusted peer, on the same env and at the same budget, tells apart: our learner (its
code or the paper's hyperparameters as we set them) or the task and the budget (Pusher-v5 at
135,000 steps). The peer runs at its library's defaults (networks 256x256, lr 3e-4, batch
256, tau 0.005, gamma 0.99, the entropy coefficient learned with target -dim(A), one update
after every env step) with our warm-up length (``--learning-starts``, uniform random actions,
SB3's warm-up) on the env made by ``gymnasium.make(ENV, **ENV_KWARGS)``.

Every ``--eval-every`` env steps it plays ``--eval-episodes`` deterministic episodes
(SB3's ``evaluate_policy``) on a second env seeded ``seed + 1000`` once, and appends a row to
``OUT/metrics.csv`` as it goes. At the end ``OUT/summary.json`` holds the mean evaluation
return of the evaluations in the last ``--window`` env steps (10,000: the env steps of our
runs' last 100 epochs, Table 3's metric at 1250 training epochs) and the run's settings;
``--save-model`` also keeps the final model, ``OUT/model.zip``, which
``studies/reward_terms.py OUT`` plays like a run of ours.

    python studies/peer_learning.py --env ovde/NoisyPusher-v1 --env-kwargs '{"noise_prob": 0.0}' \\
        --steps 135000 --learning-starts 10000 --seed 0 --out studies/pusher_peer/sac_calm_s0
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ovde.envs  # noqa: F401  (registers the ovde/ ids)

ALGOS = ("sac", "tqc")


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def window_mean(rows: list[dict[str, float]], total_steps: int, window: int) -> float:
    """Mean ``eval_return_mean`` of the evaluations at env steps > ``total_steps - window``."""
    tail = [r["eval_return_mean"] for r in rows if r["env_steps"] > total_steps - window]
    if not tail:
        raise ValueError(f"no evaluation in the last {window} env steps of {total_steps}")
    return float(np.mean(tail))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", required=True, help="a gymnasium id (ovde/ ids are registered)")
    p.add_argument("--env-kwargs", default="{}", help="JSON object passed to gymnasium.make")
    p.add_argument("--algo", choices=ALGOS, default="sac")
    p.add_argument("--steps", type=int, default=135_000)
    p.add_argument("--learning-starts", type=int, default=10_000)
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--window", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--save-model", action="store_true",
                   help="save the final model as OUT/model.zip (for studies/reward_terms.py; "
                        "git ignores it)")
    a = p.parse_args(argv)
    for name in ("steps", "eval_every", "eval_episodes", "window", "threads"):
        if getattr(a, name) <= 0:
            p.error(f"--{name.replace('_', '-')} must be > 0")
    if not 0 <= a.learning_starts < a.steps:
        p.error("--learning-starts must be in [0, --steps)")
    try:
        a.env_kwargs = json.loads(a.env_kwargs)
    except json.JSONDecodeError as e:
        p.error(f"--env-kwargs is not JSON: {e}")
    if not isinstance(a.env_kwargs, dict):
        p.error("--env-kwargs must be a JSON object")
    if (a.steps // a.eval_every) * a.eval_every <= a.steps - a.window:
        p.error("no evaluation would fall in the last --window env steps: "
                "--window must be >= the distance from the last multiple of --eval-every "
                "to --steps")
    if (a.out / "summary.json").exists():
        p.error(f"{a.out}/summary.json exists: this run is done (pick another --out)")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    torch.set_num_threads(a.threads)
    try:
        env = Monitor(gym.make(a.env, **a.env_kwargs))
        eval_env = Monitor(gym.make(a.env, **a.env_kwargs))
    except (gym.error.Error, TypeError, ValueError) as e:
        print(f"peer_learning: cannot make {a.env} with {a.env_kwargs}: {e}", file=sys.stderr)
        return 2
    eval_env.reset(seed=a.seed + 1000)
    if a.algo == "sac":
        model: Any = SAC("MlpPolicy", env, learning_starts=a.learning_starts, seed=a.seed,
                         device="cpu", verbose=0)
    else:
        from sb3_contrib import TQC
        model = TQC("MlpPolicy", env, learning_starts=a.learning_starts, seed=a.seed,
                    device="cpu", verbose=0)
    a.out.mkdir(parents=True, exist_ok=True)
    fields = ["env_steps", "wall_s", "eval_return_mean", "eval_return_std"]
    rows: list[dict[str, float]] = []
    start = time.perf_counter()
    with open(a.out / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()

        class Eval(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps % a.eval_every == 0:
                    out = evaluate_policy(self.model, eval_env, a.eval_episodes,
                                          deterministic=True)
                    mean, std = float(out[0]), float(out[1])  # type: ignore[arg-type]
                    row = {"env_steps": self.num_timesteps,
                           "wall_s": round(time.perf_counter() - start, 1),
                           "eval_return_mean": mean, "eval_return_std": std}
                    rows.append(row)
                    writer.writerow(row)
                    f.flush()
                    print(f"[peer_learning] {self.num_timesteps}/{a.steps} "
                          f"eval {mean:.2f} ({row['wall_s']} s)", flush=True)
                return True

        model.learn(total_timesteps=a.steps, callback=Eval(), progress_bar=False)
    import sb3_contrib
    import stable_baselines3
    summary = {
        "algo": a.algo, "env": a.env, "env_kwargs": a.env_kwargs, "seed": a.seed,
        "steps": a.steps, "learning_starts": a.learning_starts, "eval_every": a.eval_every,
        "eval_episodes": a.eval_episodes, "window": a.window,
        "last_window_eval_return": window_mean(rows, a.steps, a.window),
        "wall_s": round(time.perf_counter() - start, 1),
        "env_steps_per_s": round(a.steps / (time.perf_counter() - start), 1),
        "versions": {"stable_baselines3": stable_baselines3.__version__,
                     "sb3_contrib": sb3_contrib.__version__, "torch": torch.__version__,
                     "gymnasium": gym.__version__, "python": platform.python_version()},
        "commit": _commit(),
    }
    if a.save_model:
        model.save(a.out / "model.zip")
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
