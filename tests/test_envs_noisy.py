"""Heteroscedastic action noise (Section 5.3): the generic wrapper and the noisy MuJoCo tasks."""

from __future__ import annotations

import csv
import importlib.util
import io
import math
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers import study_script

import ovde  # noqa: F401  (registers the envs)
from ovde.envs import NOISY_MUJOCO_IDS
from ovde.envs.noisy import HeteroscedasticActionNoise


def _pendulum(**kw: object) -> HeteroscedasticActionNoise:
    # Pendulum-v1: obs (cos th, sin th, th_dot), action torque in [-2, 2]; region by sin th.
    return HeteroscedasticActionNoise(gym.make("Pendulum-v1"), region_index=1, **kw)


def test_wrapper_variance_per_region() -> None:
    # Per region r and dimension, the perturbation is Bernoulli(p) * N(0, v_r * 2^2) (half
    # range 2), so its variance is p * v_r * 4 and a fraction p of steps is perturbed. The
    # sample variance of this mixture has relative standard error sqrt((3 / p - 1) / n)
    # (2.2% at p = 0.5, n = 10,000); tolerance 8%.
    p, var = 0.5, (0.5, 0.1)
    env = _pendulum(noise_prob=p, noise_var=var)
    env.reset(seed=0)
    env.action_space.seed(0)
    noise: dict[int, list[float]] = {0: [], 1: []}
    applied: dict[int, list[bool]] = {0: [], 1: []}
    for _ in range(30_000):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        noise[info["noise_region"]].append(float(info["action_noise"][0]))
        applied[info["noise_region"]].append(info["noise_applied"])
        if term or trunc:
            env.reset()
    for r in (0, 1):
        x = np.asarray(noise[r])
        assert len(x) > 10_000, r
        assert np.mean(applied[r]) == pytest.approx(p, abs=0.02)
        assert x.var() == pytest.approx(p * var[r] * 4.0, rel=0.08)
        assert abs(x.mean()) < 4 * math.sqrt(p * var[r] * 4.0 / len(x))
        assert np.all(x[~np.asarray(applied[r])] == 0.0)


def test_wrapper_region_follows_observation() -> None:
    env = _pendulum()
    obs, info = env.reset(seed=3)
    assert info["noise_region"] == (0 if obs[1] < 0 else 1)
    for _ in range(50):
        prev = obs
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert info["noise_region"] == (0 if prev[1] < 0 else 1)


def _assert_lockstep(base: gym.Env, noisy: gym.Env, seed: int, steps: int, high: float) -> None:
    """Same reset, then the same uniform random actions: identical observations, rewards and
    flags at every step (until the base episode ends)."""
    o1, _ = base.reset(seed=seed)
    o2, _ = noisy.reset(seed=seed)
    assert np.array_equal(o1, o2)
    rng = np.random.default_rng(0)
    dim = base.action_space.shape[0]
    for _ in range(steps):
        a = rng.uniform(-high, high, size=dim).astype(np.float32)
        r1, r2 = base.step(a), noisy.step(a)
        assert np.array_equal(r1[0], r2[0]) and r1[1] == r2[1] and r1[2:4] == r2[2:4]
        if r1[2] or r1[3]:
            break


@pytest.mark.parametrize("kw", [{"noise_prob": 0.0}, {"noise_var": (0.0, 0.0)}])
def test_wrapper_zero_noise_is_the_base_env(kw: dict[str, object]) -> None:
    _assert_lockstep(gym.make("Pendulum-v1"), _pendulum(**kw), seed=4, steps=200, high=2.0)


def test_wrapper_seeding() -> None:
    def run(seed: int) -> list[np.ndarray]:
        env = _pendulum()
        env.reset(seed=seed)
        return [env.step(np.zeros(1, np.float32))[4]["action_noise"] for _ in range(50)]

    a, b, c = run(1), run(1), run(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize("noise_prob", [0.0, 1.0])
def test_wrapper_info_does_not_share_the_callers_action(noise_prob: float) -> None:
    # A caller that reuses one action buffer (and keeps its infos, as a rollout buffer does)
    # must not find its later actions in the earlier infos: gymnasium's data-reuse check.
    from gymnasium.utils.passive_env_checker import data_shares_objects

    env = _pendulum(noise_prob=noise_prob)
    env.reset(seed=0)
    action = np.array([0.5], np.float32)
    first = env.step(action)[4]
    second = env.step(action)[4]
    assert first["applied_action"] is not action
    assert not data_shares_objects(first, second)
    action[0] = -1.0
    if noise_prob == 0.0:
        assert first["applied_action"][0] == np.float32(0.5)


def test_wrapper_rejects_discrete_actions() -> None:
    with pytest.raises(TypeError):
        HeteroscedasticActionNoise(gym.make("CartPole-v1"))


def test_import_and_registration_without_mujoco() -> None:
    # A fresh interpreter where `import mujoco` fails: ovde imports, registers every id,
    # never imports mujoco, and making a noisy task names the extra to install.
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "import gymnasium as gym, ovde\n"
        "assert 'ovde/NoisyAnt-v1' in gym.registry\n"
        "try:\n"
        "    gym.make('ovde/NoisyHopper-v1')\n"
        "except gym.error.DependencyNotInstalled as e:\n"
        "    assert 'pip install \"ovde[mujoco]\"' in str(e), e\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


def test_registration_does_not_import_mujoco() -> None:
    code = ("import sys, ovde\n"
            "assert 'mujoco' not in sys.modules and 'ovde.envs.noisy_mujoco' not in sys.modules")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


# ------------------------------------------------------------------------- noisy MuJoCo tasks
needs_mujoco = pytest.mark.skipif(importlib.util.find_spec("mujoco") is None,
                                  reason='needs the "mujoco" extra')


@needs_mujoco
@pytest.mark.parametrize("env_id", list(NOISY_MUJOCO_IDS))
def test_mujoco_check_env_no_warnings(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # Rendering needs an OpenGL context that headless CI need not have.
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []
    env.close()


@needs_mujoco
@pytest.mark.parametrize("env_id", list(NOISY_MUJOCO_IDS))
def test_mujoco_horizon(env_id: str) -> None:
    for horizon in (100, 7):
        env = gym.make(env_id, horizon=horizon, noise_prob=0.0)
        env.reset(seed=0)
        for t in range(1, horizon + 1):  # noqa: B007
            _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
            if term:
                break
        assert term or (trunc and t == horizon)
        env.close()


@needs_mujoco
def test_mujoco_same_seed_same_trajectory() -> None:
    def run(seed: int) -> list[np.ndarray]:
        env = gym.make("ovde/NoisyHalfCheetah-v1")
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(40):
            out.append(env.step(env.action_space.sample())[0])
        return out

    a, b, c = run(0), run(0), run(1)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@needs_mujoco
def test_mujoco_zero_noise_is_the_v5_task() -> None:
    _assert_lockstep(gym.make("Hopper-v5", max_episode_steps=100),
                     gym.make("ovde/NoisyHopper-v1", noise_prob=0.0), seed=5, steps=30, high=1.0)


@needs_mujoco
def test_mujoco_noise_variance_per_region() -> None:
    # InvertedDoublePendulum, region by cart position; variance as in the wrapper test
    # (half range 1), tolerance 10% for n > 3,000 per region (standard error < 4%).
    p, var = 0.5, (0.5, 0.1)
    env = gym.make("ovde/NoisyInvertedDoublePendulum-v1", noise_prob=p, noise_var=var)
    env.reset(seed=0)
    env.action_space.seed(0)
    noise: dict[int, list[float]] = {0: [], 1: []}
    for _ in range(8_000):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        noise[info["noise_region"]].append(float(info["action_noise"][0]))
        if term or trunc:
            env.reset()
    for r in (0, 1):
        x = np.asarray(noise[r])
        assert len(x) > 3_000, r
        assert x.var() == pytest.approx(p * var[r], rel=0.10)


@needs_mujoco
def test_mujoco_pusher_action_is_normalised() -> None:
    env = gym.make("ovde/NoisyPusher-v1")
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    env.close()


@needs_mujoco
def test_mujoco_pusher_charged_reading_charges_the_noise_as_control_cost() -> None:
    # The other reading (charge_noise=True; docs/envs.md, "Who pays for the noise"): the v5 task
    # computes its control cost, 0.1 * |torque|^2, from the perturbed action, so under the zero
    # action the reward's control term is exactly the noise's: 0.1 * sum((2 * clip(noise, -1,
    # 1))^2) (the [-1, 1] action is scaled by 2 to Pusher's torques). Pusher's task lies in
    # region 0: fingertip, object and goal all have y < 0 at reset.
    env = gym.make("ovde/NoisyPusher-v0", noise_prob=1.0)  # v0: charge_noise=True
    obs, _ = env.reset(seed=0)
    assert obs[15] < 0 and obs[18] < 0 and obs[21] < 0
    zero = np.zeros(7, np.float32)
    for _ in range(20):
        _, reward, _, _, info = env.step(zero)
        applied = np.clip(info["action_noise"], -1.0, 1.0).astype(np.float32)
        charge = 0.1 * float(np.sum((2.0 * applied) ** 2))
        assert info["reward_ctrl"] == pytest.approx(-charge, rel=1e-5)
        assert info["noise_ctrl_cost"] == pytest.approx(charge, rel=1e-5)
        assert reward == pytest.approx(info["reward_dist"] + info["reward_near"] - charge,
                                       rel=1e-5)
    env.close()
    mod = study_script("noise_ctrl_cost")
    # The expected charge: 0.5 * 0.1 * 7 * 4 * E[min(n^2, 1)], n ~ N(0, var): in region 0 (var
    # 0.5, E = 0.3711) 0.5195 per step, in region 1 (var 0.1, E = 0.0997) 0.1396; 4,000 steps
    # leave a relative standard error under 1%.
    assert 0.5 * mod.ctrl_charge("ovde/NoisyPusher-v0", 0, 4000) == pytest.approx(-0.5195,
                                                                                  rel=0.05)
    assert 0.5 * mod.ctrl_charge("ovde/NoisyPusher-v0", 1, 4000) == pytest.approx(-0.1396,
                                                                                  rel=0.05)


@needs_mujoco
def test_pusher_v0_ceiling() -> None:
    # docs/envs.md, "Who pays for the noise": under v0 a region-1 step costs at least its
    # charge + the 0.048 height offset between object and goal; a region-0 step adds the
    # difference of the charges. The closed-form charges match the ones measured through the env
    # (test above: 0.5195 and 0.1396). The fingertip starts at y = -0.6; the search finds an
    # exit after 17 steps (the best constant torque needs 19), so no policy that needs as many
    # exceeds -(18.76 + 17 * 0.38) = -25.22, below Table 3's OVDE_G -23.41.
    b = study_script("noise_ctrl_cost").pusher_v0_ceiling()
    assert b["charge0"] == pytest.approx(0.5195, abs=1e-4)
    assert b["charge1"] == pytest.approx(0.1396, abs=1e-4)
    assert b["height_offset"] == pytest.approx(0.048, abs=1e-6)
    assert b["floor"] == pytest.approx(b["charge1"] + 0.048, abs=1e-6)
    assert b["extra"] == pytest.approx(b["charge0"] - b["charge1"])
    assert 0.0 <= b["y_exit"] < 0.05
    assert b["n_exit_constant"] == 19
    assert b["n_exit"] == 17
    assert b["ceiling"] == pytest.approx(-(100 * b["floor"] + 17 * b["extra"]))
    assert -25.31 < b["ceiling"] < -23.41


# Each v5 task's control cost weight on its own action units, and the factor from our [-1, 1]
# action to them (Gymnasium's v5 defaults; Pusher's torques are [-2, 2]).
_CTRL_WEIGHT = {"ovde/NoisyAnt-v1": (0.5, 1.0), "ovde/NoisyHalfCheetah-v1": (0.1, 1.0),
                "ovde/NoisyHopper-v1": (1e-3, 1.0), "ovde/NoisyPusher-v1": (0.1, 2.0),
                "ovde/NoisyInvertedDoublePendulum-v1": (0.0, 1.0)}


@needs_mujoco
@pytest.mark.parametrize("env_id", list(NOISY_MUJOCO_IDS))
def test_mujoco_default_charges_control_cost_on_the_commanded_action(env_id: str) -> None:
    # The default reading: the noise acts on the transition only. Same seed, same actions: the
    # two readings see the same states, and the default's reward is the charged one plus the
    # noise's part of the control cost, w * (|k * applied|^2 - |k * commanded|^2), by hand.
    assert set(_CTRL_WEIGHT) == set(NOISY_MUJOCO_IDS)
    w, k = _CTRL_WEIGHT[env_id]
    ours = gym.make(env_id, noise_prob=1.0)
    charged = gym.make(env_id.replace("-v1", "-v0"), noise_prob=1.0)  # v0: charge_noise=True
    assert not ours.unwrapped.charge_noise and charged.unwrapped.charge_noise
    o1, _ = ours.reset(seed=3)
    o2, _ = charged.reset(seed=3)
    rng = np.random.default_rng(0)
    n = ours.action_space.shape[0]
    gaps = []
    for _ in range(30):
        a = rng.uniform(-1.0, 1.0, n).astype(np.float32)
        o1, r1, t1, _, i1 = ours.step(a)
        o2, r2, t2, _, i2 = charged.step(a)
        np.testing.assert_array_equal(o1, o2)
        applied = np.clip(a + i1["action_noise"], -1.0, 1.0).astype(np.float32)
        np.testing.assert_array_equal(i1["applied_action"], applied)
        extra = w * (float(np.sum((k * applied.astype(np.float64)) ** 2))
                     - float(np.sum((k * a.astype(np.float64)) ** 2)))
        assert i1["noise_ctrl_cost"] == pytest.approx(extra, rel=1e-4, abs=1e-9)
        # to float32 rounding: the task computes its cost on float32 actions
        assert r1 == pytest.approx(float(r2) + extra, rel=1e-6, abs=1e-6)
        if "reward_ctrl" in i2:  # the info terms follow the reward's reading
            assert i1["reward_ctrl_applied"] == i2["reward_ctrl"]
            assert i1["reward_ctrl"] == pytest.approx(-w * float(np.sum((k * a.astype(
                np.float64)) ** 2)), rel=1e-5, abs=1e-7)
        gaps.append(abs(float(r1) - float(r2)))
        if t1 or t2:
            break
    if w > 0:
        assert max(gaps) > 1e-3  # the readings differ where the task has a control cost
    else:
        assert max(gaps) == 0.0
    # On calm steps the readings agree exactly.
    calm = gym.make(env_id, noise_prob=0.0)
    calm_charged = gym.make(env_id, noise_prob=0.0, charge_noise=True)
    calm.reset(seed=1)
    calm_charged.reset(seed=1)
    a = np.full(n, 0.5, np.float32)
    _, r1, _, _, i1 = calm.step(a)
    _, r2, _, _, _ = calm_charged.step(a)
    assert r1 == r2 and i1["noise_ctrl_cost"] == 0.0
    for env in (ours, charged, calm, calm_charged):
        env.close()


@needs_mujoco
def test_mujoco_charge_noise_must_be_a_bool() -> None:
    with pytest.raises(TypeError, match="charge_noise must be True or False"):
        gym.make("ovde/NoisyPusher-v1", charge_noise="yes")


def _pendulum_lqr_returns(noise_var, episodes: int = 8) -> list[float]:
    """Returns of ``studies/idp_controller.py``'s LQR controller (it knows the model: linearised
    about the upright state, the true MuJoCo state, actions clipped to [-1, 1]) on the noisy
    pendulum: the script docs/envs.md quotes, loaded from its file."""
    mod = study_script("idp_controller")
    if noise_var == (0.0, 0.0):
        return mod.run(mod.lqr_gain(), episodes, noise=False, seed=100)
    return mod.run(mod.lqr_gain(), episodes, noise=True, seed=100, noise_var=noise_var)


@needs_mujoco
def test_pendulum_default_noise_lets_a_model_based_controller_reach_table_3() -> None:
    """Table 3 reports ~933 on N-InvDbPendulum (horizon 100, about 9.35 per step at most). With
    the task's default noise a controller that knows the model reaches it in every episode;
    with the other tasks' variances (0.5, 0.1) it falls early in most episodes, which is why
    the pendulum's default is one tenth of them (docs/envs.md)."""
    pytest.importorskip("scipy")
    assert gym.make("ovde/NoisyInvertedDoublePendulum-v1").unwrapped.noise.noise_var == (0.05,
                                                                                         0.01)
    assert min(_pendulum_lqr_returns(noise_var=(0.0, 0.0))) > 930
    assert min(_pendulum_lqr_returns(noise_var=None)) > 925
    assert np.mean(_pendulum_lqr_returns(noise_var=(0.5, 0.1))) < 700


@needs_mujoco
def test_return_spread_restores_branches_and_caps_snapshots_per_episode(tmp_path, capsys):
    """``studies/return_spread.py`` (docs/reproduction.md, issue 21) on a tiny N-Hopper run:
    its restore check ran and found the restored states repeating the original's calm steps
    exactly; at most ``--per-episode`` snapshots of a region come from one episode; no gusts
    give no spread; the output is a function of the checkpoint and the seeds; bad bounds are
    an argparse error, not a collision of noise streams."""
    from ovde import Config, train

    run = tmp_path / "study" / "runs" / "dsac_hopper"
    train(Config(algo="dsac", env_id="ovde/NoisyHopper-v1", env_kwargs={"horizon": 30},
                 total_steps=200, steps_per_epoch=100, learning_starts=100, batch_size=16,
                 hidden_sizes=(16, 16), n_quantiles=4, eval_episodes=1, torch_threads=1), run)
    mod = study_script("return_spread")
    args = [str(run), "--per-region", "3", "--rollouts", "3", "--steps", "5", "--gap", "1",
            "--min-step", "1", "--per-episode", "1", "--episodes", "300"]
    assert mod.main(args) == 0
    out = tmp_path / "study" / "return_spread"
    first = (out / "dsac_hopper.csv").read_text()
    rows = list(csv.DictReader(io.StringIO(first)))
    assert len(rows) == 6
    pairs = [(r["region"], r["episode"]) for r in rows]
    assert len(set(pairs)) == len(pairs)  # one snapshot of a region an episode
    assert max(float(r["std_off"]) for r in rows) < 1e-6
    md = (out / "dsac_hopper.md").read_text()
    checked = re.search(r"next step \(no gust\) at (\d+) of 6 snapshots, to ([0-9.e+-]+) in", md)
    assert checked is not None and int(checked[1]) >= 1 and float(checked[2]) == 0.0
    assert mod.main([*args, "--tag", "again"]) == 0
    assert (out / "dsac_hopper__again.csv").read_text() == first
    # The check can fail: a restore that is off by 1e-6 in one velocity is reported.
    from ovde.envs.noisy_mujoco import NoisyMujocoEnv

    exact = NoisyMujocoEnv.set_state

    def off(self, state):
        exact(self, {**state, "qvel": [v + 1e-6 for v in state["qvel"]]})

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(NoisyMujocoEnv, "set_state", off)
        assert mod.main([*args, "--tag", "off"]) == 0
    bad = re.search(r"snapshots, to ([0-9.e+-]+) in", (out / "dsac_hopper__off.md").read_text())
    assert bad is not None and float(bad[1]) > 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as err:
        mod.main([*args, "--rollouts", "51"])
    assert err.value.code == 2 and "--rollouts must be in 2..50" in capsys.readouterr().err
    assert mod.main([str(tmp_path / "no_such_run")]) == 2
    assert "no such run directory" in capsys.readouterr().err
