"""How much of a noisy MuJoCo task's reward our action noise charges as control cost.

Our noise (``ovde.envs.noisy.HeteroscedasticActionNoise``) perturbs the action before the base
v5 task steps, and the v5 tasks compute their control cost from the action they are given. So
the agent pays for the noise in its reward, apart from what the noise does to the dynamics.
This measures that charge through the real envs in two ways.

- By region: the zero action from reset states with one region's gust forced on every step;
  the mean of the base task's ``reward_ctrl`` per step, times the gust probability, and per
  100 steps (the horizon). The zero action gives the least total control cost under the
  noise (the expected cost of ``clip(a + noise)`` is symmetric and increasing in each |a_i|),
  so this is the least control cost any policy pays in that region, where without the noise
  the zero action pays 0. It also prints where Pusher's task lies in its region coordinate
  (fingertip y) at reset.
- At a trained policy (``--run RUN``): its deterministic policy's evaluation episodes (seeds
  1000, 1001, ...), the control cost the task charged against the cost of the same actions
  without the noise; their difference is what the noise added to this policy's cost.

    python studies/noise_ctrl_cost.py [--steps 20000] [--out studies/noise_ctrl_cost.md]
    python studies/noise_ctrl_cost.py --run studies/noisy_ant/runs/RUN [--episodes 10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import ovde.envs  # noqa: F401  (registers the ovde/ ids)

TASKS = ("ovde/NoisyAnt-v0", "ovde/NoisyHalfCheetah-v0", "ovde/NoisyHopper-v0",
         "ovde/NoisyPusher-v0")


def ctrl_charge(env_id: str, region: int, steps: int, seed: int = 0) -> float:
    """Mean ``reward_ctrl`` per step of the zero action with region ``region``'s gust on every
    step (negative: a cost), over ``steps`` steps from fresh resets: the task with
    ``noise_prob`` 1 and that region's variance in both regions."""
    var = gym.make(env_id, disable_env_checker=True).unwrapped.noise.noise_var[region]
    env = gym.make(env_id, disable_env_checker=True, noise_prob=1.0, noise_var=(var, var))
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    total, n = 0.0, 0
    env.reset(seed=seed)
    while n < steps:
        _, _, terminated, truncated, info = env.step(zero)
        total += float(info["reward_ctrl"])
        n += 1
        if terminated or truncated:
            env.reset()
    env.close()
    return total / n


def _ctrl_cost_of(base: gym.Env, action: np.ndarray) -> float:
    """The base v5 task's own control cost of ``action`` (in the noisy task's [-1, 1] units;
    ``base`` is what the noise wraps: Pusher's ``RescaleAction`` to its [-2, 2] torques)."""
    torque = base.action(action) if isinstance(base, gym.ActionWrapper) else action
    u = base.unwrapped
    if hasattr(u, "control_cost"):  # Ant, HalfCheetah, Hopper
        return float(u.control_cost(torque))
    return -float(u._get_rew(torque)[1]["reward_ctrl"])  # Pusher


def at_policy(run: Path, episodes: int) -> str:
    """The noise's share of a trained policy's control cost over its evaluation episodes."""
    from ovde.agent import load

    agent = load(run)
    env = agent.make_env(None)
    base = env.unwrapped.noise.env
    charged = clean = 0.0
    steps = region0 = 0
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=1000 + ep)
        done, ret = False, 0.0
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, r, terminated, truncated, info = env.step(action)
            ret += float(r)
            charged -= float(info["reward_ctrl"])
            clean += _ctrl_cost_of(base, action)
            region0 += int(info["noise_region"] == 0)
            steps += 1
            done = terminated or truncated
        returns.append(ret)
    e = float(episodes)
    return (f"| {run.name} | {episodes} | {np.mean(returns):.2f} | {region0 / steps:.3f} | "
            f"{charged / e:.2f} | {clean / e:.2f} | {(charged - clean) / e:.2f} |")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--out", type=Path, default=Path("studies/noise_ctrl_cost.md"))
    p.add_argument("--run", type=Path, action="append", default=[],
                   help="a finished run directory (repeatable): measure at its policy instead")
    p.add_argument("--episodes", type=int, default=10)
    a = p.parse_args(argv)
    if a.run:
        print("| run | episodes | mean return | share of steps in region 0 | control cost per "
              "episode, charged | the same actions without the noise | the noise's part |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for run in a.run:
            print(at_policy(run, a.episodes), flush=True)
        return
    lines = [
        "The control cost our action noise charges (`studies/noise_ctrl_cost.py`): the base "
        "task's `reward_ctrl` under the zero action with a region's gust forced on, times the "
        "gust probability 0.5; per step and per 100 steps (the horizon). It is the least control "
        "cost any policy pays in that region (without the noise the zero action pays 0). "
        f"{a.steps} steps a cell.", "",
        "| task | region 0 (var 0.5), per step | per 100 steps | region 1 (var 0.1), per step "
        "| per 100 steps |", "|---|---:|---:|---:|---:|"]
    for env_id in TASKS:
        prob = gym.make(env_id, disable_env_checker=True).unwrapped.noise.noise_prob  # 0.5
        c = [prob * ctrl_charge(env_id, r, a.steps) for r in (0, 1)]
        lines.append(f"| {env_id} | {c[0]:.4f} | {100 * c[0]:.2f} | {c[1]:.4f} | "
                     f"{100 * c[1]:.2f} |")
    env = gym.make("ovde/NoisyPusher-v0", disable_env_checker=True)
    ys = np.array([env.reset(seed=s)[0][[15, 18, 21]] for s in range(200)])
    (tip_lo, obj_lo, goal_lo), (tip_hi, obj_hi, goal_hi) = ys.min(0), ys.max(0)
    lines += ["", "Pusher's region coordinate (fingertip y, obs[15]; region 0 where y < 0) and the "
              "object's and goal's y at 200 resets: fingertip "
              f"{tip_lo:.3f} to {tip_hi:.3f}, object {obj_lo:.3f} to {obj_hi:.3f}, "
              f"goal {goal_lo:.3f} to {goal_hi:.3f}."]
    text = "\n".join(lines) + "\n"
    a.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
