"""studies/reward_terms.py: the terms add up to the return, and the zero action's by hand."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from helpers import study_script

import ovde.envs  # noqa: F401


def test_terms_add_up_and_the_zero_action_pays_no_control_cost():
    mod = study_script("reward_terms")
    env = gym.make("ovde/NoisyPusher-v1", noise_prob=0.0)
    ret, terms = mod.episode_terms(mod.ZeroAction(env), env, 1000)
    assert sorted(terms) == ["reward_ctrl", "reward_dist", "reward_near"]
    assert ret == pytest.approx(sum(terms.values()), abs=1e-9)
    assert terms["reward_ctrl"] == 0.0
    # With the noise off the zero action leaves the object where it lies, so the distance term
    # is 100 times its reset distance to the goal (Pusher-v5's weight 1 per step).
    env.reset(seed=1000)
    d = env.unwrapped.noise.env.unwrapped.data
    m = env.unwrapped.noise.env.unwrapped.model
    start = np.linalg.norm(d.xpos[m.body("object").id] - d.xpos[m.body("goal").id])
    assert terms["reward_dist"] == pytest.approx(-100 * start, rel=1e-6)


def test_a_path_that_is_not_a_run_is_a_usage_error(tmp_path, capsys):
    mod = study_script("reward_terms")
    with pytest.raises(SystemExit) as e:
        mod.main([str(tmp_path)])
    assert e.value.code == 2
    assert "is not a run directory" in capsys.readouterr().err


def test_pusher_static_distance_is_the_zero_actions_distance_term():
    mod = study_script("reward_terms")
    env = gym.make("ovde/NoisyPusher-v1", noise_prob=0.0)
    zero = [mod.episode_terms(mod.ZeroAction(env), env, s)[1]["reward_dist"] for s in (0, 1)]
    mean, se = mod.pusher_static_dist(2)
    assert mean == pytest.approx(np.mean(zero), rel=1e-6)
    assert se == pytest.approx(abs(zero[0] - zero[1]) / 2, rel=1e-6)  # n = 2: |a - b| / 2
