"""Can a controller that knows the model balance the noisy pendulum? A fidelity check.

    .venv/bin/python studies/idp_controller.py --episodes 20

Table 3 reports about 933 for SAC, DSAC and both OVDEs on N-InvDbPendulum at horizon 100,
i.e. nearly the maximum (about 9.35 per step for 100 steps). Whether that is possible under
our reading of the noise (docs/envs.md) is a property of the env, to be judged by a controller
that knows the model, never by a learner. This script linearises InvertedDoublePendulum-v5
about the upright state at the cart's centre (finite differences of one env step: the
frame_skip physics steps of one action), computes the discrete-time LQR gain (scipy's Riccati
solver), and runs it, reading the true state from MuJoCo and clipping to the action range, on
``ovde/NoisyInvertedDoublePendulum-v0`` with the default noise and with noise off, and
prints the mean, min and max episode return. Writes STUDY/idp_controller.json when ``--out``
is given.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
from scipy.linalg import solve_discrete_are

import ovde.envs  # noqa: F401 - registers the ovde/ ids


def _base(env: gym.Env) -> object:
    return env.unwrapped._env.unwrapped  # type: ignore[attr-defined]


def _state(base: object) -> np.ndarray:
    d = base.data  # type: ignore[attr-defined]
    return np.concatenate([d.qpos, d.qvel]).astype(np.float64)


def _step_from(base: object, x: np.ndarray, u: float) -> np.ndarray:
    nq = base.model.nq  # type: ignore[attr-defined]
    base.set_state(x[:nq], x[nq:])  # type: ignore[attr-defined]
    base.do_simulation(np.array([u]), base.frame_skip)  # type: ignore[attr-defined]
    return _state(base)


def lqr_gain(eps: float = 1e-5, qx: float = 1.0, qa: float = 10.0, r_u: float = 1.0
             ) -> np.ndarray:
    """LQR gain for weights diag(qx, qa, qa, .1, .1, .1) on (cart, hinges, velocities), r_u."""
    env = gym.make("ovde/NoisyInvertedDoublePendulum-v0")
    env.reset(seed=0)
    base = _base(env)
    x0 = np.zeros(2 * base.model.nq)  # type: ignore[attr-defined]
    f0 = _step_from(base, x0, 0.0)
    n = x0.size
    a = np.zeros((n, n))
    for i in range(n):
        dx = np.zeros(n)
        dx[i] = eps
        a[:, i] = (_step_from(base, x0 + dx, 0.0) - _step_from(base, x0 - dx, 0.0)) / (2 * eps)
    b = ((_step_from(base, x0, eps) - _step_from(base, x0, -eps)) / (2 * eps))[:, None]
    del f0
    q = np.diag([qx, qa, qa, 0.1, 0.1, 0.1])
    r = np.array([[r_u]])
    p = solve_discrete_are(a, b, q, r)
    k: np.ndarray = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    env.close()
    return k


def run(k: np.ndarray, episodes: int, noise: bool, seed: int = 0,
        noise_var: tuple[float, float] | None = None) -> list[float]:
    kwargs: dict[str, object] = {} if noise else {"noise_prob": 0.0}
    if noise_var is not None:
        kwargs["noise_var"] = noise_var
    env = gym.make("ovde/NoisyInvertedDoublePendulum-v0", **kwargs)
    base = _base(env)
    out = []
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        total, done = 0.0, False
        while not done:
            u = float(np.clip(-(k @ _state(base))[0], -1.0, 1.0))
            _, r, term, trunc, _ = env.step(np.array([u], dtype=np.float32))
            total += float(r)
            done = term or trunc
        out.append(total)
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--scales", action="store_true",
                   help="also the noise (0.5, 0.1) x 1, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01")
    p.add_argument("--weights", action="store_true",
                   help="also the best of 36 LQR weightings under (0.5, 0.1)")
    args = p.parse_args(argv)
    k = lqr_gain()
    res: dict[str, dict[str, float]] = {}

    def report(name: str, rets: list[float]) -> None:
        res[name] = {"mean": float(np.mean(rets)), "min": float(np.min(rets)),
                     "max": float(np.max(rets)), "episodes": len(rets)}
        print(f"{name:34s} mean {np.mean(rets):7.2f}  min {np.min(rets):7.2f}  "
              f"max {np.max(rets):7.2f}  ({len(rets)} episodes)")

    report("default noise", run(k, args.episodes, True))
    report("no noise", run(k, args.episodes, False))
    if args.scales:
        for scale in (1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01):
            var = (0.5 * scale, 0.1 * scale)
            report(f"noise_var ({var[0]:g}, {var[1]:g})", run(k, args.episodes, True,
                                                              noise_var=var))
    if args.weights:
        best: tuple[float, str, list[float]] | None = None
        for qx in (0.1, 1.0, 10.0):
            for qa in (1.0, 10.0, 100.0):
                for r_u in (0.01, 0.1, 1.0, 10.0):
                    rets = run(lqr_gain(qx=qx, qa=qa, r_u=r_u), args.episodes, True,
                               noise_var=(0.5, 0.1))
                    if best is None or np.mean(rets) > best[0]:
                        best = (float(np.mean(rets)), f"qx {qx:g} qa {qa:g} r {r_u:g}", rets)
        assert best is not None
        report(f"(0.5, 0.1), best weights {best[1]}", best[2])
    if args.out is not None:
        args.out.write_text(json.dumps({"gain": k.tolist(), "returns": res}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
