"""``ovde train``'s input checks: each bad input is one line on stderr, a non-zero exit, and
nothing written or overwritten; ``--help`` explains every flag with its default."""

import pytest
import torch
from helpers import one_error_line

from ovde.cli import main

SMALL = ["--quiet", "--set", "torch_threads=1", "--set", "hidden_sizes=[32,32]",
         "--set", "n_quantiles=8"]


def _one_error_line(capsys, *needles: str) -> str:
    return one_error_line(capsys.readouterr().err, *needles)


@pytest.mark.parametrize("args,needles", [
    (["--algo", "ppo"], ["algo='ppo'", "unknown algorithm", "ovde_g"]),
    (["--env", "NoSuchEnv-v0"], ["env_id='NoSuchEnv-v0'"]),
    (["--preset", "paper-atari"], ["preset='paper-atari'", "paper-gridchaos"]),
    (["--set", "ovd.betta=1"], ["unknown setting 'ovd.betta'"]),
    (["--set", "seed=abc"], ["seed='abc'", "expected int"]),
    (["--set", "batch_size=1.5"], ["batch_size=1.5"]),
    (["--set", "nonsense"], ["expected key=value"]),
    (["--total-steps", "0"], ["total_steps=0", "must be > 0"]),
    (["--total-steps", "-5"], ["total_steps=-5", "must be > 0"]),
    (["--set", "steps_per_epoch=0"], ["steps_per_epoch=0"]),
    (["--set", "env_kwargs.colour=3"], ["env_kwargs"]),
    (["--config", "/no/such/config.yaml"], ["config file /no/such/config.yaml"]),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, needles):
    run_dir = tmp_path / "run"
    assert main(["train", "--run-dir", str(run_dir), *SMALL, *args]) == 2
    _one_error_line(capsys, *needles)
    assert not run_dir.exists()


def test_existing_run_dir_without_resume_is_refused_and_untouched(tmp_path, capsys):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "metrics.csv").write_text("precious\n")
    assert main(["train", "--run-dir", str(run_dir), *SMALL]) == 2
    _one_error_line(capsys, "already exists", "--resume")
    assert [p.name for p in run_dir.iterdir()] == ["metrics.csv"]
    assert (run_dir / "metrics.csv").read_text() == "precious\n"


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without a GPU")
def test_cuda_without_gpu(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["train", "--device", "cuda", "--run-dir", str(run_dir), *SMALL]) == 2
    _one_error_line(capsys, "no CUDA device", "--device cpu")
    assert not run_dir.exists()


def test_resume_errors(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path / "absent")]) == 2
    _one_error_line(capsys, "no such run directory")
    (tmp_path / "empty").mkdir()
    assert main(["train", "--resume", str(tmp_path / "empty")]) == 2
    _one_error_line(capsys, "not a run directory")
    assert main(["train", "--resume", str(tmp_path / "empty"), "--seed", "3"]) == 2
    _one_error_line(capsys, "keeps the run's own settings", "--seed")
    assert list((tmp_path / "empty").iterdir()) == []


def test_help_explains_every_flag_with_its_default(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--algo", "--env", "--preset", "--config", "--seed", "--total-steps",
                 "--run-dir", "--set", "--tensorboard", "--resume", "--device", "--quiet"):
        assert flag in out, flag
    assert out.count("default") >= 12
    for preset in ("paper-gridchaos", "paper-mujoco", "paper-noisy-mujoco", "quickstart"):
        assert preset in out
