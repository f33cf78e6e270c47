"""Sweeps: a grid of ordinary runs, on a local process pool or a Ray cluster (docs/experiments.md).

A *spec* names algorithms, environments, seeds, a preset, fixed settings and a grid of settings;
:func:`expand` turns it into one :class:`RunPlan` per combination, each with a resolved
``Config`` and a readable, deterministic run id (``ovde_g__GridChaos-v0__noise=A__s3``).
:func:`run_sweep` writes every run as an ordinary run directory (the files of ``ovde train``,
docs/runs.md) at ``SWEEP_DIR/runs/<run_id>`` and keeps an index, ``SWEEP_DIR/sweep.json``,
that only the parent process writes and always replaces atomically.

Every run's body is :func:`run_task`: finished (``summary.json``) -> nothing to do; a
checkpoint -> resume it; otherwise clear the directory (holding its run lock) and start
fresh. Rerunning a sweep, a retried Ray task and a run killed before its first checkpoint all
go through it.

Who writes: the sweep's parent holds ``SWEEP_DIR/.lock`` (``ovde.runlock.RunLock``) for as
long as it runs, so a second ``ovde sweep`` on the same directory is refused in one line
naming the holder; each run directory's own lock decides who writes that run, and a run
directory is cleared only by a process that holds its lock. A pool worker whose parent died
(SIGKILL, out of memory) notices within a second, stops its run with a checkpoint and exits.

Backends: ``local`` (``concurrent.futures.ProcessPoolExecutor`` with the spawn context) and
``ray`` (each run a Ray task with its CPUs and GPUs; Ray schedules and retries; ray is imported
only then).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import math
import multiprocessing
import os
import re
import shutil
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

# The training entry point and what it needs, imported in this one place only.
from ovde import Config, ConfigError
from ovde import train as train_run
from ovde.checkpoint import latest_checkpoint
from ovde.config import load_yaml, merge_settings, read_yaml_file
from ovde.presets import load_preset
from ovde.runlock import LOCK_NAME, RunLock

FORMAT = "ovde-sweep/1"
"""Written into every ``sweep.json``; a directory whose index has another value is refused."""
INDEX = "sweep.json"
RUNS = "runs"
ERRORS = "errors"
"""``SWEEP_DIR/errors/<run_id>.txt``: the full traceback of a failed run (the index keeps one
line)."""

DEFAULT_SEEDS = (0, 1, 2, 3, 4)
"""Five seeds, as in the paper ("5 trails with different seeds", Appendix E.5)."""
DEFAULT_ENV = "ovde/GridChaos-v0"
"""The env of a flag-built sweep without ``--envs`` (the ``ovde train`` default)."""
DEFAULT_TORCH_THREADS = 1
"""Sweep runs use one torch thread unless the spec sets ``torch_threads``: two 1-thread runs
side by side beat the same two runs one after another at two threads on this machine
(benchmarks/results/sweep_throughput.json; docs/experiments.md)."""
SPEC_KEYS = ("description", "preset", "algos", "envs", "seeds", "grid", "set", "budget")
"""The keys a spec (YAML file or suite) may have."""
STATUSES = ("pending", "running", "done", "failed")
MAX_RUNS = 100_000
"""The most runs one sweep may have (a grid typed wrong can ask for 10**12)."""

KILL_ENV = "OVDE_SWEEP_TEST_KILL_DIR"
"""Test hook: when set to a folder, a run whose epoch ``E`` just ended (metrics.csv written,
that epoch's checkpoint not yet) and for which the file ``<folder>/<run_id>@<E>`` exists
deletes that file and SIGKILLs its own process. Deleting first makes each kill happen once,
so a retried or rerun task goes on. Unset: no effect and no cost."""


# -- the spec ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnvEntry:
    """One environment of a spec: its id, the label used in run ids, and its own settings."""

    env_id: str
    name: str
    set: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepSpec:
    """A normalised sweep spec (see :func:`spec_from_dict` for the YAML form)."""

    algos: tuple[str, ...]
    envs: tuple[EnvEntry, ...]
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    preset: str | None = None
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    set: dict[str, Any] = field(default_factory=dict)
    budget: int | None = None
    """Overrides every run's ``total_steps`` (a reduced version of a study)."""
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The JSON form kept in ``sweep.json``; two specs are the same sweep iff their
        dicts, without ``description``, are equal."""
        return {
            "description": self.description, "preset": self.preset, "algos": list(self.algos),
            "envs": [{"env_id": e.env_id, "name": e.name, "set": dict(e.set)}
                     for e in self.envs],
            "seeds": list(self.seeds), "grid": {k: list(v) for k, v in self.grid.items()},
            "set": dict(self.set), "budget": self.budget,
        }


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    """``{"ovd": {"beta": 1}}`` -> ``{"ovd.beta": 1}`` (an empty mapping stays as it is)."""
    if isinstance(value, dict) and value:
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _settings(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}={value!r}: expected a mapping of setting: value")
    out: dict[str, Any] = {}
    _flatten("", value, out)
    return out


def parse_seeds(text: Any) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,5"``, ``3``, ``[0, 2]`` as written."""
    bad = ConfigError(f"seeds={text!r}: expected a range like 0-4, a list like 0,2,5 or "
                      "one seed, each an integer >= 0")
    if isinstance(text, bool):
        raise bad
    if isinstance(text, int):
        items: list[Any] = [text]
    elif isinstance(text, (list, tuple)):
        items = list(text)
    elif isinstance(text, str):
        m = re.fullmatch(r"\s*(\d+)\s*-\s*(\d+)\s*", text)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise bad
            if hi - lo + 1 > MAX_RUNS:  # before the range is built
                raise ConfigError(f"seeds={text!r}: {hi - lo + 1} seeds; at most {MAX_RUNS}")
            return tuple(range(lo, hi + 1))
        parts = [p.strip() for p in text.split(",")]
        if not all(re.fullmatch(r"\d+", p) for p in parts):
            raise bad
        items = [int(p) for p in parts]
    else:
        raise bad
    if not items or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                            for s in items):
        raise bad
    if len(set(items)) != len(items):
        raise ConfigError(f"seeds={text!r}: a seed appears twice")
    return tuple(items)


def _str_list(where: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, (list, tuple)) or not value or not all(
            isinstance(v, str) and v for v in value):
        raise ConfigError(f"{where}={value!r}: expected a non-empty list of names")
    if len(set(value)) != len(value):
        raise ConfigError(f"{where}={value!r}: a name appears twice")
    return tuple(value)


def _short_env(env_id: str) -> str:
    """``ovde/GridChaos-v0`` -> ``GridChaos-v0``; other namespaces keep theirs, '/' -> '-'."""
    return env_id.removeprefix("ovde/").replace("/", "-")


def _env_entries(value: Any) -> tuple[EnvEntry, ...]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"envs={value!r}: expected a non-empty list of env ids or "
                          "{env_id, name, set} mappings")
    out = []
    for item in value:
        if isinstance(item, str):
            out.append(EnvEntry(item, _short_env(item)))
            continue
        if not isinstance(item, dict) or not isinstance(item.get("env_id"), str):
            raise ConfigError(f"envs entry {item!r}: expected an env id or a mapping with "
                              "env_id (and optionally name, set)")
        unknown = set(item) - {"env_id", "name", "set"}
        if unknown:
            raise ConfigError(f"envs entry {item!r}: unknown key {sorted(unknown)[0]!r}; "
                              "allowed: env_id, name, set")
        name = item.get("name", _short_env(item["env_id"]))
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9._+-]+", name):
            raise ConfigError(f"envs entry name={name!r}: use letters, digits and . _ + -")
        out.append(EnvEntry(item["env_id"], name, _settings(f"envs[{name}].set",
                                                            item.get("set"))))
    names = [e.name for e in out]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"envs: the name {dup!r} appears twice; give each entry its own "
                          "name (envs: - {env_id: ..., name: ..., set: {...}})")
    return tuple(out)


def spec_from_dict(data: Any, where: str = "spec") -> SweepSpec:
    """A spec from its YAML form; ConfigError naming the key for anything malformed.

    Keys: ``algos`` (list or comma string; required), ``envs`` (env ids, or mappings
    ``{env_id, name, set}`` for per-env settings; default ovde/GridChaos-v0), ``seeds``
    (``0-4``, ``0,2,5`` or a list; default 0-4), ``preset``, ``grid`` (setting -> list of
    values, all combinations), ``set`` (setting -> value, nested mappings allowed), ``budget``
    (total_steps of every run), ``description``.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with keys {', '.join(SPEC_KEYS)}; got "
                          f"{type(data).__name__}")
    unknown = [k for k in data if k not in SPEC_KEYS]
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(SPEC_KEYS)}")
    if "algos" not in data:
        raise ConfigError(f"{where}: 'algos' is required (e.g. algos: [dsac, ovde_g])")
    grid_raw = data.get("grid") or {}
    if not isinstance(grid_raw, dict):
        raise ConfigError(f"{where} grid={grid_raw!r}: expected a mapping of setting: [values]")
    grid: dict[str, tuple[Any, ...]] = {}
    for k, v in grid_raw.items():
        if not isinstance(v, (list, tuple)) or not v:
            raise ConfigError(f"grid {k}={v!r}: expected a non-empty list of values")
        grid[str(k)] = tuple(v)
    budget = data.get("budget")
    if budget is not None and (isinstance(budget, bool) or not isinstance(budget, int)
                               or budget <= 0):
        raise ConfigError(f"budget={budget!r}: must be an integer > 0 (total env steps per run)")
    preset = data.get("preset")
    if preset is not None and not isinstance(preset, str):
        raise ConfigError(f"preset={preset!r}: expected a preset name")
    desc = data.get("description") or ""
    return SweepSpec(
        algos=_str_list("algos", data["algos"]),
        envs=_env_entries(data.get("envs", [DEFAULT_ENV])),
        seeds=parse_seeds(data.get("seeds", list(DEFAULT_SEEDS))),
        preset=preset, grid=grid, set=_settings("set", data.get("set")), budget=budget,
        description=str(desc))


def _grid_flag(item: str) -> tuple[str, list[Any]]:
    """``key=v1,v2`` (or ``key=[[64,64],[128,128]]``, a YAML list) -> (key, values)."""
    if "=" not in item:
        raise ConfigError(f"--grid {item!r}: expected key=v1,v2,...")
    key, raw = (s.strip() for s in item.split("=", 1))
    try:
        if raw.startswith("["):
            values = load_yaml(raw, f"--grid {item!r}")
        else:
            values = [load_yaml(v, f"--grid {item!r}") for v in raw.split(",")]
    except ConfigError:
        raise ConfigError(f"--grid {item!r}: values are not valid YAML") from None
    if not key or not isinstance(values, list) or not values or any(
            v is None for v in values):
        raise ConfigError(f"--grid {item!r}: expected key=v1,v2,... with non-empty values")
    return key, values


def _set_flag(item: str) -> tuple[str, Any]:
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected key=value")
    key, raw = (s.strip() for s in item.split("=", 1))
    try:
        value = load_yaml(raw, f"--set {item!r}")
    except ConfigError:
        value = raw
    if not key:
        raise ConfigError(f"--set {item!r}: expected key=value")
    return key, value


def spec_with_flags(base: dict[str, Any] | None = None, *, algos: str | None = None,
                    envs: str | None = None, seeds: str | None = None,
                    preset: str | None = None, grid: Iterable[str] = (),
                    sets: Iterable[str] = (), budget: int | None = None,
                    device: str | None = None) -> SweepSpec:
    """``base`` (a suite's or spec file's mapping, or None) with the command-line flags over
    it: ``algos``/``envs``/``seeds``/``preset``/``budget`` replace, each ``--grid key=...``
    adds or replaces that key's values, each ``--set key=value`` (and ``device``) is added to
    ``set``. Without a base, ``algos`` is required."""
    data = dict(base or {})
    if base is None and algos is None:
        raise ConfigError("--algos is required without --suite or --spec (e.g. --algos "
                          "dsac,ovde_g)")
    for key, value in (("algos", algos), ("envs", envs), ("seeds", seeds),
                       ("preset", preset), ("budget", budget)):
        if value is not None:
            data[key] = value
    grid_items = [_grid_flag(g) for g in grid]
    if grid_items:
        raw_grid = data.get("grid") or {}
        if not isinstance(raw_grid, dict):
            raise ConfigError(f"grid={raw_grid!r}: expected a mapping of setting: [values]")
        data["grid"] = {**raw_grid, **dict(grid_items)}
    set_items = [_set_flag(s) for s in sets]
    if device is not None:
        set_items.append(("device", device))
    if set_items:
        data["set"] = {**_settings("set", data.get("set")), **dict(set_items)}
    return spec_from_dict(data)


def load_spec_file(path: str | Path) -> dict[str, Any]:
    """The YAML mapping of a spec file; ConfigError if unreadable or not YAML."""
    p = Path(path)
    data = read_yaml_file(p, f"--spec {p}")
    if not isinstance(data, dict):
        raise ConfigError(f"--spec {p}: expected a mapping with keys {', '.join(SPEC_KEYS)}")
    return data


def _suites_dir() -> Any:
    return resources.files("ovde").joinpath("suites")


def suite_names() -> list[str]:
    """The shipped suites (``ovde/suites/*.yaml``), sorted."""
    return sorted(p.name[:-5] for p in _suites_dir().iterdir()
                  if p.name.endswith(".yaml"))


def load_suite(name: str) -> dict[str, Any]:
    """A shipped suite's YAML mapping; ConfigError naming the known suites otherwise."""
    if name not in suite_names():
        raise ConfigError(f"--suite {name!r}: unknown suite; choose one of "
                          f"{', '.join(suite_names())}")
    return load_yaml(_suites_dir().joinpath(f"{name}.yaml").read_text(), f"suite {name}")


def describe_suite(name: str) -> str:
    """The first line of a suite's ``description``."""
    return str(load_suite(name).get("description", "")).strip().splitlines()[0]


# -- expansion -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunPlan:
    """One run of a sweep: its id, its resolved config and what distinguishes it."""

    run_id: str
    config: Config
    algo: str
    env: str
    """The env entry's name (the run id's env part)."""
    seed: int
    grid: dict[str, Any]
    """The grid values of this run, by setting."""


def _id_value(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "-".join(_id_value(x) for x in v)
    if isinstance(v, bool):
        return str(v).lower()
    text = repr(v) if isinstance(v, float) else str(v)
    return re.sub(r"[^A-Za-z0-9._+-]", "-", text)


def _id_keys(keys: Iterable[str]) -> dict[str, str]:
    """Each grid key's label in run ids: its last component, or the whole key where two
    grid keys share the last component."""
    keys = list(keys)
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


def expand(spec: SweepSpec) -> list[RunPlan]:
    """Every run of ``spec``, validated, in submission order (seed, env, grid, algo).

    Settings are applied in this order, each over the one before: the Config defaults, the
    preset, ``torch_threads=1`` (DEFAULT_TORCH_THREADS), the env id, the spec's ``set``, the
    env entry's ``set``, the grid values, the algorithm and the seed, and ``budget`` as
    ``total_steps``. Raises ConfigError for an unknown preset, algorithm, env or setting, a
    bad value, a budget without updates, or two runs with one id.
    """
    n = len(spec.seeds) * len(spec.envs) * len(spec.algos) * math.prod(
        len(v) for v in spec.grid.values())
    if n > MAX_RUNS:  # before any list of them is built
        raise ConfigError(f"the spec has {n} runs ({len(spec.algos)} algos x {len(spec.envs)} "
                          f"envs x {len(spec.seeds)} seeds x the grid's "
                          f"{' x '.join(str(len(v)) for v in spec.grid.values()) or '1'}); "
                          f"at most {MAX_RUNS} in one sweep")
    for algo in spec.algos:  # every name first, before any run's other settings
        Config(algo=algo).validate()
    base = Config().to_dict()
    if spec.preset is not None:
        base = merge_settings(base, load_preset(spec.preset))
    base_cfg = Config.from_dict(base)
    labels = _id_keys(spec.grid)
    combos = list(itertools.product(*spec.grid.values())) if spec.grid else [()]
    plans: list[RunPlan] = []
    seen: set[str] = set()
    made_envs: set[str] = set()
    for seed, env, combo, algo in itertools.product(spec.seeds, spec.envs, combos, spec.algos):
        grid = dict(zip(spec.grid, combo, strict=True))
        over: dict[str, Any] = {"torch_threads": DEFAULT_TORCH_THREADS, "env_id": env.env_id}
        over.update(spec.set)
        over.update(env.set)
        over.update(grid)
        over.update(algo=algo, seed=seed)
        if spec.budget is not None:
            over["total_steps"] = spec.budget
        cfg = base_cfg.with_overrides(over).validate()
        parts = [algo, env.name] + [f"{labels[k]}={_id_value(v)}" for k, v in grid.items()]
        run_id = "__".join(parts + [f"s{seed}"])
        if run_id in seen:
            raise ConfigError(f"run id {run_id!r} appears twice: two grid values look the "
                              "same in a run id; make them distinct")
        seen.add(run_id)
        if spec.budget is not None and spec.budget <= cfg.learning_starts:
            raise ConfigError(f"budget={spec.budget}: must be > learning_starts "
                              f"({cfg.learning_starts}) of run {run_id}, or it never updates")
        key = json.dumps([cfg.env_id, cfg.env_kwargs], sort_keys=True, default=str)
        if key not in made_envs:
            _check_env(cfg.env_id, cfg.env_kwargs)
            made_envs.add(key)
        plans.append(RunPlan(run_id, cfg, algo, env.name, seed, grid))
    return plans


def _check_env(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """Build the env once (and close it): ConfigError for an unknown id or bad env_kwargs."""
    import gymnasium as gym

    try:
        env = gym.make(env_id, **env_kwargs)
    except gym.error.Error as exc:
        raise ConfigError(f"env_id={env_id!r}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"env_id={env_id!r} with env_kwargs={env_kwargs!r}: {exc}") from None
    except ImportError as exc:
        raise ConfigError(f"env_id={env_id!r}: {exc} (MuJoCo tasks need: pip install "
                          "'ovde[mujoco]')") from None
    env.close()


# -- the index -----------------------------------------------------------------------------------
def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def write_index(path: Path, index: dict[str, Any]) -> None:
    """Replace ``sweep.json`` atomically: a reader sees the old or the new file, never half."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("w") as fh:
        json.dump(index, fh, indent=1, default=str)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_index(sweep_dir: str | Path) -> dict[str, Any]:
    """The parsed ``SWEEP_DIR/sweep.json`` (ConfigError if missing or not a sweep index)."""
    path = Path(sweep_dir) / INDEX
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror}") from None
    except ValueError as exc:
        raise ConfigError(f"{path}: not a valid sweep index ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{path}: not an ovde sweep index (expected format {FORMAT!r})")
    return data


def _comparable(spec: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in spec.items() if k != "description"}


def check_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> dict[str, Any] | None:
    """The existing index of ``sweep_dir`` if it was made by ``spec``, None for a new or
    empty directory; ConfigError (nothing touched) for any other directory."""
    if sweep_dir.exists() and not sweep_dir.is_dir():
        raise ConfigError(f"sweep dir {sweep_dir}: exists and is not a directory")
    if not sweep_dir.exists() or all(p.name == LOCK_NAME for p in sweep_dir.iterdir()):
        return None
    if not (sweep_dir / INDEX).exists():
        raise ConfigError(f"sweep dir {sweep_dir}: exists, is not empty and has no {INDEX}; "
                          "if it is this spec's sweep, rebuild the index with the same command "
                          "and --repair; otherwise choose a new directory")
    old = read_index(sweep_dir)
    new = json.loads(json.dumps(spec.to_dict(), default=str))
    before = _comparable(old.get("spec") or {})
    after = _comparable(new)
    if before != after:
        diff = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        raise ConfigError(f"sweep dir {sweep_dir} was created by a different spec (differs "
                          f"in: {', '.join(diff)}); rerun it with its own spec (kept in "
                          f"{INDEX}) or choose a new directory")
    return old


# -- the run body (in the worker) ----------------------------------------------------------------
def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _kill_hook(run_id: str) -> list[Any]:
    """The tests' fault injection: with ``OVDE_SWEEP_TEST_KILL_DIR`` set, a callback that
    SIGKILLs the worker at the end of epoch E when a marker file ``<run_id>@E`` exists there
    (it is removed first, so the rerun goes on)."""
    folder = os.environ.get(KILL_ENV)
    if not folder:
        return []
    from ovde.callbacks import Callback

    class KillAtEpoch(Callback):
        def on_epoch_end(self, trainer: Any, row: dict[str, float]) -> None:
            marker = Path(str(folder)) / f"{run_id}@{int(row['epoch'])}"
            try:
                marker.unlink()
            except FileNotFoundError:
                return
            os.kill(os.getpid(), signal.SIGKILL)

    return [KillAtEpoch()]


def _finished(run_dir: Path) -> dict[str, Any] | None:
    """The run's summary.json, or None when it has none or it is damaged (not a JSON
    object): then the run is resumed, which rewrites it."""
    try:
        data = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _clear_run_dir(run_dir: Path) -> None:
    """Empty a run directory that has no checkpoint, holding its lock: RunError (nothing
    deleted) when another process holds it. The directory itself and the lock file stay;
    ``train`` takes the lock again and checks that the directory is still empty."""
    with RunLock(run_dir):
        for entry in run_dir.iterdir():
            if entry.name == LOCK_NAME:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()


def run_task(task: dict[str, Any], handle_signals: bool = False,
             stop_when: Callable[[], bool] | None = None) -> dict[str, Any]:
    """One run, as a worker executes it: finished -> nothing; a checkpoint -> resume it;
    otherwise clear the run directory and start fresh. Never raises for a failed run: the
    result says ``status`` "done" or "failed" with a one-line ``error`` and the traceback.

    ``task``: ``run_id``, ``run_dir`` (absolute), ``config`` (``Config.to_dict()``).
    ``handle_signals``: SIGINT/SIGTERM finish the current step, write a checkpoint and end the
    run as failed with ``RunInterrupted`` (the local pool's workers; Ray cancels its tasks).
    ``stop_when``: polled after every step; True stops the run as SIGTERM does.
    """
    run_dir = Path(task["run_dir"])
    out: dict[str, Any] = {"run_id": task["run_id"], "host": socket.gethostname(),
                           "pid": os.getpid(), "start": _now(), "resumed_from": None}
    t0 = time.perf_counter()
    try:
        summary = _finished(run_dir)
        if summary is None:
            config = Config.from_dict(task["config"])
            found = latest_checkpoint(run_dir / "checkpoints") if run_dir.is_dir() else None
            if found is not None:
                out["resumed_from"] = int(found[1]["env_steps"])
            elif run_dir.exists():  # killed before its first checkpoint: start again
                _clear_run_dir(run_dir)
            train_run(config, run_dir, resume=found is not None,
                      callbacks=_kill_hook(task["run_id"]), progress="none",
                      handle_signals=handle_signals, stop_when=stop_when)
            summary = _finished(run_dir) or {}
        out.update(status="done", final_eval_return=summary.get("final_eval_return"),
                   wall_s=summary.get("wall_s"), env_steps=summary.get("env_steps"),
                   error=None)
    except Exception as exc:  # noqa: BLE001 - a failed run is reported, the sweep goes on
        out.update(status="failed", error=_one_line(exc), traceback=traceback.format_exc())
    out["end"] = _now()
    out["task_s"] = time.perf_counter() - t0
    return out


_STOP: Any = None
"""In a local pool's worker: the pool's stop event (``multiprocessing.Event``), set by the
parent when the sweep is interrupted."""
_ORPHANED = threading.Event()
"""In a local pool's worker: set when the sweep's parent process has died."""
_BUSY = threading.Event()
"""In a local pool's worker: set while it runs a task."""
PARENT_POLL_S = 0.5
"""How often a pool worker checks that the sweep's parent is alive."""


def _watch_parent(parent: int) -> None:
    """A pool worker's daemon thread: once the parent is gone (the worker was re-parented),
    an idle worker exits at once (it would otherwise wait on the pool's pipe for good: every
    worker holds its write end, so it never sees end-of-file), and a busy one stops its run at
    the next step with a checkpoint (``_run_task_local``), then exits. Polling the parent pid
    works on every POSIX system and, unlike ``prctl(PR_SET_PDEATHSIG)``, is not fooled by the
    death of the parent's thread that started the worker."""
    if os.getppid() != parent:  # started by another process than the pool's owner: watch it
        parent = os.getppid()
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    _ORPHANED.set()
    if not _BUSY.is_set():
        os._exit(1)


def _local_worker_init(stop: Any, parent: int | None = None) -> None:
    """A pool worker ignores SIGINT and SIGTERM while it waits for a task; during a task the
    run's own handlers (``handle_signals``) take them. So Ctrl-C on a terminal (which reaches
    every process of the group) stops each run at its next step with a checkpoint instead of
    killing idle workers, and the parent's forwarded SIGTERM does the same. ``stop`` is the
    pool's stop event (see ``_run_task_local``)."""
    global _STOP
    _STOP = stop
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    if parent is not None:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                         name="ovde-parent-watch").start()


def _run_task_local(task: dict[str, Any]) -> dict[str, Any]:
    """A task of the local pool: none once the sweep is interrupted (a task the pool had
    already queued when the parent stopped it), else :func:`run_task` with signal handling
    and the stop event polled after every step (a run still being built, signals ignored,
    when the parent's SIGTERM came stops at its first step)."""
    if _STOP is not None and _STOP.is_set():
        return {"run_id": task["run_id"], "status": "failed", "end": _now(),
                "error": "interrupted before it started; rerun the same command to resume"}
    stop = _STOP

    def stop_when() -> bool:
        return _ORPHANED.is_set() or (stop is not None and stop.is_set())

    _BUSY.set()
    try:
        if _ORPHANED.is_set():
            os._exit(1)
        return run_task(task, handle_signals=True, stop_when=stop_when)
    finally:
        _BUSY.clear()
        if _ORPHANED.is_set():  # nobody to report to: the run has its checkpoint
            os._exit(1)


class SweepInterrupted(KeyboardInterrupt):
    """SIGINT (Ctrl-C) or SIGTERM stopped the sweep; ``signum`` says which (the exit status is
    128 + signum). On the local pool the runs in flight wrote a checkpoint first."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _SignalsToInterrupt:
    """In the sweep's parent (main thread only): SIGTERM, SIGINT and SIGHUP (a closed terminal
    or ssh session) raise SweepInterrupted, so ``kill <pid>`` stops a sweep as Ctrl-C does;
    the previous handlers come back on exit."""

    def __enter__(self) -> _SignalsToInterrupt:
        self._old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                self._old[sig] = signal.signal(sig, self._raise)
        return self

    @staticmethod
    def _raise(signum: int, _frame: Any) -> None:
        raise SweepInterrupted(signum)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


# -- running a sweep -----------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    sweep_dir: Path
    index: dict[str, Any]
    skipped: list[str]
    """Runs already finished before this call."""

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.index["counts"])

    @property
    def ok(self) -> bool:
        return self.counts["done"] == len(self.index["runs"])


def default_workers(threads_per_run: int = 1) -> int:
    """Usable CPU cores // torch threads per run, at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, threads_per_run))


class _Reporter:
    """The progress bar (stderr, tqdm; a plain line per finished run when stderr is not a
    terminal) and one stdout line per finished run."""

    def __init__(self, total: int, initial: int, quiet: bool) -> None:
        self.quiet = quiet
        self.total, self.initial, self.t0 = total, initial, time.monotonic()
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr,
                            dynamic_ncols=True, desc="sweep")

    def status(self, counts: dict[str, int]) -> str:
        return (f"{counts['done']} done, {counts['running']} running, "
                f"{counts['failed']} failed, {counts['pending']} pending")

    def update(self, counts: dict[str, int]) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(self.status(counts), refresh=False)
            self.bar.n = counts["done"] + counts["failed"]
            self.bar.refresh()

    def finished(self, line: str, counts: dict[str, int]) -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
            self.update(counts)
            return
        print(line, flush=True)
        n = counts["done"] + counts["failed"]
        new = n - self.initial
        eta = "?"
        if new > 0:
            left = (time.monotonic() - self.t0) / new * (self.total - n)
            eta = f"{int(left) // 3600}:{int(left) % 3600 // 60:02d}:{int(left) % 60:02d}"
        print(f"[ovde sweep] {n}/{self.total} | {self.status(counts)} | ETA {eta}",
              file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _result_line(r: dict[str, Any]) -> str:
    if r["status"] == "done":
        ret = r.get("final_eval_return")
        ret_s = f"{ret:.2f}" if isinstance(ret, (int, float)) else "n/a"
        wall = r.get("wall_s")
        wall_s = f"{wall:.1f} s" if isinstance(wall, (int, float)) else "n/a"
        return f"done    {r['run_id']}  final eval return {ret_s}  wall {wall_s}"
    return f"failed  {r['run_id']}  {r.get('error')}"


class _Sweep:
    """The parent's bookkeeping: the index, the counts, the reporter."""

    def __init__(self, sweep_dir: Path, spec: SweepSpec, plans: list[RunPlan],
                 old: dict[str, Any] | None, backend: str, quiet: bool,
                 source: str | None) -> None:
        self.dir = sweep_dir
        self.plans = {p.run_id: p for p in plans}
        self.t_start = time.time()
        old_runs = (old or {}).get("runs", {})
        runs: dict[str, dict[str, Any]] = {}
        self.skipped: list[str] = []
        for p in plans:
            prev = old_runs.get(p.run_id, {})
            entry = {"algo": p.algo, "env": p.env, "env_id": p.config.env_id, "seed": p.seed,
                     "grid": p.grid, "status": "pending", "host": None, "start": None,
                     "end": None, "wall_s": None, "final_eval_return": None, "error": None,
                     "attempts": int(prev.get("attempts", 0)), "resumed_from": None}
            summary = _finished(self.run_dir(p.run_id))
            if summary is not None:
                entry.update({k: prev[k] for k in ("host", "start", "end", "resumed_from")
                              if k in prev})
                entry.update(status="done", wall_s=summary.get("wall_s"),
                             final_eval_return=summary.get("final_eval_return"))
                self.skipped.append(p.run_id)
            runs[p.run_id] = entry
        self.index: dict[str, Any] = {
            "format": FORMAT, "spec": json.loads(json.dumps(spec.to_dict(), default=str)),
            "source": source if old is None else old.get("source", source),
            "created": (old or {}).get("created", _now()), "updated": _now(),
            "host": socket.gethostname(), "pid": os.getpid(), "backend": backend,
            "counts": {}, "runs": runs,
        }
        self._count()
        self.reporter = _Reporter(len(runs), len(self.skipped), quiet)
        self._last_write = 0.0

    def run_dir(self, run_id: str) -> Path:
        return self.dir / RUNS / run_id

    def _count(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for r in self.index["runs"].values():
            counts[r["status"]] += 1
        self.index["counts"] = counts
        return counts

    def write(self, force: bool = True) -> None:
        now = time.monotonic()
        if not force and now - self._last_write < 2.0:
            return
        self.index["updated"] = _now()
        self._count()
        write_index(self.dir / INDEX, self.index)
        self._last_write = now

    def todo(self) -> list[dict[str, Any]]:
        """The tasks of every run not finished, marked submitted (attempts + 1)."""
        tasks = []
        for run_id, r in self.index["runs"].items():
            if r["status"] == "done":
                continue
            r.update(status="pending", error=None, end=None)
            r["attempts"] += 1
            tasks.append({"run_id": run_id, "run_dir": str(self.run_dir(run_id)),
                          "config": self.plans[run_id].config.to_dict()})
        return tasks

    def poll_running(self, unfinished: Iterable[str]) -> None:
        """Mark as running every submitted run whose directory shows this sweep's work
        (config.yaml written since the sweep started: ``ovde train`` writes it when the run
        starts or resumes)."""
        changed = False
        for run_id in unfinished:
            r = self.index["runs"][run_id]
            if r["status"] != "pending":
                continue
            try:
                mtime = (self.run_dir(run_id) / "config.yaml").stat().st_mtime
            except OSError:
                continue
            if mtime >= self.t_start - 1.0:
                r.update(status="running", start=_now())
                changed = True
        if changed:
            self.reporter.update(self._count())
            self.write(force=False)

    def finish(self, result: dict[str, Any]) -> None:
        r = self.index["runs"][result["run_id"]]
        for k in ("status", "host", "start", "end", "wall_s", "final_eval_return", "error"):
            if k in result:
                r[k] = result[k]
        if "resumed_from" in result:
            r["resumed_from"] = result["resumed_from"]
        if result["status"] == "failed" and result.get("traceback"):
            err_dir = self.dir / ERRORS
            err_dir.mkdir(exist_ok=True)
            (err_dir / f"{result['run_id']}.txt").write_text(result["traceback"])
        self.write()
        self.reporter.finished(_result_line(result),
                               self.index["counts"])

    def fail(self, run_id: str, error: str) -> None:
        self.finish({"run_id": run_id, "status": "failed", "error": error, "end": _now()})

    def close(self) -> SweepResult:
        self.reporter.close()
        self.write()
        return SweepResult(self.dir, self.index, self.skipped)


def prepare(sweep_dir: str | Path, spec: SweepSpec) -> tuple[Path, list[RunPlan],
                                                              dict[str, Any] | None]:
    """Validate everything and write nothing: (absolute sweep dir, runs, existing index)."""
    path = Path(sweep_dir).expanduser().resolve()
    plans = expand(spec)
    old = check_sweep_dir(path, spec)
    return path, plans, old


def run_sweep(sweep_dir: str | Path, spec: SweepSpec, *, backend: str = "local",
              workers: int | None = None, address: str | None = None,
              max_retries: int = 3, gpus_per_run: float = 1.0, quiet: bool = False,
              source: str | None = None) -> SweepResult:
    """Run every unfinished run of ``spec`` under ``sweep_dir``; see the module docstring.

    Args:
        backend: "local" (a process pool of ``workers`` processes, default: cores // the
            runs' torch threads) or "ray" (Ray tasks on the cluster at ``address``; None
            starts a local Ray instance unless one is already initialised).
        max_retries: Ray's retries of a task whose worker died (each resumes its run).
        gpus_per_run: Ray ``num_gpus`` of a run whose ``device`` is cuda.
        source: how the spec was given (e.g. "suite table5"), kept in the index.

    Raises ConfigError before anything is written for bad input, a directory of another
    spec, or a missing ray. A failed run does not raise: its index entry says why.
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend {backend!r}: choose 'local' or 'ray'")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: must be >= 1")
    if max_retries < 0:
        raise ConfigError(f"--max-retries {max_retries}: must be >= 0")
    ray = _import_ray() if backend == "ray" else None
    plans = expand(spec)  # bad input is refused before anything is created
    path = Path(sweep_dir).expanduser().resolve()
    if path.exists() and not path.is_dir():
        raise ConfigError(f"sweep dir {path}: exists and is not a directory")
    with RunLock(path) as lock:  # one sweep per directory (RunError naming the holder)
        old = check_sweep_dir(path, spec)
        note = lock.stale_message()
        if note is not None and not quiet:
            print(note.replace("stale lock", "stale sweep lock"), file=sys.stderr)
        return _run_locked(path, spec, plans, old, backend=backend, workers=workers,
                           address=address, max_retries=max_retries, ray=ray,
                           gpus_per_run=gpus_per_run, quiet=quiet, source=source)


def _run_locked(path: Path, spec: SweepSpec, plans: list[RunPlan], old: dict[str, Any] | None,
                *, backend: str, workers: int | None, address: str | None, max_retries: int,
                ray: Any, gpus_per_run: float, quiet: bool, source: str | None) -> SweepResult:
    """``run_sweep`` once the sweep directory's lock is held."""
    (path / RUNS).mkdir(parents=True, exist_ok=True)
    sweep = _Sweep(path, spec, plans, old, backend, quiet, source)
    tasks = sweep.todo()
    sweep.write()
    with _SignalsToInterrupt():
        try:
            if tasks and backend == "local":
                threads = max(max(1, p.config.torch_threads) for p in plans)
                n = min(workers or default_workers(threads), len(tasks))
                sweep.index["workers"] = n
                _run_local(sweep, tasks, n)
            elif tasks:
                _run_ray(ray, sweep, tasks, address, max_retries, gpus_per_run)
        except KeyboardInterrupt as exc:
            name = signal.Signals(getattr(exc, "signum", signal.SIGINT)).name
            for r in sweep.index["runs"].values():
                if r["status"] in ("pending", "running"):
                    r.update(status="failed", error=f"interrupted ({name}); rerun the same "
                                                    "command to resume")
            sweep.close()
            raise
    return sweep.close()


def _run_local(sweep: _Sweep, tasks: list[dict[str, Any]], workers: int) -> None:
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                initializer=_local_worker_init,
                                initargs=(stop, os.getpid())) as pool:
        futures = {pool.submit(_run_task_local, t): t["run_id"] for t in tasks}
        pending = set(futures)
        try:
            while pending:
                done, pending = cf.wait(pending, timeout=0.5, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    run_id = futures[fut]
                    try:
                        sweep.finish(fut.result())
                    except BrokenProcessPool:
                        sweep.fail(run_id, "interrupted: a worker process of the pool died "
                                           "(killed or out of memory); rerun the same command "
                                           "to resume")
                    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
                        sweep.fail(run_id, _one_line(exc))
                sweep.poll_running(futures[f] for f in pending)
        except KeyboardInterrupt:
            # Start nothing more, and stop the runs in flight: each worker gets one SIGTERM
            # (a worker that Ctrl-C reached already stops; SIGTERM after SIGINT changes nothing),
            # finishes its step, writes a checkpoint and returns. Then the stop event: the
            # tasks the pool had already queued return at once, and a run that was still
            # starting (signals ignored) stops at its first step. Then the shutdown.
            # The pool's own processes (``_processes``: no public accessor; the sweep's signal
            # test fails if it goes), not every child of the caller's process.
            for pid in list(getattr(pool, "_processes", None) or {}):
                try:
                    os.kill(pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs the ray package: pip install 'ovde[ray]'"
                          ) from None
    return ray


def _run_ray(ray: Any, sweep: _Sweep, tasks: list[dict[str, Any]], address: str | None,
             max_retries: int, gpus_per_run: float) -> None:
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"log_to_driver": False}
        if address is None:
            kwargs["include_dashboard"] = False
        ray.init(address=address, **kwargs)
        started = True
    try:
        sweep.index["ray"] = {"address": address, "cluster_cpus":
                              ray.cluster_resources().get("CPU")}
        remote = ray.remote(run_task)
        refs = {}
        for t in tasks:
            cfg = sweep.plans[t["run_id"]].config
            gpus = gpus_per_run if cfg.device.startswith("cuda") else 0
            ref = remote.options(num_cpus=max(1, cfg.torch_threads), num_gpus=gpus,
                                 max_retries=max_retries, retry_exceptions=False).remote(t)
            refs[ref] = t["run_id"]
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                for ref in done:
                    try:
                        sweep.finish(ray.get(ref))
                    except ray.exceptions.RayError as exc:  # died max_retries + 1 times
                        sweep.fail(refs[ref], _one_line(exc)[:500])
                sweep.poll_running(refs[r] for r in pending)
        except KeyboardInterrupt:  # cancelled tasks are not retried
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


# -- repair --------------------------------------------------------------------------------------
def repair_sweep(sweep_dir: str | Path, spec: SweepSpec, *, source: str | None = None,
                 quiet: bool = False) -> SweepResult:
    """Rebuild ``SWEEP_DIR/sweep.json`` from the spec and the intact run directories, and
    rewrite the damaged ``summary.json`` of every finished run; no run trains.

    For ``ovde sweep SWEEP_DIR <the spec's flags> --repair`` (docs/experiments.md): the index
    is lost, damaged or stale (its parent was SIGKILLed), or a finished run's summary.json
    is damaged. Each run directory of the spec is checked: its config.yaml must be the
    plan's (else ConfigError: the directory belongs to another spec); a run whose last
    checkpoint reached ``total_steps`` is done, its summary.json rewritten from that
    checkpoint if it is damaged or missing; any other run is pending (the next sweep resumes
    it). A directory under ``runs/`` that no run of the spec has is a ConfigError. Holds the
    sweep directory's lock; a run directory in use is a RunError naming its holder.
    """
    from ovde.config import load_config_yaml
    from ovde.runlock import holder, in_use_error

    plans = expand(spec)
    path = Path(sweep_dir).expanduser().resolve()
    runs_dir = path / RUNS
    if not runs_dir.is_dir():
        raise ConfigError(f"sweep dir {path}: has no {RUNS}/ folder; nothing to repair")
    by_id = {p.run_id: p for p in plans}
    strays = sorted(d.name for d in runs_dir.iterdir() if d.name not in by_id)
    if strays:
        raise ConfigError(f"{runs_dir / strays[0]}: no run of this spec has that id "
                          f"({len(strays)} such); repair with the sweep's own spec")
    with RunLock(path):
        old: dict[str, Any] | None = None
        try:
            old = read_index(path)
        except ConfigError:
            pass  # lost or damaged: rebuilt below
        for plan in plans:
            run_dir = runs_dir / plan.run_id
            if not (run_dir / "config.yaml").is_file():
                continue
            if (busy := holder(run_dir)) is not None:
                raise in_use_error(run_dir, busy)
            if load_config_yaml(run_dir / "config.yaml") != plan.config.resolved():
                raise ConfigError(f"{run_dir / 'config.yaml'}: not the config of run "
                                  f"{plan.run_id} in this spec; repair with the sweep's own "
                                  "spec")
            found = latest_checkpoint(run_dir / "checkpoints")
            if (found is not None and found[1]["env_steps"] >= plan.config.total_steps
                    and _finished(run_dir) is None):
                from ovde.errors import RunFinished

                if not quiet:
                    print(f"[ovde sweep] {plan.run_id}: rewriting its summary.json from "
                          f"{found[0].name}", file=sys.stderr)
                try:  # resumes at its end: writes the summary and figures, trains nothing
                    train_run(None, run_dir, resume=True, progress="none")
                except RunFinished:
                    pass
        new = json.loads(json.dumps(spec.to_dict(), default=str))
        keep = old if old is not None and _comparable(old.get("spec") or {}) == \
            _comparable(new) else None
        sweep = _Sweep(path, spec, plans, keep, (keep or {}).get("backend", "local"), True,
                       source)
        sweep.index["repaired"] = _now()
        return sweep.close()


def summarize(result: SweepResult) -> str:
    """The sweep's last line."""
    c = result.counts
    skipped = f" ({len(result.skipped)} already finished)" if result.skipped else ""
    return (f"sweep {result.sweep_dir}: {len(result.index['runs'])} runs, {c['done']} done"
            f"{skipped}, {c['failed']} failed; index {result.sweep_dir / INDEX}")


__all__ = [
    "DEFAULT_SEEDS", "FORMAT", "INDEX", "KILL_ENV", "RunPlan", "SweepResult", "SweepSpec",
    "check_sweep_dir", "describe_suite", "expand", "load_spec_file", "load_suite",
    "parse_seeds", "prepare", "read_index", "repair_sweep", "run_sweep", "run_task",
    "spec_from_dict",
    "spec_with_flags", "suite_names", "summarize", "write_index",
]

