"""Hostile input and hostile conditions (docs/runs.md, "Bad input" and "Hostile conditions").

Bad input: every outcome is a valid set-up or one line on stderr with exit 2, and nothing is
written; the same check whatever the setting's source (``--set``, a config file, a preset,
``ovde.train(Config(...))``). Hostile conditions: a run directory that turns read-only, a
full disk during a checkpoint write, SIGTERM inside a checkpoint write, two processes on one
run directory, checkpoints of another ovde version, format or config. In each: one clear line,
the last good checkpoint intact (loaded to check), and a resumed run whose metrics.csv equals
the uninterrupted run's (every column but wall_s).

Tests run as root here, where ``chmod`` does not stop writes: a read-only directory and a full
disk are simulated by making the file system calls for that directory raise what the kernel
raises (EACCES, ENOSPC), at the lowest level Python offers (``open``, ``os.open``,
``os.replace``, ...), so ovde's own code paths run unchanged above them.
"""

from __future__ import annotations

import builtins
import csv
import dataclasses
import errno
import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from helpers import one_error_line
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ovde
from ovde import Config, ConfigError, RunError
from ovde.checkpoint import FORMAT, latest_checkpoint, load_checkpoint
from ovde.cli import main
from ovde.config import SEED_LIMIT, load_config_yaml, nested_sections
from ovde.metrics import fixed_columns
from ovde.runlock import LOCK_NAME, RunLock, holder

# A 500-step GridChaos run, checkpointed every epoch (100 steps), bit-exact on one thread.
RUN = ["--algo", "dsac", "--env", "ovde/GridChaos-v0", "--seed", "3", "--total-steps", "500",
       "--quiet", "--set", "steps_per_epoch=100", "--set", "learning_starts=100",
       "--set", "batch_size=32", "--set", "hidden_sizes=[32,32]", "--set", "n_quantiles=8",
       "--set", "eval_episodes=1", "--set", "checkpoint_every=1", "--set", "torch_threads=1",
       "--set", "deterministic=true"]
SMALL = ["--quiet", "--total-steps", "300", "--set", "learning_starts=100",
         "--set", "steps_per_epoch=100", "--set", "batch_size=16", "--set", "hidden_sizes=[8]",
         "--set", "n_quantiles=4", "--set", "eval_episodes=1", "--set", "torch_threads=1"]
SMALL_API = dict(env_id="ovde/GridChaos-v0", total_steps=300, learning_starts=100,
                 steps_per_epoch=100, batch_size=16, hidden_sizes=(8,), n_quantiles=4,
                 eval_episodes=1, torch_threads=1)


@pytest.fixture(autouse=True)
def _torch_globals():
    """Runs here set torch's thread count and deterministic mode; put them back."""
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    yield
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(det)


def _one_error_line(err: str, *needles: str) -> str:
    return one_error_line(err, *needles)


def _rows_without_wall(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows and list(rows[0])[:len(fixed_columns())] == list(fixed_columns())
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _snapshot(run_dir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in sorted(run_dir.rglob("*"))
            if p.is_file()}


def _latest_loads(run_dir: Path, steps: int) -> None:
    """The manifest names a complete checkpoint of ``steps`` env steps, and it loads."""
    path, manifest = latest_checkpoint(run_dir / "checkpoints")
    assert manifest["env_steps"] == steps and path.name == f"step_{steps:09d}.pt"
    state = load_checkpoint(path, manifest)
    assert json.loads(state["meta"])["env_steps"] == steps


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted run every interrupted one is compared with."""
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    run_dir = tmp_path_factory.mktemp("reference") / "run"
    try:
        assert main(["train", "--run-dir", str(run_dir), *RUN]) == 0
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(det)
    assert not (run_dir / LOCK_NAME).exists()  # released at the end
    return run_dir


def _resume_matches(run_dir: Path, reference: Path, capsys) -> str:
    capsys.readouterr()
    assert main(["train", "--resume", str(run_dir), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert _rows_without_wall(run_dir / "metrics.csv") == \
        _rows_without_wall(reference / "metrics.csv")
    assert not (run_dir / LOCK_NAME).exists()
    return err


# == the three cases of the report =============================================================
@pytest.mark.parametrize("seed", ["-1", str(SEED_LIMIT), str(2**70)])
def test_seed_outside_its_range_is_one_line(tmp_path, capsys, seed):
    run_dir = tmp_path / "run"
    assert main(["train", "--run-dir", str(run_dir), "--seed", seed, *SMALL]) == 2
    _one_error_line(capsys.readouterr().err, f"seed={seed}", "[0, 2**32)")
    assert not run_dir.exists()
    with pytest.raises(ConfigError, match=r"seed=-1: must be an int in \[0, 2\*\*32\)"):
        ovde.train(Config(**SMALL_API, seed=-1), tmp_path / "api")
    assert not (tmp_path / "api").exists()
    Config(seed=SEED_LIMIT - 1).validate()  # the largest seed is fine


def test_seed_limit_is_the_narrowest_library_range():
    """SEED_LIMIT's docstring: numpy's legacy seeding (Stable-Baselines3's set_random_seed)
    stops at 2**32; SeedSequence and Gymnasium take more; all refuse negatives."""
    saved = np.random.get_state()  # noqa: NPY002 - the legacy API is the point
    np.random.seed(SEED_LIMIT - 1)  # noqa: NPY002
    with pytest.raises(ValueError):
        np.random.seed(SEED_LIMIT)  # noqa: NPY002
    np.random.set_state(saved)  # noqa: NPY002
    np.random.SeedSequence(2**70)
    with pytest.raises(ValueError):
        np.random.SeedSequence(-1)
    env = gym.make("Pendulum-v1")
    env.reset(seed=2**70)
    with pytest.raises(gym.error.Error):
        env.reset(seed=-1)
    torch.Generator().manual_seed(2**64 - 1)
    with pytest.raises((RuntimeError, ValueError)):  # "Overflow when unpacking long long"
        torch.Generator().manual_seed(2**64)


@pytest.mark.parametrize("sets,needles", [
    # a batch larger than the replay can ever hold
    (["buffer_size=10", "batch_size=256"], ["batch_size=256 with buffer_size=10", "= 10"]),
    (["buffer_size=1000", "batch_size=301"], ["batch_size=301 with total_steps=300", "= 300"]),
    # no update would ever happen
    (["learning_starts=300"], ["learning_starts=300 with total_steps=300", "updates_per_step=0"]),
    (["learning_starts=5000"], ["learning_starts=5000", "no update would ever happen"]),
    (["train_every=201"], ["train_every=201 with learning_starts=100 and total_steps=300",
                           "= 301 env steps"]),
])
def test_settings_that_constrain_each_other_are_checked_together(tmp_path, capsys, sets,
                                                                 needles):
    run_dir = tmp_path / "run"
    args = [a for s in sets for a in ("--set", s)]
    assert main(["train", "--run-dir", str(run_dir), *SMALL, *args]) == 2
    _one_error_line(capsys.readouterr().err, *needles)
    assert not run_dir.exists()


@pytest.mark.parametrize("over", [
    {"batch_size": 300, "buffer_size": 300},  # the boundary: a batch of the whole replay
    {"train_every": 200},  # one block exactly at the last step: 100 + 200 = 300
    {"learning_starts": 300, "updates_per_step": 0},  # a run without learning, asked for
    {"steps_per_epoch": 1000},  # one epoch of 300 steps
    {"checkpoint_every": 0, "checkpoint_every_s": 0.0},  # only the final checkpoint
    {"checkpoint_every": 99},  # beyond the run's 3 epochs: only the final checkpoint
    {"learning_starts": 10, "batch_size": 64},  # early batches repeat transitions
    {"eval_episodes": 0},  # no evaluation: the eval columns are nan
])
def test_combinations_that_are_fine(over):
    Config(**{**SMALL_API, **over}).validate()


def test_fine_combinations_run(tmp_path):
    """Two of the "fine" combinations end to end: one epoch shorter than steps_per_epoch, and
    only the final checkpoint."""
    res = ovde.train(Config(**{**SMALL_API, "steps_per_epoch": 1000, "checkpoint_every": 0,
                               "checkpoint_every_s": 0.0}), tmp_path / "run")
    assert res.env_steps == 300 and len(res.metrics) == 1
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir()) == \
        ["latest.json", "step_000000300.pt"]


@pytest.mark.parametrize("content,needles", [
    (b"algo: dsac\n  seed: [1\n", ["not valid YAML at line 2, column 7"]),
    (b"algo: dsac\n\tseed: 1\n", ["not valid YAML at line 2", "'\\t'"]),
    (b"hidden_sizes: [64, 64\n", ["not valid YAML", "expected ','"]),
    (b'"unterminated\n', ["not valid YAML", "end of stream"]),
    (b"seed: 1\nseed: 2\n", ["key 'seed' appears twice (lines 1 and 2)"]),
    (b"\xff\xfe\x00binary", ["not UTF-8 text (byte 0xff at offset 0)"]),
    (b"- 1\n- 2\n", ["config=[1, 2]: expected a mapping"]),
    (b"just a string\n", ["expected a mapping"]),
    (b"a: !!python/object:os.system x\n", ["could not determine a constructor"]),
    (b"ovd: 3\n", ["ovd=3: expected a mapping"]),
    (b"include: [paper-reference]\n", ["unknown setting 'include'"]),
    (b"batch_size: 256\nbuffer_size: 10\n", ["batch_size=256 with buffer_size=10"]),
])
def test_broken_config_file_is_exactly_one_line_naming_the_file(tmp_path, capsys, content,
                                                                needles):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    run_dir = tmp_path / "run"
    assert main(["train", "--config", str(path), "--run-dir", str(run_dir), "--quiet"]) == 2
    err = capsys.readouterr().err
    _one_error_line(err, *needles)
    if "buffer_size=10" not in needles[0]:  # the last one is found when the run is built
        assert f"config file {path}" in err
    assert not run_dir.exists()


# == one validation path ===========================================================================
def test_the_python_api_coerces_and_checks_like_the_cli(tmp_path):
    assert Config(hidden_sizes=[64, 64]).hidden_sizes == (64, 64)  # list -> the real tuple
    assert Config(hidden_sizes=[64, 64]) == Config(hidden_sizes=(64, 64))
    seed = Config(seed=np.int64(3)).seed  # numpy ints from np.arange sweeps
    assert seed == 3 and type(seed) is int
    assert type(Config(gamma=1).gamma) is float
    assert Config(ovd={"beta": 2.0}).ovd.beta == 2.0
    assert Config(rnd=ovde.RNDConfig(hidden_sizes=[16])).rnd.hidden_sizes == (16,)
    for kwargs, match in [({"seed": "3"}, "seed='3': expected int"),
                          ({"gamma": float("nan")}, "gamma=nan: must be finite"),
                          ({"total_steps": 1.5}, "total_steps=1.5: expected int"),
                          ({"warmup": "random"}, "warmup='random': must be"),
                          ({"ovd": 3}, "ovd=3: expected OVDConfig or a mapping"),
                          ({"ovd": ovde.OVDConfig(beta="x")}, "ovd.beta='x': expected float"),
                          ({"env_kwargs": ["noise"]}, "env_kwargs=['noise']: expected a mapping")]:
        with pytest.raises(ConfigError, match=re.escape(match)):
            Config(**kwargs)
    with pytest.raises(ConfigError, match="batch_size=256 with buffer_size=10"):
        ovde.train(Config(**{**SMALL_API, "batch_size": 256, "buffer_size": 10}),
                   tmp_path / "run")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("source", ["--set", "--config", "api", "trainer"])
def test_one_message_whatever_the_source(tmp_path, capsys, source):
    """The same bad pair gives the same text from every source."""
    from ovde.trainer import Trainer

    text = ("batch_size=256 with buffer_size=10: a batch is drawn from the replay, which never "
            "holds more than min(buffer_size, total_steps) = 10 transitions")
    run_dir = tmp_path / "run"
    if source in ("--set", "--config"):
        if source == "--set":
            extra = ["--set", "batch_size=256", "--set", "buffer_size=10"]
        else:
            (tmp_path / "c.yaml").write_text("batch_size: 256\nbuffer_size: 10\n")
            extra = ["--config", str(tmp_path / "c.yaml")]
        assert main(["train", "--run-dir", str(run_dir), "--quiet", *extra]) == 2
        _one_error_line(capsys.readouterr().err, text)
    else:
        cfg = Config(**{**SMALL_API, "batch_size": 256, "buffer_size": 10})
        with pytest.raises(ConfigError) as exc:
            ovde.train(cfg, run_dir) if source == "api" else Trainer(cfg)
        assert text in str(exc.value)
    assert not run_dir.exists()


def _overcommit_always() -> bool:
    try:
        return Path("/proc/sys/vm/overcommit_memory").read_text().strip() == "1"
    except OSError:
        return False


SETUP_ERRORS = [
    (["--set", "env_kwargs.walls=7"], ["env_kwargs={'walls': 7}", "unexpected keyword argument"]),
    (["--set", "env_kwargs.noise=Z"], ["unknown GridChaos noise preset 'Z'"]),
    (["--set", "env_kwargs.noise=5"], ["env_kwargs={'noise': 5}"]),
    (["--set", "env_kwargs.max_steps=abc"], ["env_kwargs={'max_steps': 'abc'}"]),
    (["--set", "env_kwargs.render_mode=human"], ["multiple values for keyword argument"]),
    (["--set", "device=cudafoo"], ["device='cudafoo': must be 'cpu', 'cuda' or 'cuda:<index>'"]),
    (["--set", "device=cuda:99"], ["device='cuda:99'"]),
    (["--env", "CartPole-v1"], ["needs a Box action space"]),
    (["--env", "ovde/NoisyHopper-v0", "--set", "env_kwargs.horizon=-1"],
     ["horizon must be >= 1"]),
    (["--env", "Hopper-v5", "--set", "env_kwargs.xml_file=/no/such/model.xml"],
     ["env_id='Hopper-v5'", "/no/such/model.xml does not exist"]),
    (["--env", "Hopper-v5", "--set", "env_kwargs.frame_skip=0"],
     ["env_kwargs={'frame_skip': 0}", "ZeroDivisionError"]),
    (["--set", "hidden_sizes=[1000000000000]"], ["hidden_sizes=[1000000000000]", "failed"]),
]


@pytest.mark.parametrize("args,needles", SETUP_ERRORS)
def test_errors_inside_gymnasium_mujoco_or_torch_are_one_line(tmp_path, capsys, args, needles):
    if any("Hopper" in a for a in args):
        pytest.importorskip("mujoco")
    if "hidden_sizes=[1000000000000]" in args and _overcommit_always():
        pytest.skip("vm.overcommit_memory=1: an 8 TB allocation would not fail at once")
    run_dir = tmp_path / "run"
    assert main(["train", "--run-dir", str(run_dir), *SMALL, *args]) == 2
    _one_error_line(capsys.readouterr().err, *needles)
    assert not run_dir.exists()


# == property: random settings through the CLI =====================================================
def _keys() -> list[str]:
    from ovde.codec import field_types

    keys = [k for k in field_types(Config) if k not in nested_sections()]
    for sec, cls in nested_sections().items():
        keys += [f"{sec}.{k}" for k in field_types(cls)]
    return keys


KEYS = _keys()
ODD_KEYS = ["nope", "ovd.nope", "ovd", "seed.x", "hidden_sizes.0", "env_kwargs", "extensions",
            "env_kwargs.noise", "env_kwargs.max_steps", "env_kwargs.max_move",
            "env_kwargs.start_low", "env_kwargs.zzz", "extensions.zzz.a", "", "=", " seed"]
WORDS = ["auto", "cpu", "cuda", "cuda:1", "gaussian", "quantile", "paper", "pdf", "full",
         "uniform", "policy", "torch", "rlkit", "after_actor", "first", "dsac", "ovde_g", "sac",
         "ovde/GridChaos-v0", "Pendulum-v1", "MountainCarContinuous-v0", "CartPole-v1", "A",
         "S", "mapped", "raw", "true", "null", "~", ".inf", "-.inf", ".nan", "1e400", "0x10",
         "1_000", "[]", "{}", "[8, 8]", "[0]", "[-1]", "{noise: A}", "[1, 2", "{a: 1", "'x",
         "!!python/object:os.system x", "&a [*a]"]
def _yaml(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True).split("\n...")[0].strip()


SCALARS = st.one_of(
    st.integers(-3, 3), st.integers(-2**40, 2**40), st.sampled_from([0, 1, 2**32, 2**63]),
    st.floats(allow_nan=True, allow_infinity=True, width=64), st.booleans(), st.none(),
    st.lists(st.integers(-2, 300), max_size=3))
RAW = st.one_of(
    SCALARS.map(_yaml),
    st.sampled_from(WORDS),
    st.text(alphabet="abc019-.:,[]{}'\" e_", max_size=8))


def _typed(key: str):
    """Values of the field's own type near its valid range (so that many lists of overrides
    are valid set-ups), plus one wrong choice for literals."""
    import typing

    from ovde.codec import field_types

    cls, name = (Config, key) if "." not in key else \
        (nested_sections()[key.split(".")[0]], key.split(".")[1])
    typ = field_types(cls)[name]
    origin, args = typing.get_origin(typ), typing.get_args(typ)
    if typ is bool:
        values = st.booleans()
    elif typ is int:
        values = st.integers(-1, 400)
    elif typ is float:
        values = st.floats(-0.5, 2.0)
    elif origin is typing.Literal:
        values = st.sampled_from([*args, "bogus"])
    elif origin is tuple:
        values = st.lists(st.integers(0, 64), max_size=3)
    elif origin is dict:
        values = st.sampled_from([{}, {"noise": "A"}, {"zzz": 1}, {"max_steps": 50}])
    elif str in args:  # float | str: a number or "auto"
        values = st.one_of(st.floats(-0.5, 2.0), st.sampled_from(["auto", "bogus"]))
    else:  # str
        values = st.sampled_from(WORDS)
    return values.map(_yaml)


TYPED = st.sampled_from(KEYS).flatmap(lambda k: st.tuples(st.just(k), _typed(k)))
RANDOM = st.tuples(st.one_of(st.sampled_from(KEYS), st.sampled_from(ODD_KEYS)), RAW)
OVERRIDE = st.one_of(TYPED, RANDOM)

TALLY: dict[str, int] = {}


class _SetUpDone(Exception):
    """Raised in place of the first epoch: the run was set up without error."""


def _bounded(cfg: Config) -> bool:
    """Small enough to build in a unit test: a few MB of networks and replay, few threads."""
    layers = [*cfg.hidden_sizes, *cfg.rnd.hidden_sizes]
    return (max(layers) <= 512 and len(layers) <= 8 and cfg.n_quantiles <= 256
            and cfg.n_critics <= 8 and cfg.rnd.embedding_dim <= 1024
            and cfg.torch_threads <= 2 and min(cfg.buffer_size, cfg.total_steps) <= 10**6
            and not cfg.ovd.compile)


@settings(max_examples=200, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(overrides=st.lists(OVERRIDE, min_size=1, max_size=3))
def _random_settings_property(overrides, monkeypatch_):
    import argparse

    from ovde.commands.train import add_parser, build_config

    sets = [a for k, v in overrides for a in ("--set", f"{k}={v}")]
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        argv = ["train", "--run-dir", str(run_dir), *SMALL, *sets]
        parser = argparse.ArgumentParser()
        add_parser(parser.add_subparsers(dest="command"))
        try:
            cfg = build_config(parser.parse_args(argv)).resolved()
        except ConfigError:
            cfg = None
        if cfg is not None and not _bounded(cfg):
            event("valid, too large to build here")
            TALLY["large"] = TALLY.get("large", 0) + 1
            return
        if time.monotonic() - TALLY["t0"] > TALLY["budget_s"]:
            event("skipped: over the time budget")
            TALLY["skipped"] = TALLY.get("skipped", 0) + 1
            return
        err = io.StringIO()
        monkeypatch_.setattr(sys, "stderr", err)
        try:
            rc = main(argv)
        except _SetUpDone:
            # A valid set-up: its config.yaml reads back as the config that was built.
            assert cfg is not None, overrides
            assert load_config_yaml(run_dir / "config.yaml") == cfg
            assert not (run_dir / LOCK_NAME).exists()
            event("valid set-up")
            TALLY["valid"] = TALLY.get("valid", 0) + 1
        else:
            assert rc == 2, (overrides, rc, err.getvalue())
            _one_error_line(err.getvalue())
            assert not run_dir.exists(), (overrides, err.getvalue())
            kind = "config error" if cfg is None else "set-up error"
            event(kind)
            TALLY[kind] = TALLY.get(kind, 0) + 1
        finally:
            monkeypatch_.setattr(sys, "stderr", sys.__stderr__)


def test_random_settings_are_a_valid_set_up_or_one_line(monkeypatch):
    """200 seeded random lists of 1-3 ``--set key=value`` (every Config field, odd keys,
    YAML scalars, lists, words, junk text) through ``ovde.cli.main``: each is a valid set-up
    (its config.yaml reads back equal) or exit 2 with one line and no run directory, never a
    traceback. The first epoch is replaced by a sentinel, so a valid set-up stops after
    building the env, networks and replay and writing config.yaml. Bounded: 200 examples (about
    10 s on 2 busy cores), and after 45 s the remaining examples stop before building (counted;
    at least 100 must have run through ``main``)."""
    from ovde.trainer import Trainer

    def no_training(self, stop=None):
        raise _SetUpDone

    monkeypatch.setattr(Trainer, "run_epoch", no_training)
    TALLY.clear()
    TALLY.update(t0=time.monotonic(), budget_s=45.0)
    _random_settings_property(monkeypatch_=monkeypatch)
    built = TALLY.get("valid", 0) + TALLY.get("set-up error", 0)
    assert TALLY.get("valid", 0) >= 20 and TALLY.get("config error", 0) >= 50, TALLY
    assert TALLY.get("set-up error", 0) >= 10, TALLY
    assert built + TALLY.get("config error", 0) >= 100, TALLY


# == hostile conditions ============================================================================
class _FileSystem:
    """Makes writes under ``root`` fail the way the kernel fails them, while ``on``."""

    WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND

    def __init__(self, monkeypatch, root: Path, err: int) -> None:
        self.root, self.err, self.on = str(root.resolve()), err, False
        self._open, self._os_open = builtins.open, os.open
        monkeypatch.setattr(builtins, "open", self.open)
        monkeypatch.setattr(io, "open", self.open)
        monkeypatch.setattr(os, "open", self.os_open)
        for name in ("replace", "rename", "unlink", "remove", "mkdir", "rmdir"):
            monkeypatch.setattr(os, name, self._guard(getattr(os, name)))

    def _inside(self, path) -> bool:
        try:
            p = os.path.abspath(os.fspath(path))
        except TypeError:
            return False
        return self.on and (p == self.root or p.startswith(self.root + os.sep))

    def _fail(self, path) -> OSError:
        return OSError(self.err, os.strerror(self.err), os.fspath(path))

    def _guard(self, fn):
        def guarded(path, *args, **kwargs):
            if self._inside(path) or (args and self._inside(args[0])):
                raise self._fail(path)
            return fn(path, *args, **kwargs)
        return guarded

    def open(self, file, mode="r", *args, **kwargs):
        if not isinstance(file, int) and any(c in mode for c in "wax+") and self._inside(file):
            raise self._fail(file)
        return self._open(file, mode, *args, **kwargs)

    def os_open(self, path, flags, *args, **kwargs):
        if flags & self.WRITE_FLAGS and self._inside(path):
            raise self._fail(path)
        return self._os_open(path, flags, *args, **kwargs)


def _after_checkpoint(monkeypatch, steps: int, action) -> None:
    """Call ``action()`` right after the checkpoint of ``steps`` env steps is written."""
    import ovde.checkpoint as ck

    real = ck.save_checkpoint

    def save(folder, state, env_steps, **kwargs):
        path = real(folder, state, env_steps, **kwargs)
        if env_steps == steps:
            action()
        return path

    monkeypatch.setattr(ck, "save_checkpoint", save)


def test_run_dir_turns_read_only_mid_run(tmp_path, capsys, monkeypatch, reference):
    """After the checkpoint at 300 steps the directory refuses writes (EACCES, as a chmod
    would for a non-root user): the epoch-400 metrics.csv write fails, the run stops with one
    line naming that file and the kept checkpoint, nothing in the directory changed; once
    writable again, --resume finishes it exactly (and takes over the lock file the stopped
    run could not remove)."""
    run_dir = tmp_path / "run"
    fs = _FileSystem(monkeypatch, run_dir, errno.EACCES)
    frozen: dict[str, bytes] = {}

    def freeze():
        frozen.update(_snapshot(run_dir))
        fs.on = True

    _after_checkpoint(monkeypatch, 300, freeze)
    assert main(["train", "--run-dir", str(run_dir), *RUN]) == 2
    _one_error_line(capsys.readouterr().err, "metrics.csv.tmp: could not be written "
                    "(Permission denied)", "step_000000300.pt is kept",
                    f"continue with: ovde train --resume {run_dir}")
    fs.on = False
    assert frozen and _snapshot(run_dir) == frozen  # not a byte changed after it froze
    assert (run_dir / LOCK_NAME).exists()  # could not be removed: stale now
    _latest_loads(run_dir, 300)
    monkeypatch.undo()
    _resume_matches(run_dir, reference, capsys)


@pytest.mark.parametrize("where", ["checkpoint file", "manifest"])
def test_disk_full_during_a_checkpoint_write(tmp_path, capsys, monkeypatch, reference, where):
    """ENOSPC while the checkpoint of 400 steps is written (half its bytes, or the manifest):
    one line, the temporary and unnamed files removed, the checkpoint of 300 still named and
    loading; --resume then matches the uninterrupted run."""
    run_dir = tmp_path / "run"
    target = "step_000000400.pt.tmp" if where == "checkpoint file" else "latest.json.tmp"
    real_open = builtins.open
    state = {"armed": True}

    class HalfWritten:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, name):
            return getattr(self.fh, name)

    def full_disk_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        name = os.path.basename(os.fspath(file)) if not isinstance(file, int) else ""
        if state["armed"] and name == target and "w" in mode and \
                (where == "checkpoint file" or (run_dir / "checkpoints" /
                                                "step_000000400.pt").exists()):
            state["armed"] = False
            return HalfWritten(fh)
        return fh

    monkeypatch.setattr(builtins, "open", full_disk_open)
    monkeypatch.setattr(io, "open", full_disk_open)
    assert main(["train", "--run-dir", str(run_dir), *RUN]) == 2
    assert not state["armed"]
    _one_error_line(capsys.readouterr().err, "step_000000400.pt: checkpoint could not be "
                    "written (No space left on device)", "step_000000300.pt is kept",
                    "--resume")
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == \
        ["latest.json", "step_000000300.pt"]
    _latest_loads(run_dir, 300)
    monkeypatch.undo()
    _resume_matches(run_dir, reference, capsys)


SIGNAL_SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    import ovde.checkpoint as ck
    from ovde.cli import main

    target, signals = sys.argv[1], int(sys.argv[2])
    real = ck._atomic_write_bytes

    def hooked(path, data):
        if path.name == target:
            tmp = path.with_name(path.name + ".tmp")
            with open(tmp, "wb") as fh:  # half the bytes are on disk when the signal comes
                fh.write(data[: len(data) // 2])
            for _ in range(signals):
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # let Python run the handler before the next one
        real(path, data)

    ck._atomic_write_bytes = hooked
    sys.exit(main(sys.argv[3:]))
""")


@pytest.mark.parametrize("signals", [1, 2])
def test_sigterm_while_a_checkpoint_is_written(tmp_path, capsys, reference, signals):
    """SIGTERM inside the write of the checkpoint at 300 steps. One signal: the write
    completes (the handler only sets a flag), the run stops at that checkpoint with exit 143
    and one line. Two: the second is not caught and kills the process mid-write;
    the manifest still names the checkpoint at 200, complete. Either way --resume matches the
    uninterrupted run."""
    script = tmp_path / "hooked.py"
    script.write_text(SIGNAL_SCRIPT)
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(script), "step_000000300.pt", str(signals),
                             "train", "--run-dir", str(run_dir), *RUN],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=300)
    if signals == 1:
        # The flag is seen once the epoch's callbacks (this checkpoint) are done: no further
        # step is taken and the checkpoint just written is the one to resume from.
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert err.count("\n") == 1 and "interrupted by SIGTERM at env step 300" in err, err
        _latest_loads(run_dir, 300)
        assert not (run_dir / LOCK_NAME).exists()
    else:
        assert proc.returncode == -signal.SIGTERM, err
        _latest_loads(run_dir, 200)
        assert (run_dir / "checkpoints" / "step_000000300.pt.tmp").exists()  # the half file
        assert json.loads((run_dir / LOCK_NAME).read_text())["pid"] == proc.pid  # stale
    _resume_matches(run_dir, reference, capsys)


HOLDER = "import sys, time; from ovde.runlock import RunLock; RunLock(sys.argv[1]).acquire(); " \
         "print('locked', flush=True); time.sleep(120)"


def test_second_process_is_refused_and_a_stale_lock_is_taken_over(tmp_path, capsys):
    run_dir = tmp_path / "run"
    holder_proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(run_dir)],
                                   stdout=subprocess.PIPE, text=True)
    try:
        assert holder_proc.stdout.readline().strip() == "locked"
        info = holder(run_dir)
        assert info["pid"] == holder_proc.pid
        # A new run and a resume of that directory are both refused; nothing is written.
        for args in (["--run-dir", str(run_dir), *SMALL], ["--resume", str(run_dir)]):
            assert main(["train", *args]) == 2
            _one_error_line(capsys.readouterr().err, f"{run_dir} is in use by another ovde "
                            f"process (pid {holder_proc.pid} on host")
            assert sorted(p.name for p in run_dir.iterdir()) == [LOCK_NAME]
        with pytest.raises(RunError, match="in use"):
            RunLock(run_dir).acquire()
    finally:
        holder_proc.kill()
        holder_proc.wait()
    # Killed: its lock file (naming its pid) stays, but the kernel dropped its lock.
    assert json.loads((run_dir / LOCK_NAME).read_text())["pid"] == holder_proc.pid
    assert holder(run_dir) is None
    args = [a for a in SMALL if a != "--quiet"]
    assert main(["train", "--run-dir", str(run_dir), *args]) == 0
    err = capsys.readouterr().err
    assert f"took over the stale lock of pid {holder_proc.pid}" in err and "(not running)" in err
    assert (run_dir / "summary.json").exists() and not (run_dir / LOCK_NAME).exists()


def test_a_running_training_process_keeps_its_run_dir(tmp_path, capsys):
    """A real run in another process: --resume of its directory is refused, naming its pid,
    while it trains; it is not disturbed (it then stops on SIGTERM as usual)."""
    run_dir = tmp_path / "run"
    args = [a if a != "500" else "100000" for a in RUN]
    proc = subprocess.Popen([sys.executable, "-m", "ovde.cli", "train", "--run-dir",
                             str(run_dir), *args], stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (run_dir / "checkpoints" / "latest.json").exists():
            assert proc.poll() is None and time.monotonic() - t0 < 120
            time.sleep(0.05)
        assert main(["train", "--resume", str(run_dir)]) == 2
        _one_error_line(capsys.readouterr().err, f"in use by another ovde process (pid "
                        f"{proc.pid}")
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 128 + signal.SIGTERM, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not (run_dir / LOCK_NAME).exists()


def _stopped_copy(tmp_path: Path, reference: Path) -> Path:
    run_dir = tmp_path / "run"
    shutil.copytree(reference, run_dir)
    (run_dir / "summary.json").unlink()  # as after a crash before the summary
    return run_dir


def _rewrite_checkpoint(run_dir: Path, change) -> None:
    """Load the latest checkpoint, ``change(state)``, and install it with a matching
    manifest (so the failure is the content's, not the checksum's)."""
    folder = run_dir / "checkpoints"
    path, manifest = latest_checkpoint(folder)
    state = torch.load(path, weights_only=True)
    change(state)
    buf = io.BytesIO()
    torch.save(state, buf)
    data = buf.getvalue()
    path.write_bytes(data)
    manifest.update(size=len(data), sha256=hashlib.sha256(data).hexdigest())
    (folder / "latest.json").write_text(json.dumps(manifest))


def _set_meta(state, **kv):
    state["meta"] = json.dumps({**json.loads(state["meta"]), **kv})


@pytest.mark.parametrize("case,change,needles", [
    ("format", lambda s: s.update(format="ovde-checkpoint/2"),
     ["checkpoint format 'ovde-checkpoint/2'", f"reads {FORMAT!r} only"]),
    ("version, content missing", lambda s: (_set_meta(s, ovde_version="0.0.1"),
                                           s.pop("replay")),
     ["cannot be restored by ovde", "(written by ovde 0.0.1)", "KeyError: 'replay'"]),
    ("version, shapes differ", lambda s: (_set_meta(s, ovde_version="9.0"),
                                         s["learner"]["actor"].update(
        {k: torch.zeros(3) for k in s["learner"]["actor"]})),
     ["cannot be restored by ovde", "(written by ovde 9.0)", "RuntimeError"]),
    ("version, unknown setting", lambda s: (_set_meta(s, ovde_version="0.2.0"), s.update(
        config=json.dumps({**json.loads(s["config"]), "new_setting": 1}))),
     ["its config does not fit this ovde", "written by ovde 0.2.0",
      "unknown setting 'new_setting'"]),
])
def test_checkpoint_of_another_version_or_format_is_one_line_and_untouched(
        tmp_path, capsys, reference, case, change, needles):
    run_dir = _stopped_copy(tmp_path, reference)
    _rewrite_checkpoint(run_dir, change)
    before = _snapshot(run_dir)
    capsys.readouterr()
    assert main(["train", "--resume", str(run_dir), "--quiet"]) == 2
    _one_error_line(capsys.readouterr().err, *needles)
    assert _snapshot(run_dir) == before


def test_checkpoint_of_another_version_that_fits_resumes_with_a_warning(tmp_path, capsys,
                                                                        reference):
    run_dir = _stopped_copy(tmp_path, reference)
    _rewrite_checkpoint(run_dir, lambda s: _set_meta(s, ovde_version="0.0.1"))
    err = _resume_matches(run_dir, reference, capsys)
    assert err.count("\n") == 1 and "checkpointed by ovde 0.0.1 and is resumed by ovde " \
        f"{ovde.__version__}" in err
    assert (run_dir / "summary.json").exists()


def test_resume_with_another_config_is_refused(tmp_path, reference):
    run_dir = _stopped_copy(tmp_path, reference)
    before = _snapshot(run_dir)
    other = load_config_yaml(run_dir / "config.yaml").with_overrides({"seed": 4})
    with pytest.raises(RunError, match="the given config differs from the run's"):
        ovde.train(other, run_dir, resume=True)
    assert _snapshot(run_dir) == before


def test_set_applies_repeated_keys_in_order():
    # Each --set over the one before, a repeated key included: {} then noise=B.
    cfg = Config().with_overrides(["env_kwargs.noise=A", "env_kwargs={}", "env_kwargs.noise=B"])
    assert cfg.env_kwargs == {"noise": "B"}
    with pytest.raises(ConfigError, match="'env_kwargs' was set to None before, not a mapping"):
        Config().with_overrides(["env_kwargs=null", "env_kwargs.noise=A"])
    with pytest.raises(ConfigError, match="'ovd' was set to 3 before, not a mapping"):
        Config().with_overrides(["ovd=3", "ovd.beta=1"])


def test_run_killed_before_its_first_checkpoint(tmp_path, capsys, reference):
    """A directory with config.yaml and a partial metrics.csv but no checkpoint (killed
    early): --run-dir refuses and points to --resume; --resume starts it again from step 0
    with its config.yaml and ends with the uninterrupted run's metrics."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    shutil.copy(reference / "config.yaml", run_dir / "config.yaml")
    rows = (reference / "metrics.csv").read_text().splitlines()
    (run_dir / "metrics.csv").write_text("\n".join(rows[:2]) + "\n")
    before = _snapshot(run_dir)
    assert main(["train", "--run-dir", str(run_dir), *RUN]) == 2
    _one_error_line(capsys.readouterr().err, "stopped before its first checkpoint",
                    f"--resume {run_dir}")
    assert _snapshot(run_dir) == before
    _resume_matches(run_dir, reference, capsys)


def test_the_table_in_docs_runs_md_names_real_tests():
    """docs/runs.md, "Hostile conditions": >= 30 cases, each pinned by a test that exists."""
    text = (Path(__file__).parents[1] / "docs" / "runs.md").read_text()
    table = text[text.index("| # | condition |"):]
    rows = [r for r in table.splitlines() if re.match(r"\| \d+ \|", r)]
    assert len(rows) >= 30
    assert [int(r.split("|")[1]) for r in rows] == list(range(1, len(rows) + 1))
    stated = re.search(r"The table below lists\s+(\d+) conditions", text)
    assert stated and int(stated.group(1)) == len(rows)  # the totals match the table
    assert f"All {len(rows)} are clean" in text
    for row in rows:
        refs = re.findall(r"`(tests/\w+\.py)::(\w+)(?:\[[^\]]*\])?`", row)
        assert refs, row
        for path, name in refs:
            source = (Path(__file__).parents[1] / path).read_text()
            assert re.search(rf"^def {name}\(", source, re.M), (path, name)


# == Reliability II (issue 26) =====================================================================
# -- 1: config sources compose key by key ----------------------------------------------------------
# Each source sets one key of its own and the shared key ``lr``; the later source must win on
# ``lr`` and every source's own key must survive (on d403bc1 a config file replaced the preset
# and the CLI defaults whole).
SOURCES = ("preset", "config", "flags", "set")
"""The documented order (docs/runs.md, "Starting a run"), earliest first."""


def _source_args(tmp_path: Path, chosen: tuple[str, ...]) -> list[str]:
    """``ovde train`` arguments giving each chosen source's settings: the preset quickstart
    (its total_steps, hidden_sizes, ...), a partial config file (lr, gamma), the flag --seed
    and --env, and --set (lr, tau, seed)."""
    args: list[str] = []
    if "preset" in chosen:
        args += ["--preset", "quickstart"]  # total_steps 15000, lr from the defaults
    if "config" in chosen:
        path = tmp_path / "partial.yaml"
        # a partial file, lr in exponent form (case 5)
        path.write_text("lr: 2e-4\ngamma: 0.9\nenv_id: Pendulum-v1\nseed: 2\n")
        args += ["--config", str(path)]
    if "flags" in chosen:
        args += ["--seed", "7", "--env", "ovde/GridChaos-v0"]
    if "set" in chosen:
        args += ["--set", "lr=3e-4", "--set", "tau=0.01", "--set", "seed=9"]
    return args


def _expected(chosen: tuple[str, ...]) -> dict[str, Any]:
    """The documented composition of the chosen sources, computed independently: the Config
    defaults with the CLI's env, then each source's keys in SOURCES order."""
    from ovde.presets import load_preset

    want: dict[str, Any] = {**Config().to_dict(), "env_id": "ovde/GridChaos-v0"}
    layers = {"preset": load_preset("quickstart"),
              "config": {"lr": 2e-4, "gamma": 0.9, "env_id": "Pendulum-v1", "seed": 2},
              "flags": {"seed": 7, "env_id": "ovde/GridChaos-v0"},
              "set": {"lr": 3e-4, "tau": 0.01, "seed": 9}}
    for src in SOURCES:
        if src in chosen:
            for k, v in layers[src].items():
                want[k] = ({**want[k], **v} if isinstance(v, dict) and k != "env_kwargs"
                           else v)
    return Config.from_dict(want).resolved().to_dict()


def _build(tmp_path: Path, chosen: tuple[str, ...]) -> dict[str, Any]:
    from ovde.cli import build_parser
    from ovde.commands.train import build_config

    args = build_parser().parse_args(["train", *_source_args(tmp_path, chosen)])
    return build_config(args).resolved().to_dict()


@pytest.mark.parametrize("pair", [(a, b) for i, a in enumerate(SOURCES)
                                  for b in SOURCES[i + 1:]], ids="+".join)
def test_every_pair_of_config_sources_composes_key_by_key(tmp_path, pair):
    got = _build(tmp_path, pair)
    assert got == _expected(pair)
    if "config" in pair and "preset" in pair:  # the reproduction
        assert got["total_steps"] == 15_000 and got["hidden_sizes"] == [64, 64]
        assert got["lr"] == 2e-4 and got["env_id"] == "Pendulum-v1" and got["gamma"] == 0.9


def test_a_partial_config_file_changes_only_its_keys(tmp_path, capsys, monkeypatch):
    """The issue's command, run for real: config.yaml records the preset with lr changed."""
    (tmp_path / "lr.yaml").write_text("lr: 0.001\n")
    run_dir = tmp_path / "r"
    _stop_at_first_step(monkeypatch)
    main(["train", "--preset", "quickstart", "--config", str(tmp_path / "lr.yaml"),
          "--run-dir", str(run_dir), "--quiet"])
    rec = load_config_yaml(run_dir / "config.yaml")
    from ovde.presets import load_preset

    preset = Config.from_dict({**Config().to_dict(), "env_id": "ovde/GridChaos-v0",
                               **load_preset("quickstart")})
    assert rec == dataclasses.replace(preset, lr=0.001).resolved()


def _stop_at_first_step(monkeypatch):
    """``ovde train`` stops at its first step (as on SIGTERM, after config.yaml and a
    checkpoint are written), so a test sees the run's config.yaml without training."""
    import ovde.runs

    real = ovde.runs.train
    monkeypatch.setattr(ovde.runs, "train", lambda *a, **k: real(*a, **{**k, "stop_when":
                                                                        lambda: True}))


@settings(max_examples=16, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(chosen=st.sets(st.sampled_from(SOURCES)))
def test_config_yaml_is_the_documented_composition_of_any_sources(tmp_path, monkeypatch, chosen):
    """Random subsets of {preset, config file, --set, flags}: the run's config.yaml equals
    the documented composition."""
    chosen_t = tuple(s for s in SOURCES if s in chosen)
    run_dir = Path(tempfile.mkdtemp(dir=tmp_path)) / "run"
    _stop_at_first_step(monkeypatch)
    small = ["--set", "buffer_size=1000", "--set", "hidden_sizes=[8]"]  # cheap to build
    args = ["train", *_source_args(tmp_path, chosen_t), *small, "--run-dir", str(run_dir),
            "--quiet"]
    assert main(args) == 143  # stopped at the first step, as by SIGTERM
    want = _expected(chosen_t)
    want.update(buffer_size=1000, hidden_sizes=[8])
    assert load_config_yaml(run_dir / "config.yaml").to_dict() == want


# -- 5: floats in exponent form --------------------------------------------------------------------
def _float_fields(cls: type = Config, prefix: str = "") -> list[str]:
    import typing

    out = []
    for name, typ in typing.get_type_hints(cls).items():
        if dataclasses.is_dataclass(typ):
            out += _float_fields(typ, f"{prefix}{name}.")
        elif typ is float or float in typing.get_args(typ):
            out.append(prefix + name)
    return out


def test_every_float_field_takes_exponent_form_from_yaml_and_set(tmp_path):
    fields = _float_fields()
    assert {"lr", "tau", "ovd.explore_step", "rnd.lr", "entropy_coef"} <= set(fields)
    for key in fields:
        cfg = Config().with_overrides([f"{key}=3e-4"])  # --set
        section, _, leaf = key.rpartition(".")
        got = getattr(getattr(cfg, section) if section else cfg, leaf)
        assert got == 3e-4 and type(got) is float, key
        path = tmp_path / "f.yaml"
        text = f"{leaf}: 3E-4\n" if not section else f"{section}:\n  {leaf}: 3E-4\n"
        path.write_text(text)
        loaded = load_config_yaml(path)
        got = getattr(getattr(loaded, section) if section else loaded, leaf)
        assert got == 3e-4, key
    assert Config().with_overrides(["total_steps=1e5"]).total_steps == 100_000  # an int field
    (tmp_path / "s.yaml").write_text("algos: [dsac]\nset: {lr: 3e-4}\n")
    from ovde import sweep

    spec = sweep.spec_with_flags(sweep.load_spec_file(tmp_path / "s.yaml"),
                                 sets=["tau=1e-2"], grid=["ovd.beta=1e0,2e0"])
    assert spec.set == {"lr": 3e-4, "tau": 1e-2} and spec.grid["ovd.beta"] == (1.0, 2.0)


# -- hostile YAML ----------------------------------------------------------------------------------
_BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 10)}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True))


@pytest.mark.parametrize("content,needles", [
    (_BOMB, ["alias bomb"]),
    ("[" * 5000 + "]" * 5000, ["nested more than 64 levels deep"]),
    ("a:\n" + "".join("  " * i + "b:\n" for i in range(1, 80)), ["nested more than 64"]),
    ("? [lr, gamma]\n: 1\n", ["complex key"]),
    ("? {lr: 1}\n: 1\n", ["complex key"]),
    ("&a [*a]\n", ["recursive alias"]),
    ("lr: " + "1" * (2 << 20) + "\n", ["characters, more than"]),
])
def test_hostile_yaml_is_refused_in_one_line_and_bounded(tmp_path, capsys, content, needles):
    """Alias bombs, deep nesting, complex keys, recursive aliases, huge files: one line
    naming the file, quickly, from every reader (config file, spec, --set)."""
    path = tmp_path / "hostile.yaml"
    path.write_text(content)
    t0 = time.monotonic()
    assert main(["train", "--config", str(path), "--run-dir", str(tmp_path / "r")]) == 2
    _one_error_line(capsys.readouterr().err, f"config file {path}", *needles)
    assert main(["sweep", str(tmp_path / "sw"), "--spec", str(path), "--dry-run"]) == 2
    _one_error_line(capsys.readouterr().err, f"--spec {path}", *needles)
    assert time.monotonic() - t0 < 10
    assert not (tmp_path / "r").exists() and not (tmp_path / "sw").exists()


# -- 4: SIGHUP, and a resume command that can be pasted -------------------------------------------
def test_sighup_stops_a_run_like_sigterm_with_a_pasteable_resume_command(tmp_path):
    """Issue 26, case 4, with a real SIGHUP (a closed terminal or ssh session): the run
    writes a checkpoint, prints one line with the resume command (quoted: the path has a
    space, and the printed command must paste) and exits 129; the lock is gone and the
    resume continues from the checkpoint. On d403bc1: no message, no checkpoint, a stale
    lock."""
    import shlex

    run_dir = tmp_path / "my runs" / "run 1"
    args = [a if a != "500" else "100000" for a in RUN]
    proc = subprocess.Popen([sys.executable, "-m", "ovde.cli", "train", "--run-dir",
                             str(run_dir), *args, "--set", "checkpoint_every=1000"],
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        t0 = time.monotonic()
        while not ((run_dir / "metrics.csv").exists()
                   and len((run_dir / "metrics.csv").read_text().splitlines()) >= 3):
            assert proc.poll() is None and time.monotonic() - t0 < 120, proc.communicate()
            time.sleep(0.05)
        assert latest_checkpoint(run_dir / "checkpoints") is None  # the signal's comes next
        proc.send_signal(signal.SIGHUP)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGHUP, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "interrupted by SIGHUP" in err, err
    command = err.split("continue with: ", 1)[1].strip()
    assert shlex.split(command) == ["ovde", "train", "--resume", str(run_dir)]
    found = latest_checkpoint(run_dir / "checkpoints")
    # The signal's checkpoint (there was none before it), at or after the 200 steps of the
    # two epochs seen: exactly 200 when the signal lands before the third epoch's first step
    # (a loaded machine; CI saw it once).
    assert found is not None and found[1]["env_steps"] >= 200
    assert not (run_dir / LOCK_NAME).exists()


# -- ovde table: unfinished runs, symlinked run directories --------------------------------------
def test_table_notes_unfinished_runs_and_follows_symlinked_run_directories(tmp_path, capsys):
    """An unfinished run is named on stderr (and left out with --finished-only), not
    averaged in silently; run directories reached through a symlink are found (on d403bc1:
    "no run directories below it")."""
    runs = tmp_path / "real"
    for seed in (0, 1):
        assert main(["train", *SMALL, "--seed", str(seed), "--run-dir",
                     str(runs / f"s{seed}")]) == 0
    (runs / "s1" / "summary.json").unlink()                  # as if stopped at its end ...
    cfg = (runs / "s1" / "config.yaml").read_text()          # ... of a longer run
    (runs / "s1" / "config.yaml").write_text(cfg.replace("total_steps: 300",
                                                         "total_steps: 1000"))
    study = tmp_path / "study"
    study.mkdir()
    (study / "runs").symlink_to(runs)
    (runs / "loop").symlink_to(study)                         # a cycle is walked once
    capsys.readouterr()
    assert main(["table", str(study), "--out", str(tmp_path / "t1")]) == 0
    err = capsys.readouterr().err
    assert "s1 is unfinished (300 of 1000 env steps): averaged over the epochs it has" in err
    assert "(2 runs)" in err
    assert main(["table", str(study), "--out", str(tmp_path / "t2"), "--finished-only"]) == 0
    err = capsys.readouterr().err
    assert "left out (--finished-only)" in err and "(1 runs)" in err


# -- OSError on the run directory or its lock: one line naming the file, exit 2 -----------------
def _no_lock_holder_proc(lock: Path) -> subprocess.Popen[str]:
    """A process that is not ovde holding an flock on ``lock`` (the file stays empty)."""
    code = ("import fcntl, sys, time; f = open(sys.argv[1], 'w'); "
            "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(lock)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def _fail_for(monkeypatch, fn_owner: Any, name: str, match: str, err: int) -> None:
    """Make ``fn_owner.name(path, ...)`` raise OSError ``err`` for paths containing
    ``match`` (what the kernel raises, below ovde's code)."""
    real = getattr(fn_owner, name)

    def fake(path: Any, *a: Any, **k: Any) -> Any:
        if match in str(path):
            raise OSError(err, os.strerror(err), str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(fn_owner, name, fake)


@pytest.mark.parametrize("case", ["parent is a file", "name too long", "dangling symlink",
                                  "lock is a directory", "lock is a FIFO", "lock held by "
                                  "a process that is not ovde", "read-only file system",
                                  "disk full at the lock", "unreadable checkpoint"])
def test_os_errors_on_the_run_dir_or_its_lock_are_one_line(tmp_path, capsys, monkeypatch,
                                                           reference, case):
    """Issue 26, the OSError class: each is one line naming the file, exit 2, within seconds
    (a FIFO in the lock's place hung ``ovde train`` on d403bc1; the others were tracebacks),
    and nothing already there is changed."""
    run_dir = tmp_path / "run"
    args = ["train", *SMALL, "--run-dir"]
    needles: list[str] = []
    proc = None
    before: dict[str, bytes] = {}
    if case == "parent is a file":
        (tmp_path / "file").write_text("x")
        run_dir = tmp_path / "file" / "run"
        needles = [str(run_dir), "Not a directory"]
    elif case == "name too long":
        run_dir = tmp_path / ("x" * 300)
        needles = ["x" * 300, "File name too long"]
    elif case == "dangling symlink":
        run_dir.symlink_to(tmp_path / "nowhere" / "deeper")
        needles = [str(run_dir)]
    elif case == "lock is a directory":
        (run_dir / LOCK_NAME).mkdir(parents=True)
        needles = [f"{run_dir / LOCK_NAME}: the run's lock file is a directory"]
    elif case == "lock is a FIFO":
        run_dir.mkdir()
        os.mkfifo(run_dir / LOCK_NAME)
        needles = [f"{run_dir / LOCK_NAME}: the run's lock file is not a regular file"]
    elif case.startswith("lock held"):
        run_dir.mkdir()
        proc = _no_lock_holder_proc(run_dir / LOCK_NAME)
        needles = ["is locked by a process that is not ovde"]
    elif case == "read-only file system":
        _fail_for(monkeypatch, os, "mkdir", str(run_dir), errno.EROFS)
        needles = [str(run_dir), "Read-only file system"]
    elif case == "disk full at the lock":
        _fail_for(monkeypatch, os, "open", LOCK_NAME, errno.ENOSPC)
        needles = [str(run_dir / LOCK_NAME), "No space left on device"]
    else:  # unreadable checkpoint
        run_dir = _stopped_copy(tmp_path, reference)
        before = _snapshot(tmp_path)
        real = Path.read_bytes

        def read_bytes(self: Path) -> bytes:
            if self.suffix == ".pt":
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
            return real(self)

        monkeypatch.setattr(Path, "read_bytes", read_bytes)
        args = ["train", "--quiet", "--resume"]
        needles = [".pt", "Permission denied"]
    if case != "unreadable checkpoint":
        before = _snapshot(tmp_path)
    try:
        if case == "lock is a FIFO":  # in a process of its own: d403bc1 blocks on the FIFO
            res = subprocess.run([sys.executable, "-m", "ovde.cli", *args, str(run_dir)],
                                 capture_output=True, text=True, timeout=60)
            code, err = res.returncode, res.stderr
        else:
            code, err = main([*args, str(run_dir)]), capsys.readouterr().err
    finally:
        if proc is not None:
            proc.kill()
            proc.wait(timeout=10)
    assert code == 2, err
    _one_error_line(err, *needles)
    monkeypatch.undo()
    assert _snapshot(tmp_path) == before


# -- table / plot / inspect: a read-only study, oversized requests; an edited config.yaml ------
def _finished_study(tmp_path: Path) -> Path:
    study = tmp_path / "study"
    for seed in (0, 1):
        assert main(["train", *SMALL, "--seed", str(seed), "--run-dir",
                     str(study / f"s{seed}")]) == 0
    return study


def test_read_only_study_and_oversized_requests_are_one_line(tmp_path, capsys, monkeypatch):
    """``ovde table`` / ``plot`` / ``inspect`` on a study that cannot be written: one line
    naming the file and --out (on d403bc1 a traceback); ``inspect --grid`` beyond 1000 and a
    sweep of more than MAX_RUNS runs are refused before anything is allocated."""
    study = _finished_study(tmp_path)
    capsys.readouterr()
    before = _snapshot(study)
    # The default output goes to tables/, figures/ or inspect/<name> in the current folder,
    # never into the study (issue 23); a default folder that cannot be written is one line
    # naming it and --out, and an --out into the read-only study is one line naming the file.
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    for cmd, sub in ((["table"], "tables"), (["plot", "--kind", "curves"], "figures")):
        _fail_for(monkeypatch, os, "mkdir", f"{sub}/{study.name}", errno.EROFS)
        assert main([*cmd, str(study)]) == 2
        _one_error_line(capsys.readouterr().err, f"{sub}/{study.name}",
                        "Read-only file system", "--out DIR")
        _fail_for(monkeypatch, os, "mkdir", str(study / sub), errno.EROFS)
        assert main([*cmd, str(study), "--out", str(study / sub)]) == 2
        _one_error_line(capsys.readouterr().err, str(study / sub), "Read-only file system")
    _fail_for(monkeypatch, os, "mkdir", "inspect/s0", errno.EROFS)
    assert main(["inspect", str(study / "s0"), "--figure", "actions"]) == 2
    _one_error_line(capsys.readouterr().err, "inspect/s0", "--out DIR")
    monkeypatch.undo()
    assert _snapshot(study) == before
    t0 = time.monotonic()
    for grid in ("0", "1001", str(10**12)):
        assert main(["inspect", str(study / "s0"), "--figure", "uncertainty-map",
                     "--grid", grid]) == 2
        _one_error_line(capsys.readouterr().err, f"--grid {grid}: must be in 1..1000")
    axes = [f"--grid=ovd.beta={','.join(str(i) for i in range(100))}"] * 1 + [
        f"--grid=ovd.c={','.join(str(i + 1) for i in range(100))}",
        f"--grid=lr={','.join(str(i + 1) for i in range(100))}"]
    assert main(["sweep", str(tmp_path / "sw"), "--algos", "ovde_g", *axes, "--dry-run"]) == 2
    _one_error_line(capsys.readouterr().err, "the spec has 5000000 runs", "at most 100000")
    assert main(["sweep", str(tmp_path / "sw"), "--algos", "dsac", "--seeds", "0-99999999999",
                 "--dry-run"]) == 2
    _one_error_line(capsys.readouterr().err, "100000000000 seeds; at most 100000")
    assert time.monotonic() - t0 < 30


def test_a_config_yaml_edited_after_the_run_finished_is_not_believed(tmp_path, capsys):
    """summary.json records the SHA-256 of the config.yaml the run finished with; ``ovde
    table`` leaves out a run whose config.yaml changed since, with a note."""
    study = _finished_study(tmp_path)
    cfg = study / "s1" / "config.yaml"
    cfg.write_text(cfg.read_text().replace("gamma: 0.99", "gamma: 0.5"))
    capsys.readouterr()
    assert main(["table", str(study), "--out", str(tmp_path / "t")]) == 0
    err = capsys.readouterr().err
    assert f"{cfg} was changed after the run finished" in err and "(1 runs)" in err


def test_ctrl_c_during_start_up_is_one_line(tmp_path, capsys, monkeypatch):
    """Ctrl-C before the run's own handler is installed (while the env and networks are
    built): one line, exit 130, no traceback (d403bc1 printed 40 lines)."""
    import ovde.trainer

    def interrupted(*_a: Any, **_k: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ovde.trainer.Trainer, "__init__", interrupted)
    assert main(["train", *SMALL, "--run-dir", str(tmp_path / "r")]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ovde: interrupted during start-up"), err
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())
