"""A controller that knows the model, for Pusher: the check docs/envs.md's rule asks for.

Issue 21 (eleventh and twelfth sessions). The question it is for: under which reading of
the noise is Table 3's N-Pusher row (DSAC -25.31, OVDE_G -23.41) possible? It is MPPI (model
predictive path integral control) with the true MuJoCo model as its model: at each step it
samples ``K`` torque sequences of ``H`` steps around its previous plan, rolls each out on a copy
of the simulator's state without noise, scores it by Pusher-v5's own reward (distance of object
to goal, half the fingertip-to-object distance, 0.1 |torque|^2), and plays the first action of
the exponentially weighted mean. Each episode runs on ``ovde/NoisyPusher-v0`` and reports the return
under two readings of the noise: as v0 charges it (the control cost of the perturbed action)
and with the control cost charged on the commanded action (v1, docs/envs.md, "Who pays for
the noise").

Status (the defaults, seeds 0-2): noise-free it reached -60.99, -34.67 and -43.87; with the
noise on, -110.07, -94.82 and -100.99 as charged and -62.88, -44.07 and -49.78 with the
control cost on the commanded action. So the noise costs this planner 49-60 an episode as
charged and 2-9 otherwise. Its noise-free level is short of Table 3's -25.31, so it does
not say whether the row is reached under v1 (that v0 cannot reach it is the ceiling in
``studies/noise_ctrl_cost.py``).

    python studies/pusher_controller.py [--noisy] [--episodes 3] [--K 32] [--H 20]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import ovde.envs  # noqa: F401  (registers the ovde/ ids)


def reward(task, d: mujoco.MjData, torque: np.ndarray) -> float:
    """Pusher-v5's reward (``task``'s ``_get_rew``, with its weights) of the state ``d`` reached
    with ``torque``; ``_get_rew`` itself reads the task's own data, not a scratch copy."""
    m = task.model
    tip, obj, goal = (d.xpos[m.body(n).id] for n in ("tips_arm", "object", "goal"))
    return float(-task._reward_dist_weight * np.linalg.norm(obj - goal)
                 - task._reward_near_weight * np.linalg.norm(obj - tip)
                 - task._reward_control_weight * np.sum(torque ** 2))


def plan(task, d0: mujoco.MjData, mean: np.ndarray, k: int, sigma: float, lam: float,
         scratch: mujoco.MjData, rng: np.random.Generator) -> np.ndarray:
    """One MPPI update of the (H, 7) torque plan ``mean`` from the state ``d0``."""
    m = task.model
    samples = np.clip(mean[None] + sigma * rng.standard_normal((k, *mean.shape)), -2.0, 2.0)
    scores = np.zeros(k)
    for i in range(k):
        mujoco.mj_copyData(scratch, m, d0)
        for h in range(mean.shape[0]):
            scratch.ctrl[:] = samples[i, h]
            mujoco.mj_step(m, scratch, nstep=task.frame_skip)
            scores[i] += reward(task, scratch, samples[i, h])
    w = np.exp((scores - scores.max()) / lam)
    return np.asarray(np.tensordot(w / w.sum(), samples, axes=1))


def episode(seed: int, noisy: bool, k: int, horizon: int, sigma: float,
            lam: float) -> tuple[float, float]:
    """(return as charged, return with the control cost on the commanded action)."""
    env = gym.make("ovde/NoisyPusher-v0", noise_prob=0.5 if noisy else 0.0)
    env.reset(seed=seed)
    task = env.unwrapped.noise.env.unwrapped
    d = task.data
    scratch, rng = mujoco.MjData(task.model), np.random.default_rng(seed)
    mean = np.zeros((horizon, 7))
    charged = commanded = 0.0
    for _ in range(100):
        mean = plan(task, d, mean, k, sigma, lam, scratch, rng)
        torque = mean[0].copy()
        _, r, terminated, truncated, info = env.step((torque / 2.0).astype(np.float32))
        charged += float(r)
        commanded += (float(r) - float(info["reward_ctrl"])
                      - task._reward_control_weight * float(np.sum(torque ** 2)))
        mean = np.vstack([mean[1:], mean[-1:]])
        if terminated or truncated:
            break
    env.close()
    return charged, commanded


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--noisy", action="store_true", help="the task's noise on (default: off)")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--K", type=int, default=32)
    p.add_argument("--H", type=int, default=20)
    p.add_argument("--sigma", type=float, default=0.3)
    p.add_argument("--lam", type=float, default=0.3)
    a = p.parse_args(argv)
    for s in range(a.episodes):
        charged, commanded = episode(s, a.noisy, a.K, a.H, a.sigma, a.lam)
        print(f"seed {s}: return {charged:.2f} (control cost on the commanded action: "
              f"{commanded:.2f})", flush=True)


if __name__ == "__main__":
    main()
