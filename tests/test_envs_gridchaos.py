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
from ovde.envs.grid_chaos import (
    MAX_STEP_UNITS,
    NOISE_MODELS,
    NOISE_PRESETS,
    GridChaos,
    quadrant_of,
    resolve_noise,
)
from ovde.envs.grid_chaos_oracle import GateCreepOracle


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


@pytest.mark.parametrize("noise_model", NOISE_MODELS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_no_warnings(render_mode: str | None, noise_model: str) -> None:
    env = gym.make(GRID_CHAOS_ID, render_mode=render_mode, noise_model=noise_model)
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


def test_the_random_stream_does_not_depend_on_the_actions() -> None:
    # Every episode draws its start and 2 normals per step whatever the actions (moving,
    # standing still, stuck on a wall), so until an episode reaches the goal, runs of one seed
    # see the same evaluation episodes whatever they learned (studies/eval_stream.py).
    rng = np.random.default_rng(0)
    states = []
    for policy in ("still", "random", "wall"):
        env = GridChaos()
        env.reset(seed=11)
        stuck_seen = False
        for _ in range(3):  # episodes
            env.reset()
            done = False
            while not done:
                a = {"still": np.array([0.0, -1.0]), "random": rng.uniform(-1, 1, 2),
                     "wall": np.array([0.5, 1.0])}[policy].astype(np.float32)  # wall: up
                _, _, term, trunc, info = env.step(a)
                assert not term
                stuck_seen |= bool(info["stuck"])
                done = trunc
        if policy == "wall":
            assert stuck_seen  # the stuck steps draw too
        states.append(env.np_random.bit_generator.state)
    assert states[0] == states[1] == states[2]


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


@pytest.mark.parametrize("noise_model", NOISE_MODELS)
def test_drawn_noise_variance_per_quadrant(noise_model: str) -> None:
    # Start at the centre of each quadrant, with moves so short (max_move = 1e-9) that the
    # agent stays in it; every sample is labelled by the quadrant it acted from. With n samples
    # the sample variance has relative standard error sqrt(2 / n) (< 1.6% at n >= 8,000); the
    # tolerance is 6%. The drawn pair has the quadrant's variance in both models (its units
    # differ: test_realised_perturbation_variance_per_quadrant).
    variances = (0.1, 0.5, 0.02, 0.3)
    samples: dict[int, list[np.ndarray]] = {1: [], 2: [], 3: [], 4: []}
    for cx, cy in ((0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)):
        env = GridChaos(noise=variances, start_low=(cx, cy), start_high=(cx, cy),
                        max_move=1e-9, max_steps=10_000, noise_model=noise_model)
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


def test_noise_model_default_and_validation() -> None:
    assert GridChaos().noise_model == "mapped"
    assert gym.make(GRID_CHAOS_ID).unwrapped.noise_model == "mapped"
    assert NOISE_MODELS == ("mapped", "raw")
    with pytest.raises(ValueError, match=r"noise_model must be one of \['mapped', 'raw'\]"):
        GridChaos(noise_model="displacement")


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles mapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@pytest.mark.parametrize("noise_model, angle_scale, dist_scale", [
    # mapped: angle += N(0, v) rad; distance += N(0, v) in [0, MAX_STEP] units.
    ("mapped", 1.0, 1.0),
    # raw: angle = pi (a0 + N(0, v)), variance pi^2 v; distance = MAX_STEP (a1 + N(0, v) + 1) / 2
    # units, so the distance perturbation is MAX_STEP / 2 = 50 times the draw, variance 2500 v.
    ("raw", math.pi ** 2, (MAX_STEP_UNITS / 2.0) ** 2),
])
def test_realised_perturbation_variance_per_quadrant(noise_model: str, angle_scale: float,
                                                      dist_scale: float) -> None:
    # The perturbation read off the actual moves: each step commands the angle pi / 4 and the
    # distance a1 = 0, i.e. 50 units of [0, MAX_STEP]; the realised move's angle minus pi / 4
    # (wrapped) is the angle perturbation in radians, its length in units (max_move = 100
    # units) minus 50 the distance perturbation. No interior walls and max_move = 1e-6, so
    # 8,000 steps move the agent at most 0.008 from its quadrant's centre. Under "mapped" no
    # clipping occurs (50 units is > 70 standard deviations from 0 and 100 at v = 0.5) and
    # wrapping the angle changes its variance by < 1e-4 relative (P(|N(0, 0.5)| > pi) < 1e-5).
    # Under "raw" the angle's std is pi sqrt(v) (2.2 rad at v = 0.5, so wrapping dominates) and
    # the distance's 50 sqrt(v) units (clipped at 50 from 50): only the quadrant with v = 0.02
    # (0.44 rad, 7.1 units: wrapping and clipping both > 7 std away) is checked there.
    # Tolerance: the sample variance of n = 8,000 normal draws has relative standard error
    # sqrt(2 / (n - 1)) = 1.58%; 6% is 3.8 standard errors.
    variances = (0.1, 0.5, 0.02, 0.3)
    a0, a1 = 0.25, 0.0
    n = 8_000
    checked = 0
    for q, (cx, cy) in zip((1, 2, 3, 4), ((0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)),
                           strict=True):
        env = GridChaos(noise=variances, noise_model=noise_model, interior_walls=[],
                        start_low=(cx, cy), start_high=(cx, cy), max_move=1e-6,
                        max_steps=n + 1)
        env.reset(seed=20 + q)
        angles, dists = np.empty(n), np.empty(n)
        action = np.array([a0, a1], dtype=np.float32)
        for i in range(n):
            x0, y0 = env.position
            _, _, _, _, info = env.step(action)
            assert info["quadrant"] == q
            dx, dy = env.position[0] - x0, env.position[1] - y0
            angles[i] = _wrap(np.array(math.atan2(dy, dx) - math.pi * a0))
            dists[i] = math.hypot(dx, dy) / env.max_move * MAX_STEP_UNITS - 50.0
        var = variances[q - 1]
        if noise_model == "raw" and var > 0.02:
            continue
        checked += 1
        np.testing.assert_allclose(angles.var(), angle_scale * var, rtol=0.06)
        assert abs(angles.mean()) < 4.0 * math.sqrt(angle_scale * var / n)
        np.testing.assert_allclose(dists.var(), dist_scale * var, rtol=0.06)
        assert abs(dists.mean()) < 4.0 * math.sqrt(dist_scale * var / n)
    assert checked == (4 if noise_model == "mapped" else 1)


def test_mapped_distance_noise_in_map_units_and_clipping() -> None:
    # Distance noise std in map units = sqrt(v) * max_move / 100: with max_move = 0.2 and
    # v = 0.5, 0.2 / 100 * 0.7071 = 0.001414. Commanding distance 0 (a1 = -1) gives
    # max(0, N(0, v) units): half the moves are zero, the others are half-normal in length.
    # The angle alternates between 0 and pi, so the agent stays near the centre of the map.
    env = GridChaos(noise=(0.5, 0.5, 0.5, 0.5), interior_walls=[], start_low=(0.0, 0.0),
                    start_high=(0.0, 0.0), max_steps=4_001)
    env.reset(seed=4)
    lengths = []
    for i in range(4_000):
        x0, y0 = env.position
        env.step(np.array([float(i % 2), -1.0], dtype=np.float32))
        lengths.append(math.hypot(env.position[0] - x0, env.position[1] - y0))
    assert not env.stuck
    lengths_arr = np.asarray(lengths)
    zero = np.mean(lengths_arr == 0.0)
    assert abs(zero - 0.5) < 4 * math.sqrt(0.25 / 4_000)  # 4 binomial standard errors
    # Half-normal: E[len^2 | len > 0] = sigma^2; 2,000 samples, rel. s.e. of the mean square
    # sqrt(2 / 2,000) = 3.2%; tolerance 13% (4 s.e.).
    sigma = math.sqrt(0.5) * env.max_move / MAX_STEP_UNITS
    np.testing.assert_allclose(np.mean(lengths_arr[lengths_arr > 0] ** 2), sigma ** 2, rtol=0.13)
    # Commanding max_move clips at max_move: no move is longer.
    env.reset(seed=5)
    for _ in range(200):
        x0, y0 = env.position
        env.step(np.array([0.5, 1.0], dtype=np.float32))
        assert math.hypot(env.position[0] - x0, env.position[1] - y0) <= env.max_move + 1e-15


def _positions(env: GridChaos, seed: int, steps: int = 300) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, 2).astype(np.float32))
        out.append(env.position)
        if term or trunc:
            env.reset()
    return out


def test_zero_noise_is_the_same_in_both_models() -> None:
    # With zero variance both models make exactly the noiseless move (float64 positions equal
    # bit for bit), on the default map and on an open one where the agent moves all episode.
    for kw in ({}, {"interior_walls": [], "max_move": 0.01, "start_low": (0.0, 0.0),
                    "start_high": (0.0, 0.0)}):
        for seed in (0, 1, 2):
            mapped = _positions(GridChaos(noise="E", noise_model="mapped", **kw), seed)
            raw = _positions(GridChaos(noise="E", noise_model="raw", **kw), seed)
            assert mapped == raw
    # With noise they differ.
    assert (_positions(GridChaos(noise="S", noise_model="mapped"), 0)
            != _positions(GridChaos(noise="S", noise_model="raw"), 0))


def test_raw_model_is_the_previous_dynamics() -> None:
    # Pinned values: this rollout computed with the GridChaos of commit f2bb58e (before the
    # noise models, whose only model was today's "raw"): 1,000 steps of seeded uniform actions
    # on an open map, never stuck, through all four quadrants.
    env = GridChaos(noise=(0.1, 0.5, 0.02, 0.3), noise_model="raw", interior_walls=[],
                    max_move=0.01, start_low=(-0.05, -0.05), start_high=(0.05, 0.05),
                    max_steps=1_000)
    rng = np.random.default_rng(123)
    env.reset(seed=9)
    pos = []
    for _ in range(1_000):
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        pos.append(env.position)
    assert not env.stuck
    assert pos[-1] == (0.16194169083850046, 0.1418276315409638)
    assert math.fsum(x + y for x, y in pos).hex() == "0x1.77475d94f314cp+7"


@pytest.mark.parametrize("noise_model", NOISE_MODELS)
def test_get_state_set_state_resumes_exactly(noise_model: str) -> None:
    env = GridChaos(noise="S", noise_model=noise_model)
    oracle = GateCreepOracle(env)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(oracle(obs))
    state, rng_state = env.get_state(), env.np_random.bit_generator.state
    first = []
    for _ in range(30):
        obs, r, term, trunc, _ = env.step(oracle(obs))
        first.append((env.position, r, term, trunc, env.stuck))
    other = GridChaos(noise="S", noise_model=noise_model)
    other.reset(seed=99)
    other.set_state(state)
    other.np_random.bit_generator.state = rng_state
    obs = np.array(other.position, dtype=np.float32)
    second = []
    for _ in range(30):
        obs, r, term, trunc, _ = other.step(oracle(obs))
        second.append((other.position, r, term, trunc, other.stuck))
    assert first == second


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


@pytest.mark.parametrize("noise_model", NOISE_MODELS)
def test_random_actions_rarely_reach_goal_under_S(noise_model: str) -> None:
    # An episode ends here once the agent is stuck: it never moves again before the reset
    # (test_walls_stick), so it cannot reach the goal any more.
    env = GridChaos(noise="S", noise_model=noise_model)
    rng = np.random.default_rng(0)
    reached = 0
    for seed in range(1_000):
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, info = env.step(rng.uniform(-1.0, 1.0, 2).astype(np.float32))
            if term or trunc or info["stuck"]:
                break
        reached += int(term)
    assert reached <= 10  # at most 1% of 1,000 (0 in both models when written)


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


# ------------------------------------------------------------------------- the oracle
def test_oracle_clearance_hand_computed() -> None:
    oracle = GateCreepOracle(GridChaos())
    # At (0.5, 0.5) in the gate (opening x in [0.435, 0.565] at y = 0.5): the nearest wall
    # point is a gate edge, (0.435, 0.5), against the left leg from (0.45, 0.45) to (0.5, 0.55),
    # direction (1, 2) / sqrt(5), normal (2, -1) / sqrt(5): |(-0.015, 0.05) . (2, -1)| / sqrt(5)
    # = 0.08 / sqrt(5) = 0.0357771 (the foot is inside the leg: u = 0.34). The base corner to
    # the same edge is sqrt(0.015^2 + 0.05^2) = 0.0522, farther.
    assert oracle.clearance(0.5, 0.5) == pytest.approx(0.08 / math.sqrt(5.0), abs=1e-12)
    # At (0.5, 0.55) the base lies on the floor's line: base corner (0.45, 0.5) to the edge
    # (0.435, 0.5) is 0.015 (the perpendicular foot on the leg would fall below the leg).
    assert oracle.clearance(0.5, 0.55) == pytest.approx(0.015, abs=1e-12)
    # At (-0.7, 0.0) the nearest wall is the left border: base corner x = -0.75, 0.25 away.
    assert oracle.clearance(-0.7, 0.0) == pytest.approx(0.25, abs=1e-12)
    # Far from everything: capped at max_move / SAFETY = 0.4 (the corner (0, 0.5) is 0.45 from
    # the apex (0, 0.05); the border 0.95).
    assert oracle.clearance(0.0, 0.0) == pytest.approx(0.4)


def test_oracle_clearance_is_the_free_move_length() -> None:
    # For 150 free positions around the gate: moves of 0.999 * clearance in 72 directions never
    # touch a wall (the env's own sweep), and one of 720 directions touches at 1.01 * clearance
    # (the clearance is attained towards the nearest point; 0.5 degree off it still reaches
    # 1.01 cos(0.25 deg) > 1 times the distance).
    env = GridChaos()
    oracle = GateCreepOracle(env)
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 150:
        x, y = rng.uniform(0.38, 0.62), rng.uniform(0.35, 0.65)
        if env._overlaps_wall(x, y):
            continue
        c = oracle.clearance(x, y)
        if c >= 0.4:
            continue
        checked += 1
        for th in np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False):
            assert env._sweep(x, y, 0.999 * c * math.cos(th), 0.999 * c * math.sin(th)) > 1.0
        fine = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
        assert any(env._sweep(x, y, 1.01 * c * math.cos(th), 1.01 * c * math.sin(th)) <= 1.0
                   for th in fine), (x, y, c)


def _oracle_success(noise: str, noise_model: str, episodes: int) -> float:
    env = gym.make(GRID_CHAOS_ID, noise=noise, noise_model=noise_model)
    oracle = GateCreepOracle(env)
    hits = 0
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, term, trunc, _ = env.step(oracle(obs))
            if term or trunc:
                break
        hits += int(term)
    return hits / episodes


@pytest.mark.parametrize("noise", ["S", "F"])
def test_oracle_solves_S_and_F_in_the_mapped_model(noise: str) -> None:
    # 200 episodes each (200 of 200 in both when written; the benchmark's 500 give the table in
    # docs/envs.md).
    assert _oracle_success(noise, "mapped", 200) >= 0.95


def test_oracle_rarely_solves_S_in_the_raw_model() -> None:
    # The raw model's distance noise, sqrt(v) * max_move / 2 map units (0.032 at v = 0.1), is
    # larger than the gate's clearance (0.0134): creeping does not help. 0.06 of 200 when
    # written; the bound 0.2 marks the two models' difference, not a tuned number.
    assert _oracle_success("S", "raw", 200) <= 0.2


def test_oracle_rejects_other_maps() -> None:
    with pytest.raises(ValueError, match="default chamber layout"):
        GateCreepOracle(GridChaos(interior_walls=[(0.0, -0.5, 0.0, 0.5)]))
    with pytest.raises(TypeError, match="needs a GridChaos env"):
        GateCreepOracle(gym.make("Pendulum-v1"))
