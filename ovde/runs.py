"""Run directories: create, resume, finish; signals; the final summary (docs/runs.md).

``train(config, run_dir)`` is ``ovde.train``: it builds a ``Trainer`` with the run's callbacks
(metrics.csv, the non-finite guard, TensorBoard, progress, state visits, the user's own, the
checkpointer), runs it to its total steps, and writes summary.json and the figures. What a
checkpoint holds is ``Trainer.state_dict``'s business; how it is written, ``ovde.checkpoint``'s.
"""

from __future__ import annotations

import json
import math
import platform
import shlex
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ovde.callbacks import (
    Callback,
    CallbackList,
    Checkpointer,
    MetricsCSV,
    NonFiniteGuard,
    ProgressReport,
    StateVisits,
    TensorBoard,
    position_spec,
)
from ovde.config import Config, ConfigError, load_config_yaml, write_config_yaml
from ovde.errors import CheckpointError, NonFiniteError, RunError, RunFinished, RunInterrupted
from ovde.fileio import atomic_write
from ovde.progress import Mode as ProgressMode
from ovde.runlock import LOCK_NAME, RunLock, holder, in_use_error
from ovde.scoring import last_fraction_mean, warmup_epochs, window_size

if TYPE_CHECKING:
    from ovde.trainer import Trainer

__all__ = ["NonFiniteError", "RunError", "RunFinished", "RunInterrupted", "RunResult", "train"]

@dataclass
class RunResult:
    """What one training run produced."""

    config: Config
    metrics: list[dict[str, float]]
    """One dict per epoch: the metrics.csv row (``ovde.metrics.fixed_columns()`` first)."""
    run_dir: Path | None = None
    wall_s: float = 0.0
    env_steps: int = 0

    @property
    def final_eval_return(self) -> float:
        return self.metrics[-1]["eval_return_mean"] if self.metrics else math.nan


class _StopFlag:
    """Set by SIGINT/SIGTERM, or ``stop_when()`` true; the loop checks it after every step (a
    safe point). A ``stop_when`` stop counts as SIGTERM."""

    def __init__(self, stop_when: Callable[[], bool] | None = None) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}
        self._stop_when = stop_when

    def __call__(self) -> bool:
        if self.signum is None and self._stop_when is not None and self._stop_when():
            self.signum = signal.SIGTERM
        return self.signum is not None

    def _handle(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        # A second signal is not caught: it stops the process the usual way.
        signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT
                      else signal.SIG_DFL)

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # SIGHUP: a closed terminal
            self._old[sig] = signal.signal(sig, self._handle)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()


def _has_checkpoint(run_dir: Path) -> bool:
    from ovde.checkpoint import latest_checkpoint

    return latest_checkpoint(run_dir / "checkpoints") is not None


def _open_resume(run_dir: Path, config: Config | None) -> tuple[Config, dict[str, Any] | None]:
    """The config and checkpoint state to continue ``run_dir`` with. A run stopped before
    its first checkpoint restarts from step 0 with its own config.yaml (state None)."""
    from ovde.checkpoint import latest_checkpoint, load_checkpoint
    from ovde.trainer import checkpoint_config

    if not run_dir.is_dir():
        raise RunError(f"--resume {run_dir}: no such run directory")
    found = latest_checkpoint(run_dir / "checkpoints")
    if found is None:
        if not (run_dir / "config.yaml").is_file():
            raise RunError(f"--resume {run_dir}: not a run directory (no config.yaml and no "
                           "checkpoint)")
        saved = load_config_yaml(run_dir / "config.yaml").resolved()
        state = None
    else:
        state = load_checkpoint(*found)
        try:
            saved = checkpoint_config(state)
        except (ConfigError, KeyError, TypeError, ValueError) as exc:  # e.g. another version's
            raise CheckpointError(f"{found[0]}: its config does not fit this ovde "
                                  f"{_ovde_version()} (checkpoint written by ovde "
                                  f"{_written_by(state)}): {exc}") from None
    if config is not None and config.resolved() != saved:
        raise RunError(f"--resume {run_dir}: the given config differs from the run's; "
                       "a resumed run keeps its own config")
    if state is not None:
        meta_steps = json.loads(state["meta"])["env_steps"]
        # A damaged summary.json does not count: the resume rewrites it (docs/runs.md).
        if meta_steps >= saved.total_steps and _summary_ok(run_dir / "summary.json"):
            raise RunFinished(f"run {run_dir} is already finished ({meta_steps} of "
                              f"{saved.total_steps} steps, summary.json written); nothing to do")
    return saved, state


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _summary_ok(path: Path) -> bool:
    """``path`` holds a JSON object (a summary.json that is not damaged)."""
    try:
        return isinstance(json.loads(path.read_text()), dict)
    except (OSError, ValueError):
        return False


def _q(path: Path | None) -> str:
    """A path as it must be typed in a shell command (quoted if it has spaces)."""
    return shlex.quote(str(path))


def _ovde_version() -> str:
    from ovde._version import __version__

    return __version__


def _written_by(state: dict[str, Any]) -> str:
    """The ovde version recorded in a checkpoint ("unknown" before versions were recorded)."""
    try:
        return str(json.loads(state["meta"]).get("ovde_version", "unknown"))
    except (KeyError, TypeError, ValueError, AttributeError):
        return "unknown"


def _is_empty_dir(path: Path) -> bool:
    """True for a folder holding nothing but, perhaps, a run lock file."""
    return path.is_dir() and all(p.name == LOCK_NAME for p in path.iterdir())


def _manifest(run_dir: Path) -> dict[str, Any] | None:
    from ovde.checkpoint import latest_checkpoint

    try:
        found = latest_checkpoint(run_dir / "checkpoints")
    except CheckpointError:
        return None
    return found[1] if found is not None else None


def _clear_partial(run_dir: Path) -> None:
    """Remove what a run stopped before its first checkpoint left (metrics, events)."""
    for name in ("metrics.csv", "summary.json"):
        (run_dir / name).unlink(missing_ok=True)
    shutil.rmtree(run_dir / "tb", ignore_errors=True)


def run_callbacks(trainer: Trainer, run_dir: Path | None, *, tensorboard: bool,
                  progress: ProgressMode, user: Iterable[Callback]) -> Checkpointer | None:
    """Install the run's callbacks on ``trainer`` in their order (module docstring);
    returns the Checkpointer (None without a run directory)."""
    cbs: list[Callback] = []
    ckpt = None
    if run_dir is not None:
        cbs += [MetricsCSV(run_dir / "metrics.csv")]
    cbs.append(NonFiniteGuard(run_dir / "checkpoints" if run_dir is not None else None))
    if tensorboard and run_dir is not None:
        cbs.append(TensorBoard(run_dir / "tb"))
    cbs.append(ProgressReport(progress))
    if position_spec(trainer.env) is not None:
        cbs.append(StateVisits(trainer.env, window=trainer.config.visit_window))
    cbs += list(user)
    if run_dir is not None:
        cfg = trainer.config
        ckpt = Checkpointer(run_dir / "checkpoints", cfg.checkpoint_every,
                            cfg.checkpoint_every_s, cfg.keep_checkpoints)
        cbs.append(ckpt)
    for c in cbs:
        trainer.callbacks.append(c)
    return ckpt


def train(config: Config | None = None, run_dir: str | Path | None = None, *,
          resume: bool = False, callbacks: Iterable[Callback] = (), tensorboard: bool = False,
          progress: ProgressMode = "none", handle_signals: bool = False,
          stop_when: Callable[[], bool] | None = None) -> RunResult:
    """Run one experiment to ``config.total_steps``; with ``run_dir``, write a run directory.

    A run directory (docs/runs.md) holds config.yaml, metrics.csv (rewritten every epoch),
    checkpoints/ (every ``config.checkpoint_every`` epochs, every ``checkpoint_every_s``
    seconds, and at the end), tb/ (with ``tensorboard``), and at the end summary.json,
    learning_curve.png and, for envs with a 2-D position (GridChaos), state_visits.npy and
    state_visits.png. Nothing is written before the config, the env and the networks have been
    built without error.

    Args:
        config: the run's config; with ``resume`` it may be None (the run's own is used).
        run_dir: a new (absent or empty) folder, or with ``resume`` an existing run's.
        resume: continue ``run_dir`` from its last checkpoint, exactly; a run stopped before
            its first checkpoint starts again from step 0 with its config.yaml.
        callbacks: the user's ``ovde.callbacks.Callback`` objects, called after the built-in
            ones and before the checkpointer.
        tensorboard: also write TensorBoard events to ``run_dir/tb``.
        progress: "auto", "bar", "log" or "none" (see ``ovde.progress``).
        handle_signals: SIGINT/SIGTERM finish the current step, write a checkpoint and raise
            RunInterrupted (main thread only).
        stop_when: polled after every step; when it returns True the run stops as on SIGTERM
            (a checkpoint, then RunInterrupted). ``ovde sweep``'s workers pass their pool's
            stop event.

    Raises:
        ConfigError, RunError, CheckpointError: before anything is written (a bad setting, a
            run directory in use by another process, a checkpoint that does not fit).
        RunError: a write failed mid-run (disk full, read-only, permissions); the message
            names the file and the last good checkpoint, which is kept.
        RunFinished: ``resume`` of a finished run (nothing is done).
        NonFiniteError: training diverged; the last good checkpoint is kept.
        RunInterrupted: a signal stopped the run (a checkpoint was written first).
    """
    from ovde.trainer import Trainer

    out_dir = Path(run_dir) if run_dir is not None else None
    state = None
    restart = False
    if out_dir is not None and (busy := holder(out_dir)) is not None:
        raise in_use_error(out_dir, busy)  # refused before anything is read or built
    seen = _manifest(out_dir) if resume and out_dir is not None else None
    if resume:
        if out_dir is None:
            raise RunError("resume needs the run directory")
        config, state = _open_resume(out_dir, config)
        restart = state is None
    elif out_dir is not None and out_dir.exists() and not _is_empty_dir(out_dir):
        if out_dir.is_dir() and (out_dir / "config.yaml").is_file() \
                and not _has_checkpoint(out_dir):
            raise RunError(f"--run-dir {out_dir} holds a run stopped before its first "
                           f"checkpoint; restart it with --resume {_q(out_dir)} (from step 0, "
                           "with its config.yaml) or choose a new directory")
        raise RunError(f"--run-dir {out_dir} already exists; continue it with --resume "
                       f"{_q(out_dir)} or choose a new directory")
    if config is None:
        raise ConfigError("a config is needed")
    if not isinstance(config, Config):
        raise ConfigError(f"config must be an ovde.Config; got {type(config).__name__}")
    config.validate()  # every setting and their combinations, before anything is built
    if tensorboard and out_dir is not None:  # fail before building or writing anything
        TensorBoard.writer_class()
    user = CallbackList(callbacks)  # checked before anything is built

    trainer: Trainer | None = None
    stop = _StopFlag(stop_when)
    lock = RunLock(out_dir) if out_dir is not None else None
    writing = False  # from the first write on, a failed write is one line with the remedy
    try:
        if lock is not None:
            _lock_run_dir(lock, lock.run_dir, resume=resume, seen=seen, progress=progress)
        trainer = built = Trainer(config)
        ckpt = run_callbacks(trainer, out_dir, tensorboard=tensorboard, progress=progress,
                             user=user.callbacks)
        if state is not None:  # the trainer's state and, by name, each callback's
            _restore(lambda: built.load_state_dict(state), out_dir, state)
            _warn_other_version(state, out_dir)
        writing = True
        if out_dir is not None:
            if restart:
                _clear_partial(out_dir)
                if progress != "none":
                    print(f"[ovde] {out_dir} has no checkpoint yet: starting it again from "
                          "step 0 with its config.yaml", file=sys.stderr)
            (out_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
            write_config_yaml(out_dir / "config.yaml", trainer.config)
        trainer.callbacks.on_run_start(trainer, out_dir)
        if handle_signals:
            stop.install()
        while not trainer.finished:
            row = trainer.run_epoch(stop=stop)
            # A signal: checkpoint, then stop. Mid-epoch (row None; also after the last step,
            # whose epoch is then finished on resume) or at an epoch's end before the last.
            if row is None or (not trainer.finished and stop()):
                if ckpt is not None:
                    ckpt.save(trainer)
                raise RunInterrupted(stop.signum or signal.SIGINT, trainer.env_steps, out_dir)
        if ckpt is not None and out_dir is not None:
            ckpt.save(trainer)
            atomic_write(out_dir / "summary.json", json.dumps(  # the hash: ovde table checks it
                {**summary(trainer), "config_sha256": file_sha256(out_dir / "config.yaml")},
                indent=2) + "\n")
            from ovde import plots

            cfg = trainer.config
            plots.plot_learning_curve(out_dir / "metrics.csv", out_dir / "learning_curve.png",
                                      title=f"{cfg.algo} on {cfg.env_id}, seed {cfg.seed}")
        trainer.callbacks.on_run_end(trainer)
    except (OSError, CheckpointError) as exc:
        if not writing:
            raise
        raise RunError(_write_failure(exc, out_dir)) from None
    finally:
        stop.restore()
        try:  # every callback is closed, also when the Trainer could not be built
            (trainer.callbacks if trainer is not None else user).close()
        finally:
            if trainer is not None:
                trainer.close()
            if lock is not None:
                lock.release()
    return RunResult(trainer.config, trainer.metrics, out_dir, trainer.wall_s, trainer.env_steps)


def _lock_run_dir(lock: RunLock, out_dir: Path, *, resume: bool, seen: dict[str, Any] | None,
                  progress: ProgressMode) -> None:
    """Take the run directory's lock, then check again what was checked before it was held:
    another process may have written the directory in between."""
    lock.acquire()
    if not resume and not _is_empty_dir(out_dir):
        raise RunError(f"--run-dir {out_dir} already exists (another process started it "
                       f"meanwhile); continue it with --resume {_q(out_dir)} or choose a new "
                       "directory")
    if resume and _manifest(out_dir) != seen:
        raise RunError(f"--resume {out_dir}: another process wrote a checkpoint while this "
                       f"one started; run --resume {_q(out_dir)} again")
    note = lock.stale_message()
    if note is not None and progress != "none":
        print(note, file=sys.stderr)


def _restore(load: Any, out_dir: Path | None, state: dict[str, Any]) -> None:
    """Run ``load()``; a checkpoint whose content does not fit this ovde is one line."""
    try:
        load()
    except (KeyError, ValueError, TypeError, RuntimeError, IndexError) as exc:
        from ovde.checkpoint import latest_checkpoint

        found = latest_checkpoint(out_dir / "checkpoints") if out_dir is not None else None
        name = found[0] if found is not None else "the checkpoint"
        text = " ".join(str(exc).split())[:200]
        raise CheckpointError(f"{name}: cannot be restored by ovde {_ovde_version()} "
                              f"(written by ovde {_written_by(state)}): "
                              f"{type(exc).__name__}: {text}") from None


def _write_failure(exc: BaseException, out_dir: Path | None) -> str:
    """One line for a write that failed mid-run (disk full, read-only, permissions)."""
    if isinstance(exc, OSError):
        what = f"{exc.filename or out_dir}: could not be written ({exc.strerror or exc})"
        found = _manifest(out_dir) if out_dir is not None else None
        kept = (f"; the last good checkpoint {Path(out_dir or '.') / 'checkpoints' / found['file']}"
                " is kept" if found is not None else "; there is no checkpoint yet")
    else:
        what, kept = str(exc), ""
    hint = (f"; once fixed, continue with: ovde train --resume {_q(out_dir)}"
            if out_dir is not None else "")
    return f"{what}{kept}{hint}"


def _warn_other_version(state: dict[str, Any], out_dir: Path | None) -> None:
    """One stderr line when a checkpoint of another ovde version is resumed (same format;
    checkpoints from before versions were recorded say nothing)."""
    if _written_by(state) not in (_ovde_version(), "unknown"):
        print(f"[ovde] warning: {out_dir} was checkpointed by ovde {_written_by(state)} and is "
              f"resumed by ovde {_ovde_version()}: the continuation may differ from an "
              "uninterrupted run", file=sys.stderr)


# -- summary -----------------------------------------------------------------------------------
def source_revision(package_dir: str | Path) -> str | None:
    """The git commit of the checkout that holds ``package_dir``, with ``+dirty`` when a
    file below ``package_dir`` differs from it or is new (untracked and not ignored: a new
    module runs too); None when it is not in a git checkout
    (an installed wheel) or git is missing. A package version says little while the code
    changes between releases; the commit says which code a run ran."""
    import subprocess

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(package_dir), *args], capture_output=True,
                                  text=True, timeout=10, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    head = git("rev-parse", "--verify", "HEAD")
    if head is None:
        return None
    changed = git("status", "--porcelain", "--", ".")
    return head.strip() + ("+dirty" if changed is None or changed.strip() else "")


def versions() -> dict[str, str | None]:
    """Versions of ovde and the libraries that decide its numbers (None when not installed),
    and ``ovde_source``: the commit of the ovde code that ran (:func:`source_revision`)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for pkg in ("ovde", "torch", "gymnasium", "mujoco", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["ovde_source"] = source_revision(Path(__file__).resolve().parent)
    return out


def summary(tr: Trainer) -> dict[str, Any]:
    """The content of ``summary.json`` (docs/runs.md lists each key)."""
    returns = [r["eval_return_mean"] for r in tr.metrics]
    warm = warmup_epochs(tr.config.learning_starts, tr.config.steps_per_epoch)
    frg = next((int(r["epoch"]) for r in tr.metrics
                if not math.isnan(r["reached_goal"]) and r["reached_goal"] > 0), None)

    def clean(x: float) -> float | None:
        return None if math.isnan(x) else x

    return {
        "algo": tr.config.algo, "env_id": tr.config.env_id, "seed": tr.config.seed,
        "epochs": tr.epoch, "env_steps": tr.env_steps,
        "final_eval_return": clean(returns[-1]) if returns else None,
        "last_8pct_eval_return": clean(last_fraction_mean(returns, warmup=warm)),
        "last_8pct_epochs": window_size(len(returns), "last8pct", 100, warm),
        "frg_epoch": frg, "frg_train_epoch": tr.first_train_goal_epoch,
        "wall_s": tr.wall_s, "steps_per_s": tr.env_steps / tr.wall_s if tr.wall_s > 0 else None,
        "versions": versions(),
    }
