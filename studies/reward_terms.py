"""Where a trained policy's return goes: the task's reward terms per episode.

A MuJoCo v5 task reports its reward's terms in ``info`` (Pusher: ``reward_dist``, the object's
distance to the goal; ``reward_near``, the fingertip's to the object; ``reward_ctrl``, the
control cost; under our v1 noise ``reward_ctrl`` is the commanded action's). Summed over an
episode they give the return, so a gap between two returns splits into the terms' gaps. This
plays each run's deterministic policy (``tanh(mu_T)``, as the evaluation does) on its own
env for ``--episodes`` episodes with reset seeds 1000, 1001, ... and prints, per run, the mean
return and each ``reward_*`` term's mean sum per episode, then checks that the terms add up to
the return (they do on every v5 task that reports all of its terms: the printed residual).
``--zero-action`` adds a reference row per distinct env: the zero action on it with the same seeds
(on Pusher with the noise off it leaves the object where it lies, so its ``reward_dist`` is
what a policy that never pushes the object scores).

``--pusher-static N`` prints what a Pusher policy that never moves the object scores in
``reward_dist`` alone, in expectation over the task's resets: -100 times the mean reset
distance from the object to the goal, over N resets (with its standard error). Every other
term is <= 0, so no such policy's expected return is above it.

    python studies/reward_terms.py RUN [RUN ...] [--episodes 20] [--zero-action]
    (a RUN may also be the output of studies/peer_learning.py --save-model)
    python studies/reward_terms.py --pusher-static 100000
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def episode_terms(agent, env, seed: int) -> tuple[float, dict[str, float]]:  # type: ignore[no-untyped-def]
    """One deterministic episode: its return and the sum of each ``reward_*`` info term
    (``reward_ctrl_applied`` is left out: it is the task's own charge, not a term of v1's
    reward)."""
    obs, _ = env.reset(seed=seed)
    done, ret = False, 0.0
    terms: dict[str, float] = {}
    while not done:
        action, _ = agent.predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(action)
        ret += float(r)
        for k, v in info.items():
            if k.startswith("reward_") and k != "reward_ctrl_applied":
                terms[k] = terms.get(k, 0.0) + float(v)
        done = terminated or truncated
    return ret, terms


def pusher_static_dist(n: int) -> tuple[float, float]:
    """-100 x the object's reset distance to the goal on Pusher-v5 (our v1 env, noise off),
    mean and standard error over resets with seeds 0 .. n-1."""
    import gymnasium as gym

    import ovde.envs  # noqa: F401  (registers the ovde/ ids)

    env = gym.make("ovde/NoisyPusher-v1", noise_prob=0.0, disable_env_checker=True)
    u = env.unwrapped.noise.env.unwrapped
    obj, goal = u.model.body("object").id, u.model.body("goal").id
    d = []
    for seed in range(n):
        env.reset(seed=seed)
        d.append(-100.0 * float(np.linalg.norm(u.data.xpos[obj] - u.data.xpos[goal])))
    env.close()
    return float(np.mean(d)), float(np.std(d, ddof=1) / np.sqrt(n))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="*", help="finished run directories")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--zero-action", action="store_true",
                   help="also a row for the zero action on each distinct env, same seeds")
    p.add_argument("--pusher-static", type=int, default=0, metavar="N",
                   help="print Pusher's reward_dist for a static object over N resets")
    a = p.parse_args(argv)
    if a.episodes <= 0:
        p.error("--episodes must be > 0")
    if a.pusher_static < 0 or (a.pusher_static == 0 and not a.runs):
        p.error("give run directories, or --pusher-static N with N > 0")
    if a.pusher_static:
        mean, se = pusher_static_dist(a.pusher_static)
        print(f"Pusher-v5, the object left where it lies: reward_dist per 100-step episode "
              f"{mean:.3f} +- {se:.3f} (standard error; one episode's std "
              f"{se * np.sqrt(a.pusher_static):.2f}; {a.pusher_static} resets, seeds 0-"
              f"{a.pusher_static - 1})")
    for run in a.runs:
        if not (run / "config.yaml").is_file() and not (run / "model.zip").is_file():
            p.error(f"{run} is not a run directory (no config.yaml) or a peer's output "
                    "(no model.zip: studies/peer_learning.py --save-model)")

    header_done = False
    zero_done: set[str] = set()  # one zero-action row per distinct env
    for run in a.runs:
        agent, env = load_player(run)
        players = [(run.name, agent)]
        env_key = f"{env.spec.id if env.spec else ''} {env.spec.kwargs if env.spec else ''}"
        if a.zero_action and env_key not in zero_done:
            zero_done.add(env_key)
            players.append((f"zero action on {run.name}'s env", ZeroAction(env)))
        for name, player in players:
            rets, sums = [], []
            for ep in range(a.episodes):
                ret, terms = episode_terms(player, env, 1000 + ep)
                rets.append(ret)
                sums.append(terms)
            keys = sorted(sums[0])
            if not header_done:
                print("| run | episodes | mean return | " + " | ".join(keys) + " | residual |")
                print("|---|---:|---:|" + "---:|" * (len(keys) + 1))
                header_done = True
            means = [float(np.mean([s[k] for s in sums])) for k in keys]
            resid = float(np.mean(rets)) - sum(means)
            print(f"| {name} | {a.episodes} | {np.mean(rets):.2f} | "
                  + " | ".join(f"{m:.2f}" for m in means) + f" | {resid:.1e} |", flush=True)
        env.close()
    return 0


def load_player(run: Path):  # type: ignore[no-untyped-def]
    """A run of ours (``ovde.agent.load``) or a peer's output of
    ``studies/peer_learning.py --save-model`` (its ``model.zip`` and ``summary.json``), with
    the env it trained on; both have ``predict(obs, deterministic=True)``."""
    if (run / "config.yaml").is_file():
        from ovde.agent import load

        agent = load(run)
        return agent, agent.make_env(None)
    import json

    import gymnasium as gym

    import ovde.envs  # noqa: F401  (registers the ovde/ ids)

    summary = json.loads((run / "summary.json").read_text())
    if summary["algo"] == "tqc":
        from sb3_contrib import TQC as Peer
    else:
        from stable_baselines3 import SAC as Peer
    return Peer.load(run / "model.zip", device="cpu"), gym.make(summary["env"],
                                                                 **summary["env_kwargs"])


class ZeroAction:
    """Plays the zero action, with an agent's ``predict`` signature."""

    def __init__(self, env) -> None:  # type: ignore[no-untyped-def]
        self.zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)

    def predict(self, obs, deterministic: bool = True):  # type: ignore[no-untyped-def]
        return self.zero, None


if __name__ == "__main__":
    sys.exit(main())
