"""Run directories end to end: exact resume after SIGKILL and SIGTERM, finished runs, summary,
plots, TensorBoard, the non-finite stop, presets, env state round trips and progress output."""

import csv
import json
import random
import signal
import subprocess
import sys
import time
from io import StringIO
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import ovde
from ovde import Config
from ovde.cli import main
from ovde.envs.state import env_state, restore_env_state
from ovde.metrics import fixed_columns
from ovde.presets import load_preset, preset_names
from ovde.progress import Progress
from ovde.runs import last_fraction_mean
from ovde.trainer import Trainer

# A few thousand steps would do; 1200 keeps the four processes per algorithm well under a
# minute on 2 cores while leaving about 1000 steps of learning after the first checkpoint.
RESUME_ARGS = [
    "--env", "ovde/GridChaos-v0", "--seed", "5", "--total-steps", "1200", "--quiet",
    "--set", "steps_per_epoch=100", "--set", "learning_starts=200", "--set", "batch_size=32",
    "--set", "hidden_sizes=[32,32]", "--set", "n_quantiles=8", "--set", "eval_episodes=1",
    "--set", "checkpoint_every=2", "--set", "torch_threads=1", "--set", "deterministic=true",
]


def _ovde(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "ovde.cli", "train", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _rows_without_wall(path: Path) -> list[dict[str, str]]:
    """metrics.csv minus wall_s, the one column that differs between two identical runs."""
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows and list(rows[0])[:len(fixed_columns())] == list(fixed_columns())
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _wait_for_checkpoint(run_dir: Path, proc: subprocess.Popen, timeout: float = 120) -> None:
    manifest = run_dir / "checkpoints" / "latest.json"
    t0 = time.monotonic()
    while not manifest.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "no checkpoint written"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def reference_runs(tmp_path_factory):
    """The uninterrupted same-seed runs, one per algorithm, started together."""
    base = tmp_path_factory.mktemp("reference")
    procs = {a: _ovde("--algo", a, "--run-dir", str(base / a), *RESUME_ARGS)
             for a in ("dsac", "ovde_g")}
    out = {}
    for algo, p in procs.items():
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        out[algo] = base / algo
    return out


@pytest.mark.parametrize("algo", ["dsac", "ovde_g"])
def test_sigkill_then_resume_matches_uninterrupted(algo, tmp_path, reference_runs):
    """Killed with SIGKILL at a random point after its first checkpoint and resumed, a run ends
    with the same metrics.csv as the uninterrupted run (every column but wall_s)."""
    run_dir = tmp_path / "run"
    proc = _ovde("--algo", algo, "--run-dir", str(run_dir), *RESUME_ARGS)
    _wait_for_checkpoint(run_dir, proc)
    delay = random.Random().uniform(0.0, 2.0)
    time.sleep(delay)
    assert proc.poll() is None, "finished before the kill; the test would prove nothing"
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    killed_at = json.loads((run_dir / "checkpoints" / "latest.json").read_text())["env_steps"]
    assert 0 < killed_at < 1200
    assert not (run_dir / "summary.json").exists()

    resumed = _ovde("--resume", str(run_dir), "--quiet")
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert "Traceback" not in err
    assert _rows_without_wall(run_dir / "metrics.csv") == \
        _rows_without_wall(reference_runs[algo] / "metrics.csv"), (algo, delay, killed_at)
    ref = json.loads((reference_runs[algo] / "summary.json").read_text())
    got = json.loads((run_dir / "summary.json").read_text())
    for k in ("final_eval_return", "last_8pct_eval_return", "frg_epoch", "env_steps"):
        assert got[k] == ref[k]


def test_sigterm_checkpoints_mid_epoch_and_resumes_exactly(tmp_path, reference_runs):
    """SIGTERM finishes the current step, writes a checkpoint (mid-epoch) and exits 143 with
    one line; the resumed run still matches the uninterrupted one."""
    run_dir = tmp_path / "run"
    proc = _ovde("--algo", "dsac", "--run-dir", str(run_dir), *RESUME_ARGS)
    _wait_for_checkpoint(run_dir, proc)
    time.sleep(random.Random().uniform(0.2, 1.5))
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM" in err and "--resume" in err and "Traceback" not in err
    stopped_at = json.loads((run_dir / "checkpoints" / "latest.json").read_text())["env_steps"]
    assert 0 < stopped_at < 1200

    resumed = _ovde("--resume", str(run_dir), "--quiet")
    _, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert _rows_without_wall(run_dir / "metrics.csv") == \
        _rows_without_wall(reference_runs["dsac"] / "metrics.csv"), stopped_at


def test_rerunning_a_finished_run_does_nothing(reference_runs):
    run_dir = reference_runs["dsac"]
    before = {p.name: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    proc = _ovde("--resume", str(run_dir))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "already finished" in out
    after = {p.name: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    assert after == before


TINY = ["--env", "ovde/GridChaos-v0", "--total-steps", "400", "--quiet",
        "--set", "steps_per_epoch=100", "--set", "learning_starts=100", "--set", "batch_size=32",
        "--set", "hidden_sizes=[32,32]", "--set", "n_quantiles=8", "--set", "eval_episodes=1",
        "--set", "checkpoint_every=1", "--set", "torch_threads=1"]


def test_run_dir_contents_summary_and_plots(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["train", "--algo", "ovde_g", "--run-dir", str(run_dir), *TINY]) == 0
    assert "done: 400 steps" in capsys.readouterr().out
    for name in ("config.yaml", "metrics.csv", "summary.json", "learning_curve.png",
                 "state_visits.png", "state_visits.npy", "checkpoints/latest.json",
                 "checkpoints/step_000000400.pt"):
        assert (run_dir / name).is_file(), name
    for png in ("learning_curve.png", "state_visits.png"):
        assert (run_dir / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == \
        ["latest.json", "step_000000400.pt"]  # older ones deleted once the newest is complete
    visits = np.load(run_dir / "state_visits.npy", allow_pickle=False)
    assert visits.sum() == 400
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["env_steps"] == 400 and s["epochs"] == 4 and s["last_8pct_epochs"] == 1
    assert set(s["versions"]) >= {"ovde", "torch", "gymnasium", "mujoco"}
    assert s["versions"]["torch"] == torch.__version__
    assert "ovde_source" in s["versions"]  # a commit in a checkout, None for a wheel
    assert s["steps_per_s"] > 0
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert s["final_eval_return"] == float(rows[-1]["eval_return_mean"])

    # config.yaml is enough to rerun: the same numbers from --config.
    again = tmp_path / "again"
    assert main(["train", "--config", str(run_dir / "config.yaml"), "--run-dir", str(again),
                 "--quiet"]) == 0
    assert _rows_without_wall(again / "metrics.csv") == _rows_without_wall(run_dir / "metrics.csv")


def test_last_fraction_mean_is_last_8_percent_at_most_100():
    assert last_fraction_mean(list(map(float, range(25)))) == 23.5  # ceil(2.0) = 2: (23+24)/2
    assert last_fraction_mean([0.0] * 1150 + [1.0] * 100) == 1.0  # 8% of 1250 = 100 epochs
    vals = list(map(float, range(2000)))  # 8% = 160 > 100: the last 100, mean of 1900..1999
    assert last_fraction_mean(vals) == 1949.5


def test_the_8_percent_are_of_the_training_epochs_after_the_warm_up():
    # Table 3's N-IDP: 100 warm-up + 300 training epochs; the paper's 8% of 300 = 24 epochs.
    vals = [0.0] * 377 + [1.0] * 23
    assert last_fraction_mean(vals, warmup=100) == pytest.approx(23 / 24)
    assert last_fraction_mean(vals) == pytest.approx(23 / 32)     # 8% of all 400: 32 epochs
    assert last_fraction_mean([0.0] * 1250 + [1.0] * 100, warmup=100) == 1.0  # 1250 -> 100
    assert last_fraction_mean([5.0, 7.0], warmup=10) == 7.0      # all warm-up: the last one


def test_config_epochs_counts_a_shorter_last_epoch():
    assert Config(total_steps=135_000, steps_per_epoch=100).epochs == 1350  # paper-gridchaos
    assert Config(total_steps=1050, steps_per_epoch=100).epochs == 11       # last one 50 steps
    assert Config(total_steps=200, steps_per_epoch=1000).epochs == 1        # spe > total


def test_tensorboard_events_and_clear_message_when_missing(tmp_path, capsys, monkeypatch):
    pytest.importorskip("tensorboard")
    run_dir = tmp_path / "tb_run"
    assert main(["train", "--algo", "sac", "--run-dir", str(run_dir), "--tensorboard",
                 *TINY]) == 0
    assert any(p.name.startswith("events.out.tfevents") for p in (run_dir / "tb").iterdir())

    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails
    missing = tmp_path / "missing"
    assert main(["train", "--algo", "sac", "--run-dir", str(missing), "--tensorboard",
                 *TINY]) == 2
    err = capsys.readouterr().err
    assert "pip install 'ovde[tensorboard]'" in err and "Traceback" not in err
    assert not missing.exists()


def test_nonfinite_loss_stops_with_step_range_and_keeps_last_good_checkpoint(
        tmp_path, capsys, monkeypatch):
    original = Trainer.update

    def poisoned(self):
        out = original(self)
        if self.env_steps > 350:
            out["critic_loss"] = out["critic_loss"] * float("nan")
        return out

    monkeypatch.setattr(Trainer, "update", poisoned)
    run_dir = tmp_path / "run"
    rc = main(["train", "--algo", "dsac", "--run-dir", str(run_dir),
               *[a if a != "400" else "600" for a in TINY]])
    err = capsys.readouterr().err
    assert rc == 3, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "non-finite critic_loss" in err and "epoch 4 (env steps 301-400)" in err
    assert "step_000000300.pt" in err
    manifest = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    assert manifest["env_steps"] == 300 and (run_dir / "checkpoints" / manifest["file"]).exists()
    assert not (run_dir / "summary.json").exists()


def test_presets_are_data_with_the_paper_values():
    assert {"paper-gridchaos", "paper-mujoco", "paper-noisy-mujoco", "quickstart"} <= set(
        preset_names())
    for name in preset_names():
        Config.from_dict({**Config().to_dict(), **load_preset(name)}).validate()
    g = load_preset("paper-gridchaos")
    assert (g["steps_per_epoch"], g["total_steps"], g["buffer_size"]) == (100, 135_000, 100_000)
    # rlkit's 1250 epochs start after its warm-up; ours count it (docs/decisions.md).
    ref = load_preset("paper-reference")
    assert (g["total_steps"] - ref["learning_starts"]) // g["steps_per_epoch"] == 1250
    m = load_preset("paper-mujoco")
    assert (m["steps_per_epoch"], m["buffer_size"]) == (1000, 1_000_000)
    n = load_preset("paper-noisy-mujoco")
    assert n["env_kwargs"]["horizon"] == n["steps_per_epoch"] == 100
    for p in (m, n):   # 1250 training epochs after the warm-up, as paper-gridchaos
        assert (p["total_steps"] - ref["learning_starts"]) // p["steps_per_epoch"] == 1250
    assert (m["total_steps"], n["total_steps"]) == (1_260_000, 135_000)
    # The reading study's choice (docs/decisions.md): the paper presets' OVD step is "pdf".
    for name in ("paper-gridchaos", "paper-mujoco", "paper-noisy-mujoco"):
        cfg = Config.from_dict({**Config().to_dict(), **load_preset(name)})
        assert (cfg.ovd.ovd_gradient, cfg.ovd.var_floor) == ("pdf", "relative"), name


def test_cli_preset_then_flags_then_set():
    import argparse

    from ovde.commands.train import add_parser, build_config

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_parser(sub)
    args = parser.parse_args(["train", "--preset", "paper-noisy-mujoco", "--env",
                              "ovde/NoisyHopper-v1", "--seed", "3", "--set",
                              "env_kwargs.horizon=250", "--set", "steps_per_epoch=250"])
    cfg = build_config(args)
    assert cfg.env_id == "ovde/NoisyHopper-v1" and cfg.seed == 3
    assert cfg.env_kwargs == {"horizon": 250} and cfg.steps_per_epoch == 250
    assert cfg.buffer_size == 1_000_000


@pytest.mark.parametrize("env_id", ["ovde/GridChaos-v0", "ovde/NoisyHopper-v1", "Pendulum-v1"])
def test_env_state_round_trip_continues_exactly(env_id):
    """A fresh env given another env's snapshot (its state, RNG and time-limit counter) steps
    exactly as the original does, through the truncation."""
    if "Noisy" in env_id:
        pytest.importorskip("mujoco")
    ovde.envs.register_envs()
    a = gym.make(env_id)
    a.reset(seed=1)
    a.action_space.seed(0)
    for _ in range(37):
        _, _, term, trunc, _ = a.step(a.action_space.sample())
        if term or trunc:
            a.reset()
    snap = json.loads(json.dumps(env_state(a)))  # survives the JSON a checkpoint stores
    b = gym.make(env_id)
    b.reset(seed=99)
    assert restore_env_state(b, snap)
    rng = np.random.default_rng(0)
    for _ in range(250):
        act = rng.uniform(-1, 1, a.action_space.shape).astype(a.action_space.dtype)
        ra, rb = a.step(act), b.step(act)
        assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]
        if ra[2] or ra[3]:
            assert np.array_equal(a.reset()[0], b.reset()[0])


def test_progress_log_lines_and_quiet():
    buf = StringIO()
    p = Progress(total=1000, mode="auto", stream=buf, log_every_s=0.0)  # StringIO: not a tty
    assert p.mode == "log"
    p.update(500, 5, 12.5)
    p.update(1000, 10, 20.0)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and "step 500/1000 (50%)" in lines[0]
    assert "steps/s" in lines[0] and "eval return 12.50" in lines[0] and "ETA" in lines[0]
    quiet = StringIO()
    q = Progress(total=10, mode="none", stream=quiet)
    q.update(10, 1, 0.0)
    q.message("hello")
    assert quiet.getvalue() == ""


def test_api_train_is_the_function(tmp_path):
    res = ovde.train(Config(algo="dsac", env_id="ovde/GridChaos-v0", total_steps=200,
                            steps_per_epoch=100, learning_starts=100, batch_size=32,
                            hidden_sizes=(32, 32), n_quantiles=8, eval_episodes=1),
                     tmp_path / "api")
    assert res.env_steps == 200 and (tmp_path / "api" / "summary.json").exists()




def test_progress_bar_mode_shows_steps_rate_and_eval():
    buf = StringIO()
    p = Progress(total=1000, initial=100, mode="bar", stream=buf)
    p.update(600, 6, 3.25)
    p.bar.refresh()
    p.close()
    text = buf.getvalue()
    assert "600/1000" in text and "step/s" in text and "eval=3.25" in text


class _SignalAt(ovde.Callback):
    """Sends SIGTERM to this process after env step ``step`` (ovde.train's handler then
    checkpoints and raises RunInterrupted)."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_step(self, trainer, step):
        if trainer.env_steps == self.step:
            import os

            os.kill(os.getpid(), signal.SIGTERM)


REFERENCE_LOOP = dict(algo="ovde_g", env_id="ovde/GridChaos-v0", seed=3, total_steps=600,
                      steps_per_epoch=100, learning_starts=150, warmup="policy",
                      train_every=50, temperature_update="first", init="rlkit", batch_size=16,
                      hidden_sizes=(16, 16), n_quantiles=4, eval_episodes=1,
                      checkpoint_every=2, torch_threads=1, deterministic=True)


@pytest.mark.parametrize("stop_at", [120, 275, 600], ids=["mid-warmup", "mid-block", "last-step"])
def test_signal_then_resume_is_exact_with_the_reference_loop(tmp_path, stop_at):
    # The reference-loop options (policy warm-up, update blocks, temperature first, rlkit
    # init) resume exactly from a checkpoint taken in the warm-up, in the middle of an update
    # block's steps, and after the very last step (whose epoch is then evaluated on resume).
    cfg = Config(**REFERENCE_LOOP)
    ovde.train(cfg, tmp_path / "ref")
    with pytest.raises(ovde.RunInterrupted):
        ovde.train(cfg, tmp_path / "run", callbacks=[_SignalAt(stop_at)], handle_signals=True)
    saved = json.loads((tmp_path / "run" / "checkpoints" / "latest.json").read_text())
    assert saved["env_steps"] == stop_at
    assert not (tmp_path / "run" / "summary.json").exists()
    ovde.train(None, tmp_path / "run", resume=True)
    assert _rows_without_wall(tmp_path / "run" / "metrics.csv") == \
        _rows_without_wall(tmp_path / "ref" / "metrics.csv")
    assert len(_rows_without_wall(tmp_path / "run" / "metrics.csv")) == 6
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["epochs"] == 6


def test_paper_presets_use_the_reference_loop():
    ref = load_preset("paper-reference")
    assert ref == {"warmup": "policy", "learning_starts": 10000, "train_every": 1000,
                   "temperature_update": "first", "init": "rlkit"}
    for name in ("paper-gridchaos", "paper-mujoco", "paper-noisy-mujoco"):
        p = load_preset(name)
        for k in ("warmup", "learning_starts", "temperature_update", "init"):
            assert p[k] == ref[k], (name, k)
        assert p["train_every"] == p["steps_per_epoch"], name  # one block per epoch
    g = load_preset("paper-gridchaos")
    assert g["env_kwargs"] == {"noise": "S", "noise_model": "mapped"}


def test_summary_names_the_commit_of_the_code_that_ran(tmp_path):
    """versions.ovde_source: HEAD of the checkout holding the package, +dirty when a file
    below it changed or is new (not ignored), None outside a git checkout."""
    import shutil
    import subprocess

    from ovde.runs import source_revision

    assert source_revision(tmp_path) is None  # not a checkout
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    repo = tmp_path / "repo"
    pkg = repo / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (repo / "notes.md").write_text("results\n")

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c",
                               "user.email=t@t", *args], check=True, capture_output=True,
                              text=True).stdout.strip()

    git("init", "-q")
    assert source_revision(pkg) is None  # a checkout with no commit yet
    git("add", ".")
    git("commit", "-qm", "first")
    head = git("rev-parse", "HEAD")
    assert source_revision(pkg) == head
    (repo / ".gitignore").write_text("__pycache__/\n")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "a.pyc").write_bytes(b"\0")  # ignored: not code that differs
    (repo / "notes.md").write_text("more results\n")  # outside the package
    (repo / "new.py").write_text("z = 3\n")
    assert source_revision(pkg) == head
    (pkg / "new.py").write_text("y = 2\n")  # a new module of the package runs too
    assert source_revision(pkg) == head + "+dirty"
    (pkg / "new.py").unlink()
    (pkg / "a.py").write_text("x = 2\n")
    assert source_revision(pkg) == head + "+dirty"
