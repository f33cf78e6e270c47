"""The compiled update (``Config.update_path = "compiled"``, ovde.learners.compiled) computes
the eager update's numbers, and a run on it resumes exactly."""

import copy

import pytest
import torch

from ovde import Config, ConfigError
from ovde.learners import DSAC, SAC
from ovde.learners.compiled import compiled_update_available
from ovde.replay import Batch
from ovde.trainer import Trainer

pytestmark = pytest.mark.skipif(compiled_update_available() is not None,
                                reason=f"compiled update unavailable: "
                                       f"{compiled_update_available()}")

OBS, ACT, B = 3, 2, 32


def _batches(n, dtype, seed=0):
    g = torch.Generator().manual_seed(seed)
    return [Batch(torch.randn(B, OBS, generator=g, dtype=dtype),
                  torch.rand(B, ACT, generator=g, dtype=dtype) * 2 - 1,
                  torch.randn(B, generator=g, dtype=dtype),
                  torch.randn(B, OBS, generator=g, dtype=dtype),
                  (torch.rand(B, generator=g) < 0.2).to(dtype)) for _ in range(n)]


def _tensors(lrn):
    out = {f"actor.{k}": v for k, v in lrn.actor.state_dict().items()}
    out.update({f"critics.{k}": v for k, v in lrn.critics.state_dict().items()})
    out.update({f"target_critics.{k}": v for k, v in lrn.target_critics.state_dict().items()})
    if lrn.target_actor is not None:
        out.update({f"target_actor.{k}": v for k, v in lrn.target_actor.state_dict().items()})
    out["log_entropy_coef"] = lrn.log_entropy_coef.detach()
    for name in ("actor_opt", "critic_opt", "entropy_opt"):
        opt = getattr(lrn, name, None)
        for i, st in enumerate(opt.state.values() if opt is not None else ()):
            for k, v in st.items():
                out[f"{name}.{i}.{k}"] = v
    return out


@pytest.mark.parametrize("cls, settings", [
    (DSAC, {"temperature_update": "after_actor"}),
    (DSAC, {"temperature_update": "first", "target_policy": False}),
    (SAC, {"entropy_coef": 0.2}),  # SAC's MSE loss, and a fixed temperature
])
def test_compiled_update_equals_the_eager_update_in_float64(cls, settings):
    """Five updates from the same weights and generator: every weight, target, Adam moment
    and step count and every metric agree to float64 rounding. (In float64 no rounding
    difference can flip the sign of a near-zero gradient, which in float32 moves an Adam
    step by up to 2 lr: the float64 comparison is the one that can see a wrong formula.)"""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        cfg = Config(algo=cls.name, hidden_sizes=(16, 16), n_quantiles=5, batch_size=B,
                     **settings)
        eager = cls(cfg, OBS, ACT, torch.Generator().manual_seed(1))
        comp = cls(_with(cfg, update_path="compiled"), OBS, ACT,
                   torch.Generator().manual_seed(1))
        assert comp._compiled is not None and eager._compiled is None
        for batch in _batches(5, torch.float64):
            m_e, m_c = eager.update(batch), comp.update(batch)
            assert set(m_e) == set(m_c)
            for k in m_e:
                torch.testing.assert_close(m_c[k], m_e[k], rtol=1e-9, atol=1e-11, msg=k)
        t_e, t_c = _tensors(eager), _tensors(comp)
        assert set(t_e) == set(t_c)
        for k in t_e:
            torch.testing.assert_close(t_c[k].to(torch.float64), t_e[k].to(torch.float64),
                                       rtol=1e-9, atol=1e-11, msg=k)
        assert comp.compile_s is not None and comp.compile_s > 0 and eager.compile_s is None
        # The generator advanced by the same draws on both paths.
        assert torch.equal(eager.generator.get_state(), comp.generator.get_state())
    finally:
        torch.set_default_dtype(old)


def _with(cfg, **kw):
    import dataclasses

    return dataclasses.replace(cfg, **kw)


def _tiny(**kw):
    return Config(algo="dsac", env_id="ovde/GridChaos-v0", seed=3, total_steps=400,
                  steps_per_epoch=50, learning_starts=100, batch_size=16, hidden_sizes=(16, 16),
                  n_quantiles=4, eval_episodes=1, torch_threads=1, update_path="compiled",
                  temperature_update="first", **kw)


def test_a_run_on_the_compiled_path_resumes_bit_identically():
    """Four epochs, the state, two more; a new Trainer loaded with that state runs the same two
    epochs: the same metrics rows (wall time aside) and torch.equal weights and optimisers."""
    a = Trainer(_tiny())
    for _ in range(4):
        a.run_epoch()
    state = copy.deepcopy(a.state_dict())
    rows_a = [a.run_epoch() for _ in range(2)]
    b = Trainer(_tiny())
    b.load_state_dict(state)
    rows_b = [b.run_epoch() for _ in range(2)]
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows_a]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in rows_b]
    t_a, t_b = _tensors(a.learner), _tensors(b.learner)
    assert all(torch.equal(t_a[k], t_b[k]) for k in t_a), [k for k in t_a
                                                          if not torch.equal(t_a[k], t_b[k])]


def test_compiled_path_on_a_learner_without_it_is_a_config_error(monkeypatch):
    import ovde.learners.compiled as compiled

    monkeypatch.setattr(compiled, "compiled_update_available", lambda: "no compiler here")
    with pytest.raises(ConfigError, match="update_path='compiled' is not available: no compiler"):
        DSAC(_with(Config(algo="dsac"), update_path="compiled"), OBS, ACT,
             torch.Generator().manual_seed(0))


def test_update_path_is_validated():
    with pytest.raises(ConfigError, match="update_path"):
        Config(algo="dsac", update_path="jit")
