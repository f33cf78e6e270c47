"""ovde.integrations.sb3: OVDTQC and OACSAC train through SB3's learn on our tasks with two
envs, save/load, act with exactly the explorers' behaviour mean and the model's own
generator, collect exactly what TQC / SAC collect when the explorer is off, and log the
explorer's diagnostics through SB3's logger."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
import torch

import ovde  # noqa: F401  (registers the envs)
from ovde.config import ConfigError, OACConfig, OVDConfig
from ovde.explorers import oac as oac_explorer
from ovde.explorers import ovd as ovd_explorer

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from sb3_contrib import TQC  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

from ovde.integrations.sb3 import LOG_PREFIX, OACSAC, OVDTQC, build_explorer_config  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SMALL = {"learning_starts": 40, "batch_size": 32, "buffer_size": 2_000, "seed": 0,
         "device": "cpu"}
TQC_NETS = {"net_arch": [32, 32], "n_quantiles": 5}
SAC_NETS = {"net_arch": [32, 32]}
OVD_KEYS = ("sigma_epistemic", "sigma_aleatoric", "phi", "m", "shift_norm", "frac_m_negative")
OAC_KEYS = ("sigma_epistemic", "shift_norm")


def _vec(env_id: str, n_envs: int = 2):
    return make_vec_env(env_id, n_envs=n_envs, seed=0)


def _tqc(env, **kwargs) -> OVDTQC:
    return OVDTQC("MlpPolicy", env, policy_kwargs=TQC_NETS, **{**SMALL, **kwargs})


def _obs_batch(env_id: str, n: int = 6, seed: int = 0) -> np.ndarray:
    """n observations from the task's own observation space (float32, [n, O])."""
    env = _vec(env_id, 1)
    space = env.observation_space
    env.close()
    rng = np.random.default_rng(seed)
    low = np.maximum(space.low, -1.0)
    high = np.minimum(space.high, 1.0)
    return rng.uniform(low, high, (n, *space.shape)).astype(np.float32)


# -- training, save, load --------------------------------------------------------------------
@pytest.mark.parametrize("env_id,explorer", [("ovde/GridChaos-v0", "ovd"),
                                             ("ovde/NoisyHopper-v1", "ovd"),
                                             ("ovde/GridChaos-v0", "oac")])
def test_learn_on_two_envs_then_save_load_predicts_the_same(env_id: str, explorer: str,
                                                            tmp_path: Path) -> None:
    if "Hopper" in env_id:
        pytest.importorskip("mujoco")
    env = _vec(env_id)
    model = _tqc(env, explorer=explorer, explorer_config={"k_samples": 2}
                 if explorer == "ovd" else None)
    model.learn(total_timesteps=300)
    # 150 steps of the VecEnv, 2 transitions each; TQC trains once per step from step 21 on.
    assert model.num_timesteps == 300 and model.replay_buffer.size() == 150
    assert model._n_updates > 0

    model.save(tmp_path / "m.zip")
    loaded = OVDTQC.load(tmp_path / "m.zip", env=env, device="cpu")
    assert loaded.explorer == explorer and loaded.explorer_config == model.explorer_config
    assert isinstance(loaded.explorer_config, OVDConfig if explorer == "ovd" else OACConfig)
    obs = _obs_batch(env_id)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a0, a1)
    # The behaviour generator's state travelled with the model: the next draws of pi_E
    # (z-bar samples for K = 2, then eps) are the same numbers.
    b0, out0 = model.behaviour_action(obs)
    b1, out1 = loaded.behaviour_action(obs)
    np.testing.assert_array_equal(b0, b1)
    assert torch.equal(out0.mean, out1.mean)
    assert env.action_space.contains(b0[0].astype(env.action_space.dtype))
    # The loaded model trains on, acting with pi_E at once (learning_starts is long past).
    n_updates = loaded._n_updates
    loaded.learn(total_timesteps=20, reset_num_timesteps=False)
    assert loaded.num_timesteps == 320 and loaded._n_updates == n_updates + 10
    assert LOG_PREFIX + "shift_norm" in loaded.logger.name_to_value
    env.close()


def test_oacsac_learns_saves_and_loads(tmp_path: Path) -> None:
    env = _vec("ovde/GridChaos-v0")
    model = OACSAC("MlpPolicy", env, policy_kwargs=SAC_NETS, **SMALL)
    model.learn(total_timesteps=200)
    assert model.num_timesteps == 200 and model._n_updates > 0
    model.save(tmp_path / "s.zip")
    loaded = OACSAC.load(tmp_path / "s.zip", device="cpu")
    obs = _obs_batch("ovde/GridChaos-v0")
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  loaded.predict(obs, deterministic=True)[0])
    np.testing.assert_array_equal(model.behaviour_action(obs)[0],
                                  loaded.behaviour_action(obs)[0])
    env.close()


# -- the behaviour mean is the explorer's ----------------------------------------------------
@pytest.mark.parametrize("cfg", [OVDConfig(), OVDConfig(z_pi="quantile"),
                                 OVDConfig(k_samples=3, pessimistic=False), OACConfig()])
def test_behaviour_mean_equals_the_explorer_on_the_same_actor_and_critics(cfg) -> None:
    env = _vec("ovde/GridChaos-v0")
    explorer = "ovd" if isinstance(cfg, OVDConfig) else "oac"
    model = _tqc(env, explorer=explorer, explorer_config=cfg)
    model.learn(total_timesteps=120)  # 40 updates: the critics disagree and have slopes
    obs = _obs_batch("ovde/GridChaos-v0")
    gen_state = model.behaviour_generator.get_state()
    grads = [p.grad.clone() for p in model.critic.parameters()]  # left by the last update
    got = model.behaviour_mean(obs)

    obs_t = torch.as_tensor(obs)
    with torch.no_grad():
        mu_t, log_std, _ = model.actor.get_action_dist_params(obs_t)
    if explorer == "ovd":
        gen = torch.Generator().manual_seed(0)
        gen.set_state(gen_state)  # the same z-bar samples for K = 3
        want = ovd_explorer.behaviour_mean(obs_t, mu_t, log_std.exp(), model.critic, cfg,
                                           action_scale=1.0, action_bias=0.0, generator=gen)
    else:
        want = oac_explorer.behaviour_mean(obs_t, mu_t, log_std.exp(), model.critic, cfg)
    assert got.mean.shape == (6, 2)
    assert torch.equal(got.mean, want.mean)
    # The explorer object adds OVD's indicator m < 0 to the stateless function's diagnostics.
    extra = {"frac_m_negative"} if explorer == "ovd" else set()
    assert got.diagnostics.keys() == want.diagnostics.keys() | extra
    for key in want.diagnostics:
        assert torch.equal(got.diagnostics[key], want.diagnostics[key]), key
    assert (got.mean - mu_t).abs().max() > 0  # the shift is not trivially zero
    # Only u was differentiated: the critics' .grad are those of the last update.
    assert all(torch.equal(g, p.grad) for g, p in zip(grads, model.critic.parameters(),
                                                       strict=True))
    env.close()


def test_sampled_action_is_tanh_of_the_shifted_mean_with_the_models_generator() -> None:
    # Pendulum's action box is [-2, 2]: the env gets 2 * tanh(.), the buffer tanh(.).
    env = _vec("Pendulum-v1")
    model = _tqc(env, explorer="ovd")
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -2.0]], dtype=np.float32)
    model._last_obs = obs
    model.set_logger(configure(None, []))
    gen = torch.Generator().manual_seed(0)
    gen.set_state(model.behaviour_generator.get_state())
    global_state = torch.get_rng_state()

    action, buffer_action = model._sample_action(learning_starts=0, n_envs=2)

    assert torch.equal(torch.get_rng_state(), global_state)  # the global stream is untouched
    obs_t = torch.as_tensor(obs)
    with torch.no_grad():
        mu_t, log_std, _ = model.actor.get_action_dist_params(obs_t)
    std = log_std.exp()
    mu_e = ovd_explorer.behaviour_mean(obs_t, mu_t, std, model.critic, OVDConfig()).mean
    eps = torch.randn((2, 1), generator=gen)  # Eq. 16: Sigma_E = Sigma_T
    want = torch.tanh(mu_e + std * eps).numpy()
    assert buffer_action.shape == (2, 1) and action.shape == (2, 1)
    np.testing.assert_allclose(buffer_action, want, rtol=0, atol=1e-6)  # via SB3's rescaling
    np.testing.assert_allclose(action, 2.0 * buffer_action, rtol=0, atol=1e-6)
    env.close()


# -- explorer off: exactly TQC / SAC ---------------------------------------------------------
def _buffer(model) -> dict[str, np.ndarray]:
    rb = model.replay_buffer
    n = rb.size()
    return {k: getattr(rb, k)[:n].copy() for k in
            ("observations", "actions", "rewards", "next_observations", "dones", "timeouts")}


def _params(model) -> list[torch.Tensor]:
    return [p.detach().clone() for p in model.policy.parameters()]


@pytest.mark.parametrize("algo", ["tqc", "sac"])
def test_explorer_off_collects_exactly_what_the_base_algorithm_collects(algo: str) -> None:
    def run(cls, **kwargs):
        env = _vec("ovde/GridChaos-v0")
        nets = TQC_NETS if algo == "tqc" else SAC_NETS
        model = cls("MlpPolicy", env, policy_kwargs=nets, **SMALL, **kwargs)
        model.learn(total_timesteps=160)  # 80 VecEnv steps: 20 warm-up, 60 updates
        env.close()
        return _buffer(model), _params(model)

    if algo == "tqc":
        base, off, on = TQC, {"explorer_config": OVDConfig(explore_step=0.0)}, {}
        ours = OVDTQC
    else:
        base, off, on = SAC, {"explorer_config": OACConfig(delta=0.0)}, {}
        ours = OACSAC
    buf_base, par_base = run(base)
    buf_off, par_off = run(ours, **off)
    for key in buf_base:  # bit for bit: every transition of both envs
        assert np.array_equal(buf_base[key], buf_off[key]), key
    assert all(torch.equal(a, b) for a, b in zip(par_base, par_off, strict=True))

    # Control: with the explorer on, the 20 warm-up steps (learning_starts = 40 transitions of
    # 2 envs) are the same uniform actions, and every later action differs.
    buf_on, _ = run(ours, **on)
    assert np.array_equal(buf_on["actions"][:20], buf_base["actions"][:20])
    differs = buf_on["actions"][20:] != buf_base["actions"][20:]  # [steps, envs, A]
    assert differs.any(axis=-1).all()


# -- diagnostics in SB3's logger -------------------------------------------------------------
@pytest.mark.parametrize("explorer,keys", [("ovd", OVD_KEYS), ("oac", OAC_KEYS)])
def test_diagnostics_are_logged_as_means_over_the_steps_since_the_dump(
        explorer: str, keys: tuple[str, ...], tmp_path: Path) -> None:
    env = _vec("ovde/GridChaos-v0")  # episodes of 100 steps: both envs end at step 100
    model = _tqc(env, explorer=explorer)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    per_step: list[dict[str, float]] = []
    act = model.behaviour_action

    def spy(obs):
        a, out = act(obs)
        diag = dict(out.diagnostics)
        if "m" in diag:  # reported by the explorer: the indicator m < 0
            assert torch.equal(diag["frac_m_negative"], (diag["m"] < 0).float())
        per_step.append({k: float(v.mean()) for k, v in diag.items()})
        return a, out

    model.behaviour_action = spy  # the rollouts call it once per VecEnv step
    model.learn(total_timesteps=200, log_interval=1)

    # 100 VecEnv steps, the first 20 warm-up: pi_E acted at 80, and the dump at step 100
    # (the first episode end) holds the mean over those 80 steps of the mean over 2 envs.
    assert len(per_step) == 80
    with (tmp_path / "progress.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {LOG_PREFIX + k for k in keys} <= set(rows[0])
    logged = {k: float(rows[0][LOG_PREFIX + k]) for k in keys}
    for k in keys:
        want = np.mean([s[k] for s in per_step])
        assert logged[k] == pytest.approx(want, rel=1e-9, abs=1e-12), k
    assert logged["shift_norm"] > 0 and logged["sigma_epistemic"] > 0
    if explorer == "oac":
        assert not any(LOG_PREFIX + k in rows[0] for k in OVD_KEYS if k not in OAC_KEYS)
    env.close()


# -- seeding ---------------------------------------------------------------------------------
def test_behaviour_generator_is_seeded_from_the_models_seed() -> None:
    env = _vec("ovde/GridChaos-v0")

    def first_draw(model) -> torch.Tensor:
        return torch.randn(4, generator=model.behaviour_generator)

    a, b, c = _tqc(env, seed=3), _tqc(env, seed=3), _tqc(env, seed=4)
    assert torch.equal(first_draw(a), first_draw(b))
    assert not torch.equal(first_draw(_tqc(env, seed=3)), first_draw(c))
    # Its own stream: not the global torch stream that SB3 seeds with the same seed.
    torch.manual_seed(3)
    assert not torch.equal(first_draw(_tqc(env, seed=3)), torch.randn(4))
    # set_random_seed reseeds it as at construction.
    a.set_random_seed(3)
    assert torch.equal(first_draw(a), first_draw(_tqc(env, seed=3)))
    env.close()


# -- errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,match", [
    ({"explorer": "rnd"}, r"explorer='rnd'"),
    ({"explorer": "ovd", "explorer_config": OACConfig()},
     r"explorer_config=OACConfig: explorer='ovd' takes an OVDConfig"),
    ({"explorer_config": {"explore_stp": 0.1}}, r"'explore_stp'.*unknown setting of OVDConfig"),
    ({"explorer_config": {"beta": "3"}}, r"\['beta'\]='3': expected float"),
    ({"explorer_config": {"explore_step": -1}}, r"ovd.explore_step=-1.0: must be >= 0"),
    ({"use_sde": True}, r"use_sde=True"),
    ({"policy_kwargs": {"n_critics": 1, "net_arch": [8]}}, r"n_critics=1"),
    ({"policy_kwargs": {"n_quantiles": 1, "net_arch": [8]}}, r"n_quantiles=1"),
])
def test_bad_settings_are_one_line_errors(kwargs: dict, match: str) -> None:
    env = _vec("ovde/GridChaos-v0", 1)
    with pytest.raises(ValueError, match=match) as info:
        OVDTQC("MlpPolicy", env, **{"policy_kwargs": TQC_NETS, **SMALL, **kwargs})
    assert "\n" not in str(info.value)
    env.close()


def test_sac_refuses_ovd_and_config_dicts_take_ints_for_floats() -> None:
    env = _vec("ovde/GridChaos-v0", 1)
    with pytest.raises(ValueError, match=r"explorer='ovd': OACSAC accepts oac"):
        OACSAC("MlpPolicy", env, explorer="ovd", **SMALL)
    assert build_explorer_config("ovd", {"explore_step": 1}) == OVDConfig(explore_step=1.0)
    with pytest.raises(ConfigError, match="oac.delta"):
        build_explorer_config("oac", {"delta": -1.0})
    # explore_step = 0 lifts the explorer-only requirements: it is TQC.
    OVDTQC("MlpPolicy", env, use_sde=True, explorer_config={"explore_step": 0.0}, **SMALL)
    env.close()


# -- the docs ----------------------------------------------------------------------------------
def _doc_example(heading: str, replacements: list[tuple[str, str]]) -> str:
    """The first code block under ``heading`` in docs/sb3.md, shrunk to a CI-sized run (each
    replaced text must be there, so the docs cannot drift from what is run)."""
    section = (ROOT / "docs" / "sb3.md").read_text().split(heading, 1)[1]
    code = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    for old, new in replacements:
        assert old in code, old
        code = code.replace(old, new)
    return code


def test_docs_gridchaos_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code = _doc_example("## Example: GridChaos", [
        ("TOTAL_STEPS = 126_000", "TOTAL_STEPS = 300"),
        ("learning_starts=1_000", "learning_starts=100"),
        ("batch_size=256", "batch_size=32"),
        ('"n_critics": 2}', '"n_critics": 2, "net_arch": [32, 32]}')])
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "docs/sb3.md", "exec"), namespace)
    assert (tmp_path / "ovdtqc_gridchaos.zip").exists()
    assert namespace["loaded"].explorer_config == OVDConfig(explore_step=0.05, z_pi="gaussian")
    assert namespace["model"]._n_updates > 0 and np.isfinite(namespace["mean_return"])


def test_docs_noisy_mujoco_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("mujoco")
    pytest.importorskip("tensorboard")
    code = _doc_example("## Example: a noisy MuJoCo task", [
        ("total_timesteps=125_000", "total_timesteps=150"),
        ("eval_freq=1_000", "eval_freq=100"),
        ("n_eval_episodes=5", "n_eval_episodes=1"),
        ("learning_starts=1_000", "learning_starts=100"),
        ('policy_kwargs={"n_quantiles": 20}',
         'policy_kwargs={"n_quantiles": 20, "net_arch": [32, 32]}, batch_size=32')])
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "docs/sb3.md", "exec"), namespace)
    assert namespace["model"].explorer == "oac"  # the loop's last run, DOAC
    runs = sorted(p.name for p in (tmp_path / "runs" / "sb3").iterdir())
    assert runs == ["doac_1", "ovde_q_1"], runs  # one TensorBoard run each
