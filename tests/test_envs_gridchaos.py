"""GridChaos (Section 5.2, Appendix D.1, E.3, E.4): API, seeding, noise, geometry, difficulty."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ovde  # noqa: F401  (registers the envs)
from ovde.envs import ENV_IDS, GRID_CHAOS_ID, register_envs
from ovde.envs.grid_chaos import NOISE_PRESETS, GridChaos, quadrant_of, resolve_noise


def _act(angle: float, dist: float, max_move: float) -> np.ndarray:
    """The action for a move of ``dist`` at ``angle`` radians (inverse of Table 2's mapping)."""
    return np.array([angle / math.pi, 2.0 * dist / max_move - 1.0], dtype=np.float32)


def scripted_action(env: GridChaos, obs: np.ndarray) -> np.ndarray:
    """Head for a point below the gate's centre, then straight up through it to the goal."""
    x, y = float(obs[0]), float(obs[1])
    below = (env.gate_x, env.chamber_floor_y - env.agent_base)
    aligned = abs(x - env.gate_x) < 1e-6 and y >= below[1] - 1e-6
    tx, ty = env.goal if aligned else below
    d = math.hypot(tx - x, ty - y)
    return _act(math.atan2(ty - y, tx - x), min(d, env.max_move), env.max_move)


def test_registered_idempotently() -> None:
    register_envs()
    register_envs()
    for env_id in ENV_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_no_warnings(render_mode: str | None) -> None:
    env = gym.make(GRID_CHAOS_ID, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_presets_match_tables() -> None:
    # Table 5 rows (quadrants 1-4) and Table 6 rows ("1&4", "2&3").
    assert resolve_noise("S") == (0.1, 0.5, 0.5, 0.1)
    assert resolve_noise("a") == (0.0, 0.5, 0.1, 0.1)
    assert resolve_noise("E") == (0.0, 0.0, 0.0, 0.0)
    assert resolve_noise("F") == (0.5, 0.1, 0.1, 0.5)
    assert resolve_noise("J") == (0.005, 0.001, 0.001, 0.005)
    assert set(NOISE_PRESETS) == set("SABCDEFGHIJ")
    assert GridChaos().noise_variances == NOISE_PRESETS["S"]
    assert resolve_noise([0.2, 0.3, 0.4, 0.0]) == (0.2, 0.3, 0.4, 0.0)
    with pytest.raises(ValueError):
        resolve_noise("Z")
    with pytest.raises(ValueError):
        resolve_noise([0.1, 0.1, -0.1, 0.1])


def test_quadrants_numbered_as_paper() -> None:
    assert [quadrant_of(0.5, 0.5), quadrant_of(-0.5, 0.5), quadrant_of(-0.5, -0.5),
            quadrant_of(0.5, -0.5)] == [1, 2, 3, 4]


def test_reset_in_start_rectangle_and_info() -> None:
    env = GridChaos()
    for seed in range(50):
        obs, info = env.reset(seed=seed)
        assert env.start_low[0] <= obs[0] <= env.start_high[0]
        assert env.start_low[1] <= obs[1] <= env.start_high[1]
        assert info["quadrant"] in (2, 3)
        assert info["reached_goal"] is False and info["stuck"] is False
    _, _, _, _, info = env.step(env.action_space.sample())
    assert set(info) >= {"reached_goal", "stuck", "quadrant", "action_noise"}


def _rollout(env: gym.Env, seed: int, steps: int = 100) -> list[np.ndarray]:
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        out.append(obs)
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_same_seed_same_trajectory() -> None:
    a = _rollout(GridChaos(), seed=7, steps=300)
    b = _rollout(GridChaos(), seed=7, steps=300)
    c = _rollout(GridChaos(), seed=8, steps=300)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_zero_noise_is_the_noiseless_map() -> None:
    # Preset E: x' = x + d cos(pi a0), y' = y + d sin(pi a0), d = max_move (a1 + 1) / 2.
    env = GridChaos(noise="E")
    obs, _ = env.reset(seed=3)
    x, y = env.position
    for a in ([0.0, 0.0], [0.25, -0.5], [-0.1, 1.0], [0.5, -1.0]):
        action = np.array(a, dtype=np.float32)
        obs, _, _, _, info = env.step(action)
        d = env.max_move * (float(action[1]) + 1.0) / 2.0
        x += d * math.cos(math.pi * float(action[0]))
        y += d * math.sin(math.pi * float(action[0]))
        assert env.position == (x, y)
        assert np.array_equal(info["action_noise"], np.zeros(2))
    # Same seed, explicit zero variances: same trajectory as the preset.
    assert all(np.array_equal(p, q) for p, q in zip(
        _rollout(GridChaos(noise="E"), 5), _rollout(GridChaos(noise=(0, 0, 0, 0)), 5),
        strict=True))


def test_noise_variance_per_quadrant() -> None:
    # Start at the centre of each quadrant, with moves so short (max_move = 1e-9) that the
    # agent stays in it; every sample is labelled by the quadrant it acted from. With n samples
    # the sample variance has relative standard error sqrt(2 / n) (< 1.6% at n >= 8,000); the
    # tolerance is 6%.
    variances = (0.1, 0.5, 0.02, 0.3)
    samples: dict[int, list[np.ndarray]] = {1: [], 2: [], 3: [], 4: []}
    for cx, cy in ((0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)):
        env = GridChaos(noise=variances, start_low=(cx, cy), start_high=(cx, cy),
                        max_move=1e-9, max_steps=10_000)
        env.reset(seed=11)
        still = np.array([0.0, -1.0], dtype=np.float32)
        for _ in range(8_000):
            _, _, _, _, info = env.step(still)
            samples[info["quadrant"]].append(info["action_noise"])
    for q, var in zip((1, 2, 3, 4), variances, strict=True):
        noise = np.asarray(samples[q])
        assert len(noise) == 8_000, q
        np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=4 * math.sqrt(var / len(noise)))
        np.testing.assert_allclose(noise.var(axis=0), var, rtol=0.06)


def test_walls_stick() -> None:
    env = GridChaos(noise="E")
    obs, _ = env.reset(seed=0)
    left = _act(math.pi, env.max_move, env.max_move)
    stuck_at = None
    for _ in range(20):
        obs, _, term, trunc, info = env.step(left)
        if info["stuck"]:
            stuck_at = env.position
            break
    assert stuck_at is not None
    # Stopped at first contact: the left base vertex on the border x = -1.
    assert stuck_at[0] == pytest.approx(-1.0 + env.agent_base / 2, abs=1e-12)
    for action in ([0.0, 1.0], [0.5, 1.0], [-0.5, 0.3]):
        obs, _, term, trunc, info = env.step(np.array(action, dtype=np.float32))
        assert env.position == stuck_at and info["stuck"] and not term
    assert env.reset(seed=1)[1]["stuck"] is False


def test_sweep_catches_a_jump_over_a_thin_wall() -> None:
    # A move that starts and ends clear of a wall but crosses it must stick.
    env = GridChaos(noise="E", interior_walls=[(0.0, -0.5, 0.0, 0.5)], start_low=(-0.1, 0.0),
                    start_high=(-0.1, 0.0))
    env.reset(seed=0)
    _, _, _, _, info = env.step(_act(0.0, env.max_move, env.max_move))
    assert info["stuck"]
    assert env.position[0] == pytest.approx(-env.agent_base / 2)
    # A wall endpoint hitting a slanted edge: the wall's tip lies in the triangle's path
    # but no vertex path crosses the wall.
    env = GridChaos(noise="E", interior_walls=[(0.03, 0.1, 0.03, 0.9)], start_low=(0.0, 0.0),
                    start_high=(0.0, 0.0))
    env.reset(seed=0)
    _, _, _, _, info = env.step(_act(math.pi / 2, env.max_move, env.max_move))
    assert info["stuck"]
    # Contact when the right leg (x = h - (y' + h) / 2 relative) meets the tip at x = 0.03:
    # 0.03 = 0.05 - (y_rel + 0.05) / 2 -> y_rel = -0.01, so the agent's y = 0.1 + 0.01
    # (move fraction 0.55 of 0.2).
    assert env.position == pytest.approx((0.0, 0.11), abs=1e-12)


@pytest.mark.parametrize("offset_in_half_widths, passes", [
    (0.0, True), (0.9, True), (-0.9, True), (1.1, False), (-1.1, False), (3.0, False)])
def test_gate(offset_in_half_widths: float, passes: bool) -> None:
    # A straight move up through the gate from below it, the reference point off the gate's
    # centre line by a multiple of the gate's half-width (0.15 * base).
    probe = GridChaos(noise="E")
    half_width = 0.5 * probe.gate_ratio * probe.agent_base
    x0 = probe.gate_x + offset_in_half_widths * half_width
    y0 = probe.chamber_floor_y - probe.agent_base
    env = GridChaos(noise="E", start_low=(x0, y0), start_high=(x0, y0))
    env.reset(seed=0)
    up = _act(math.pi / 2, env.max_move, env.max_move)
    _, _, _, _, info = env.step(up)
    assert info["stuck"] is (not passes)
    if passes:
        assert env.position[1] > env.chamber_floor_y + env.agent_base / 2  # fully through


def test_scripted_policy_reaches_goal_in_E() -> None:
    env = gym.make(GRID_CHAOS_ID, noise="E")
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        total = 0.0
        for t in range(100):  # noqa: B007
            obs, reward, term, trunc, info = env.step(scripted_action(env.unwrapped, obs))
            total += float(reward)
            if term or trunc:
                break
        assert term and not trunc and info["reached_goal"] and total == 100.0, seed
        assert t + 1 <= 100


def test_random_actions_rarely_reach_goal_under_S() -> None:
    env = GridChaos(noise="S")
    env.action_space.seed(0)
    reached = 0
    for seed in range(1_000):
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                break
        reached += int(term)
    assert reached < 5  # well under 1% of 1,000


def test_truncates_after_max_steps() -> None:
    env = GridChaos(noise="E")
    env.reset(seed=0)
    still = np.array([0.0, -1.0], dtype=np.float32)
    for t in range(1, 101):
        _, reward, term, trunc, _ = env.step(still)
        assert not term and reward == 0.0
        assert trunc is (t == 100)


def test_render_draws_the_map() -> None:
    env = GridChaos(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img is not None and img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert (img == 0).all(axis=-1).any()  # walls
    assert (img == (0, 200, 220)).all(axis=-1).any()  # the agent
    assert GridChaos().render() is None


def test_rejects_a_start_rectangle_on_a_wall() -> None:
    with pytest.raises(ValueError):
        GridChaos(start_low=(-0.2, 0.4), start_high=(0.2, 0.6))
