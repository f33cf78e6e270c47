"""Save and restore an env's state for an exact resume (docs/runs.md, "Exact resume").

``env_state(env)`` is a JSON-able snapshot: every wrapper's step counter, the base env's
``np_random`` and its internal state; ``restore_env_state`` applies it to a fresh env of the same
config.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def _chain(env: gym.Env[Any, Any]) -> list[gym.Env[Any, Any]]:
    chain = [env]
    while isinstance(chain[-1], gym.Wrapper):
        chain.append(chain[-1].env)
    return chain


def env_state(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """A JSON-able snapshot of an env: every wrapper's step counter (``TimeLimit``), the base
    env's ``np_random`` and its internal state.

    The internal state comes from the env's own ``get_state()`` (GridChaos, the noisy MuJoCo
    tasks); for other MuJoCo envs from their ``data`` (qpos, qvel, act, warm start, time); for
    classic-control envs from their ``state`` array. ``kind`` is None when none of these
    exists: such an env restarts its episode on resume (a warning says so).
    """
    u = env.unwrapped
    out: dict[str, Any] = {
        "elapsed_steps": [getattr(w, "_elapsed_steps", None) for w in _chain(env)],
        "np_random": u.np_random.bit_generator.state, "kind": None, "state": None,
    }
    if callable(getattr(u, "get_state", None)):
        out["kind"], out["state"] = "get_state", u.get_state()  # type: ignore[attr-defined]
    elif hasattr(u, "data") and hasattr(u, "model") and hasattr(u.data, "qpos"):
        d = u.data
        out["kind"] = "mujoco"
        out["state"] = {"qpos": d.qpos.tolist(), "qvel": d.qvel.tolist(), "act": d.act.tolist(),
                        "ctrl": d.ctrl.tolist(), "qacc_warmstart": d.qacc_warmstart.tolist(),
                        "time": float(d.time)}
    elif isinstance(getattr(u, "state", None), np.ndarray):
        out["kind"] = "array"
        arr: np.ndarray = u.state  # type: ignore[attr-defined]
        out["state"] = {"value": arr.tolist(), "dtype": str(arr.dtype)}
    return out


def restore_env_state(env: gym.Env[Any, Any], state: dict[str, Any]) -> bool:
    """Apply :func:`env_state`'s snapshot to a freshly reset env of the same config.

    Returns False when the env's internal state could not be restored (then it is left at a
    fresh episode and the caller resets its own episode bookkeeping).
    """
    u = env.unwrapped
    for w, n in zip(_chain(env), state["elapsed_steps"], strict=False):
        if n is not None and hasattr(w, "_elapsed_steps"):
            w._elapsed_steps = n  # type: ignore[attr-defined]
    u.np_random.bit_generator.state = state["np_random"]
    kind, s = state["kind"], state["state"]
    if kind == "get_state":
        u.set_state(s)  # type: ignore[attr-defined]
    elif kind == "mujoco":
        import mujoco

        d = u.data  # type: ignore[attr-defined]
        d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = s["qpos"], s["qvel"], s["act"], s["ctrl"]
        d.time = s["time"]
        mujoco.mj_forward(u.model, d)  # type: ignore[attr-defined]
        d.qacc_warmstart[:] = s["qacc_warmstart"]
    elif kind == "array":
        u.state = np.asarray(s["value"], dtype=s["dtype"])  # type: ignore[attr-defined]
    else:
        return False
    return True


