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
- Pusher's ceiling under v0: a policy whose fingertip spends ``n`` steps in region 0 has an
  expected return per episode of at most ``-(100 * floor + n * extra)``. ``floor`` is the
  least cost of a step in region 1: its control charge (in closed form), plus the object's
  least distance to the goal (their fixed height offset: both slide on the table); the
  fingertip-to-object term can be 0. ``extra`` is what a step in region 0 adds (its charge
  less region 1's). The fingertip starts at y = -0.6, in region 0, so ``n`` is at least the
  fastest exit from it; ``pusher_exit_steps`` finds one by search. The bound is proved given
  ``n``; the fastest exit is measured (a search finds an upper bound on it, not a lower one).
- At a trained policy (``--run RUN``): its deterministic policy's evaluation episodes (seeds
  1000, 1001, ...), the control cost of the perturbed actions (what v0 charges) against the
  cost of the same actions without the noise; their difference is what the noise added to
  this policy's cost.

    python studies/noise_ctrl_cost.py [--steps 20000] [--out studies/noise_ctrl_cost.md]
    python studies/noise_ctrl_cost.py --run studies/noisy_ant/runs/RUN [--episodes 10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import ovde.envs  # noqa: F401  (registers the ovde/ ids)
from ovde.envs.noisy_mujoco import control_cost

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


def clipped_charge(var: float, prob: float, weight: float, scale: float, dims: int) -> float:
    """The expected control charge a step of the zero action pays, in closed form: with
    probability ``prob`` a gust ``n ~ N(0, var)`` per dimension (half-range units), clipped to
    [-1, 1], scaled by ``scale`` to the task's units and charged ``weight * |.|^2``.
    E[min(n^2, 1)] = var * (2 Phi(a) - 1 - 2 a phi(a)) + 2 (1 - Phi(a)), a = 1 / sqrt(var)."""
    from scipy.stats import norm

    a = 1.0 / np.sqrt(var)
    e = var * (2.0 * norm.cdf(a) - 1.0 - 2.0 * a * norm.pdf(a)) + 2.0 * norm.sf(a)
    return float(prob * weight * scale ** 2 * dims * e)


def pusher_exit_steps(seed: int = 0, pop: int = 64, elite: int = 8, iters: int = 20,
                      rng_seed: int = 0) -> tuple[int, float, int]:
    """The fewest steps from reset after which Pusher's fingertip has y >= 0 (region 1) that a
    search over open-loop torque sequences finds, the fingertip's y then, and the fewest steps
    of the best constant torque, where the search starts. First the best
    of the 3^7 constant torques (each joint -2, 0 or 2); then, for k one step fewer each time,
    a cross-entropy search (``pop`` sequences of k torques in [-2, 2] a round, ``elite`` kept,
    ``iters`` rounds, starting from the last sequence that made it) maximises the fingertip's
    y; the first k it cannot bring to y >= 0 ends the search. A search, so the answer bounds
    the fastest exit from above, not from below."""
    import itertools

    import mujoco

    env = gym.make("Pusher-v5")
    env.reset(seed=seed)
    u = env.unwrapped
    m, d = u.model, u.data
    tip = m.body("tips_arm").id
    q0, v0 = d.qpos.copy(), d.qvel.copy()
    rng = np.random.default_rng(rng_seed)

    def reach(seq: np.ndarray) -> tuple[float, int]:
        """The fingertip's highest y over the sequence and the step it first has y >= 0."""
        d.qpos[:], d.qvel[:] = q0, v0
        mujoco.mj_forward(m, d)
        y = -np.inf
        for i, torque in enumerate(seq, start=1):
            d.ctrl[:] = torque
            mujoco.mj_step(m, d, nstep=u.frame_skip)
            y = max(y, float(d.xpos[tip][1]))
            if y >= 0.0:
                return y, i
        return y, len(seq) + 1

    horizon = 60
    best_k, best_y, best_seq = horizon + 1, np.nan, np.zeros((horizon, m.nu))
    for torque in itertools.product((-2.0, 0.0, 2.0), repeat=m.nu):
        seq = np.tile(torque, (min(best_k, horizon), 1))
        y, k = reach(seq)
        if k < best_k:
            best_k, best_y, best_seq = k, y, seq
    constant_k = best_k
    for k in range(best_k - 1, 0, -1):
        mean, std = best_seq[:k].copy(), np.full((k, m.nu), 1.0)
        found = None
        for _ in range(iters):
            seqs = np.clip(mean + std * rng.standard_normal((pop, k, m.nu)), -2.0, 2.0)
            seqs[0] = mean
            ys = np.array([reach(q)[0] for q in seqs])
            if ys.max() >= 0.0:
                found = (float(ys.max()), seqs[int(ys.argmax())])
                break
            top = seqs[np.argsort(ys)[-elite:]]
            mean, std = top.mean(0), top.std(0) + 0.05
        if found is None:
            break
        best_k, (best_y, best_seq) = k, found
    env.close()
    return best_k, best_y, constant_k


def pusher_v0_ceiling(seed: int = 0) -> dict[str, float]:
    """The bound on any policy's expected v0 Pusher return per 100-step episode (module
    docstring), with the fastest exit :func:`pusher_exit_steps` finds from reset ``seed``."""
    env = gym.make("ovde/NoisyPusher-v0", disable_env_checker=True)
    env.reset(seed=seed)
    noise = env.unwrapped.noise
    u = noise.env.unwrapped
    m, d = u.model, u.data
    charge0, charge1 = (clipped_charge(v, noise.noise_prob, u._reward_control_weight, 2.0, m.nu)
                        for v in noise.noise_var)
    dz = abs(float(d.xpos[m.body("object").id][2] - d.xpos[m.body("goal").id][2]))
    floor = charge1 + u._reward_dist_weight * dz
    extra = charge0 - charge1
    n_exit, y_exit, n_constant = pusher_exit_steps(seed)
    env.close()
    return {"charge0": charge0, "charge1": charge1, "height_offset": dz, "floor": floor,
            "extra": extra, "n_exit": float(n_exit), "y_exit": y_exit,
            "n_exit_constant": float(n_constant),
            "ceiling": -(100.0 * floor + n_exit * extra)}


def _ctrl_cost_of(base: gym.Env, action: np.ndarray) -> float:
    """The base v5 task's own control cost of ``action`` (in the noisy task's [-1, 1] units;
    ``base`` is what the noise wraps: Pusher's ``RescaleAction`` to its [-2, 2] torques)."""
    torque = base.action(action) if isinstance(base, gym.ActionWrapper) else action
    return control_cost(base.unwrapped, torque)


def at_policy(run: Path, episodes: int) -> tuple[str, float]:
    """The noise's share of a trained policy's control cost over its evaluation episodes: a
    table row, and its last cell unrounded (the noise's part per episode). The same episodes
    scored under v1 return that much more (v1 sees the same states and charges the commanded
    action)."""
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
            cost = _ctrl_cost_of(base, action)  # the commanded action's
            clean += cost
            charged += cost + float(info["noise_ctrl_cost"])  # the perturbed action's
            region0 += int(info["noise_region"] == 0)
            steps += 1
            done = terminated or truncated
        returns.append(ret)
    e = float(episodes)
    part = (charged - clean) / e
    return (f"| {run.name} | {episodes} | {np.mean(returns):.2f} | {region0 / steps:.3f} | "
            f"{charged / e:.2f} | {clean / e:.2f} | {part:.2f} |"), part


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
              "episode, perturbed actions (v0 charges it) | the same actions without the noise "
              "| the noise's part |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        parts: dict[str, list[float]] = {}
        for run in a.run:
            row, part = at_policy(run, a.episodes)
            print(row, flush=True)
            parts.setdefault(run.name.split("__")[0], []).append(part)
        if len(a.run) > 1:
            print("\n| algorithm | runs | the noise's part per episode, mean over runs | min "
                  "| max |")
            print("|---|---:|---:|---:|---:|")
            for algo, v in parts.items():
                print(f"| {algo} | {len(v)} | {np.mean(v):.2f} | {min(v):.2f} | {max(v):.2f} |")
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
    b = pusher_v0_ceiling()
    need = [(r - 100.0 * b["floor"]) / b["extra"] for r in (25.31, 23.41)]
    lines += ["", "Pusher's ceiling under v0 (the docstring's bound; charges in closed form, "
              f"{b['charge0']:.4f} and {b['charge1']:.4f} a step, beside the measured ones "
              f"above): a step in region 1 costs at least {b['floor']:.4f} (its charge + the "
              f"object-goal height offset {b['height_offset']:.3f}); a step in region 0 adds "
              f"{b['extra']:.4f}. The fastest exit from region 0 found (reset seed 0; the best "
              f"constant torque, {b['n_exit_constant']:.0f} steps, then a cross-entropy search) "
              f"takes {b['n_exit']:.0f} steps "
              f"(fingertip y {b['y_exit']:.4f}). With that many steps in region 0 no policy's "
              f"expected return per episode exceeds {b['ceiling']:.2f}. Table 3's N-Pusher "
              f"DSAC -25.31 needs at most {need[0]:.1f} steps in region 0 and OVDE_G -23.41 at "
              f"most {need[1]:.1f}, each with the object on the goal and the fingertip on the "
              "object from the first step; OVDE_Q -28.51 and DOAC -39.13 are below the "
              "ceiling."]
    text = "\n".join(lines) + "\n"
    a.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
