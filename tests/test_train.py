"""The training loop: seeded determinism, clear errors, the CLI, and one short learning check."""

import csv
import math

import pytest
import torch

from ovde import ALGORITHMS, Config, ConfigError
from ovde.cli import main
from ovde.metrics import fixed_columns
from ovde.runs import train

TINY = dict(env_id="ovde/GridChaos-v0", total_steps=500, steps_per_epoch=250, learning_starts=100,
            batch_size=32, hidden_sizes=(32, 32), n_quantiles=8, eval_episodes=1,
            buffer_size=1000)


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_same_seed_same_numbers(algo):
    torch.set_num_threads(1)
    cfg = Config(algo=algo, seed=3, **TINY)
    a, b = train(cfg), train(cfg)
    strip = [{k: v for k, v in row.items() if k != "wall_s"} for row in a.metrics]
    strip_b = [{k: v for k, v in row.items() if k != "wall_s"} for row in b.metrics]
    assert len(strip) == 2
    # nan != nan, so compare the repr of each value.
    assert [{k: repr(v) for k, v in r.items()} for r in strip] == \
        [{k: repr(v) for k, v in r.items()} for r in strip_b]
    assert math.isfinite(a.metrics[-1]["critic_loss"])
    if ALGORITHMS[algo].explorer == "ovd":
        assert math.isfinite(a.metrics[-1]["phi"]) and math.isfinite(a.metrics[-1]["m"])
    other = train(Config(algo=algo, seed=4, **TINY))
    assert other.metrics[-1]["critic_loss"] != a.metrics[-1]["critic_loss"]


@pytest.mark.parametrize("override,match", [
    ({"n_quantiles": 1}, "n_quantiles=1"),
    ({"ovd.explore_step": -0.1}, "ovd.explore_step=-0.1"),
    ({"ovd.beta": -1.0}, "ovd.beta=-1.0"),
    ({"algo": "ppo"}, "algo='ppo'"),
    ({"total_steps": 0}, "total_steps=0"),
    ({"ovd.z_pi": "student"}, "ovd.z_pi='student'"),
])
def test_bad_settings_name_the_setting_and_value(override, match):
    with pytest.raises(ConfigError, match=match):
        train(Config(**TINY).with_overrides(override))


def test_overrides_parse_and_reject():
    cfg = Config().with_overrides(["ovd.beta=1.5", "hidden_sizes=[64, 64]", "seed=7"])
    assert cfg.ovd.beta == 1.5 and cfg.hidden_sizes == (64, 64) and cfg.seed == 7
    with pytest.raises(ConfigError, match="unknown setting 'ovd.betta'"):
        Config().with_overrides(["ovd.betta=1"])
    with pytest.raises(ConfigError, match="seed='abc'"):
        Config().with_overrides(["seed=abc"])
    assert Config.from_dict(cfg.to_dict()) == cfg


def test_unknown_env_is_a_config_error():
    with pytest.raises(ConfigError, match="env_id='NoSuchEnv-v0'"):
        train(Config(**{**TINY, "env_id": "NoSuchEnv-v0"}))


def test_cli_train_writes_metrics(tmp_path, capsys):
    run_dir = tmp_path / "run"
    rc = main(["train", "--algo", "dsac", "--env", "Pendulum-v1", "--seed", "1",
               "--total-steps", "300", "--set", "learning_starts=100", "--run-dir",
               str(run_dir)])
    assert rc == 0
    with (run_dir / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # The fixed columns first, then what the learner records besides them, sorted.
    assert list(rows[0]) == [*fixed_columns(), "entropy_coef_loss", "q_mean"]
    assert rows[-1]["env_steps"] == "300" and rows[-1]["epoch"] == "1"  # integers, not 300.0


def test_cli_unknown_algo_is_one_line(capsys):
    assert main(["train", "--algo", "nope", "--env", "Pendulum-v1"]) == 2
    err = capsys.readouterr().err
    assert "algo='nope'" in err and "Traceback" not in err


@pytest.mark.slow
def test_dsac_learns_pendulum():
    """DSAC on Pendulum-v1 improves its deterministic evaluation clearly over the first epoch."""
    torch.set_num_threads(2)
    cfg = Config(algo="dsac", env_id="Pendulum-v1", seed=0, total_steps=6000,
                 steps_per_epoch=1000, learning_starts=1000, batch_size=128,
                 hidden_sizes=(64, 64), n_quantiles=8, eval_episodes=2, lr=1e-3)
    result = train(cfg)
    returns = [r["eval_return_mean"] for r in result.metrics]
    # A random policy on Pendulum scores about -1200 to -1600; a learned one about -150 to -400.
    assert max(returns[-2:]) > returns[0] + 400, returns
    assert max(returns[-2:]) > -600, returns


def test_run_steps_runs_exactly_n_steps_and_leaves_the_epoch_open():
    # What benchmarks/speed.py times: n act/step/store/update iterations, whatever the epoch
    # arithmetic says, no evaluation and no metrics row; run_epoch then finishes the epoch.
    from ovde.trainer import Trainer

    cfg = Config(algo="sac", env_id="ovde/GridChaos-v0", total_steps=400, steps_per_epoch=200,
                 learning_starts=50, eval_episodes=1, buffer_size=400, hidden_sizes=(8, 8),
                 batch_size=8)
    tr = Trainer(cfg)
    tr.run_steps(70)
    assert tr.env_steps == 70 and tr.epoch == 0 and tr.metrics == []
    assert tr.epoch_acc.counts["critic_loss"] == 20  # updates after learning_starts only
    tr.run_steps(300)  # past the epoch boundary: still exactly n steps
    assert tr.env_steps == 370 and tr.epoch == 0
    row = tr.run_epoch()  # the epoch's end (200) is behind: it evaluates and closes
    assert row is not None and tr.env_steps == 370 and row["env_steps"] == 370
    tr.close()
