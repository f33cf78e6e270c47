"""Find the run directories below a sweep directory, read their files and group them.

A run directory is a folder holding ``config.yaml`` and ``metrics.csv`` (and, once finished,
``summary.json``; docs/runs.md). A sweep directory is any folder with run directories below
it, at any depth; nothing else in it (an index, logs, figures) is read.

Grouping (docs/experiments.md): runs are grouped by *setting* and by *algorithm*. The config keys
that differ across the runs are found by comparing the flattened configs
(``env_kwargs.noise``, ``ovd.explore_step``, ...), leaving out the seed, the algorithm name,
the OVD settings that an algorithm defines (``ovd.z_pi``, ``ovd.pessimistic``: they follow
from ``algo``) and the keys that change how a run is executed but not what it computes
(``IGNORED_KEYS``). Of the keys that differ, ``env_id``, every ``env_kwargs.*`` key and every
numeric key that some algorithm's runs vary (a grid parameter such as ``ovd.explore_step``)
define the setting (a number that differs only between algorithms is a variant); the others
(strings and booleans such as ``ovd.ovd_gradient``) label a variant of the algorithm, e.g.
``ovde_g [ovd_gradient=pdf]`` (an explorer's keys only on the algorithms with that explorer:
plain ``dsac`` beside it). ``env_id`` and the ``env_kwargs.*`` keys are part of every
setting's label even where all runs share them (``ovde/GridChaos-v0 noise=A``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ovde.config import ConfigError
from ovde.dotted import flatten
from ovde.metrics import read_metrics

IGNORED_KEYS: frozenset[str] = frozenset({
    "seed", "algo", "device", "torch_threads", "deterministic", "checkpoint_every",
    "ovd.compile", "keep_checkpoints", "visit_window",
})
"""Config keys that never define a setting or a variant: the seed (runs of one group differ
in it), the algorithm (its own column) and how a run is executed (device, threads,
determinism, checkpoint cadence and kept checkpoints, compiling the explorer step, the
state-visit window)."""


@dataclass(frozen=True)
class Run:
    """One run directory's contents: its flattened config, its metrics and its summary."""

    path: Path
    config: dict[str, Any]
    """The config flattened to dotted keys (``ovd.explore_step``, ``env_kwargs.noise``);
    lists are tuples so that values can be compared and hashed."""
    metrics: dict[str, np.ndarray]
    """The ``ovde.metrics.REQUIRED_COLUMNS`` of metrics.csv, each a float array [epochs]."""
    summary: dict[str, Any] | None

    @property
    def algo(self) -> str:
        return str(self.config["algo"])

    @property
    def seed(self) -> Any:
        return self.config.get("seed")

    @property
    def epochs(self) -> int:
        return int(self.metrics["epoch"].shape[0])

    def wall_and_steps(self) -> tuple[float, float]:
        """Wall seconds and env steps: summary.json's when it has them, else the last
        metrics row's."""
        s = self.summary or {}
        wall, steps = s.get("wall_s"), s.get("env_steps")
        if not isinstance(wall, int | float) or not math.isfinite(wall):
            wall = float(self.metrics["wall_s"][-1])
        if not isinstance(steps, int | float) or steps <= 0:
            steps = float(self.metrics["env_steps"][-1])
        return float(wall), float(steps)


@dataclass(frozen=True)
class Study:
    """The runs of a sweep and the keys that tell their settings and variants apart."""

    runs: tuple[Run, ...]
    setting_keys: tuple[str, ...]
    """Keys that define a setting: ``env_id``, the ``env_kwargs.*`` keys, then the numeric
    keys that differ across the runs, sorted."""
    variant_keys: tuple[str, ...]
    """Keys that label a variant of an algorithm (strings, booleans), sorted."""
    skipped: tuple[Path, ...] = field(default=())
    """Run directories without a finished epoch (metrics.csv has only its header)."""
    varies_within: frozenset[tuple[str, str]] = field(default=frozenset())
    """(algo, variant key) pairs whose key takes several values among that algo's runs of one
    seed (a grid over the key that also ran the algorithm once per value); across seeds only
    (runs written by different versions) a key that does not apply labels nothing."""
    notes: tuple[str, ...] = field(default=())
    """One line each about a run that is unfinished or whose summary.json is damaged (the
    commands print them on stderr)."""

    def setting_of(self, run: Run, exclude: Iterable[str] = ()) -> tuple[tuple[str, Any], ...]:
        ex = set(exclude)
        return tuple((k, run.config.get(k)) for k in self.setting_keys if k not in ex)

    def algorithm_of(self, run: Run, exclude: Iterable[str] = ()) -> str:
        """``algo`` plus the variant keys that apply to it (``ovd.*`` only for algorithms
        with the OVD explorer, ``oac.*`` for OAC, ``rnd.*`` for RND), and those that do not
        apply but still differ among its runs of one seed (a grid over ``ovd.ovd_gradient``
        that also ran dsac twice per seed: ``dsac [ovd_gradient=pdf]``, so no two runs
        merge)."""
        ex = set(exclude)
        extra = [f"{short_key(k)}={format_value(run.config.get(k))}"
                 for k in self.variant_keys
                 if k not in ex and (applies(k, run.algo)
                                     or (run.algo, k) in self.varies_within)]
        return run.algo + (f" [{', '.join(extra)}]" if extra else "")

    def groups(self, exclude: Iterable[str] = ()
               ) -> dict[tuple[tuple[str, Any], ...], dict[str, list[Run]]]:
        """``{setting: {algorithm label: [runs, ordered by seed]}}``, settings and algorithms
        in a fixed order (settings sorted by their values, algorithms in the registry's
        order, then by label). ``exclude`` leaves keys out of both (e.g. the x axis of a
        sensitivity plot)."""
        ex = tuple(exclude)
        out: dict[tuple[tuple[str, Any], ...], dict[str, list[Run]]] = {}
        for run in self.runs:
            out.setdefault(self.setting_of(run, ex), {}).setdefault(
                self.algorithm_of(run, ex), []).append(run)
        ordered: dict[tuple[tuple[str, Any], ...], dict[str, list[Run]]] = {}
        for setting in sorted(out, key=_sort_key):
            algos = out[setting]
            ordered[setting] = {
                a: sorted(algos[a], key=lambda r: _sort_key(r.seed))
                for a in sorted(algos, key=lambda a: (_algo_rank(a.split(" ")[0]), a))}
        return ordered


def applies(key: str, algo: str) -> bool:
    """False for an explorer's settings (``ovd.*``, ``oac.*``, ``rnd.*``, an extension's
    ``extensions.<key>.*``: the ``config_key`` of a registered explorer) on an algorithm whose
    explorer is another one (``ovd.ovd_gradient`` means nothing to dsac). Asks the registry,
    which imports the explorers (and torch) the first time a key could be one's."""
    from ovde.config import nested_sections
    from ovde.registry import ALGORITHMS, components

    parts = key.split(".")
    section = parts[1] if parts[0] == "extensions" and len(parts) > 2 else parts[0]
    if algo not in ALGORITHMS or (section not in nested_sections() and parts[0] != "extensions"):
        return True
    explorers = components("explorer")
    if section not in {e.config_key for e in explorers.values()}:
        return True
    own = explorers.get(ALGORITHMS[algo].explorer)
    return own is not None and own.config_key == section


def short_key(key: str) -> str:
    """``env_kwargs.noise`` -> ``noise``; ``ovd.explore_step`` -> ``explore_step``."""
    return key.rsplit(".", 1)[-1]


def format_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return "[" + ",".join(format_value(x) for x in v) + "]"
    return str(v)


def setting_label(setting: Sequence[tuple[str, Any]]) -> str:
    """``ovde/GridChaos-v0 noise=A explore_step=0.1`` (the env id, then key=value; a key
    that the run's config lacks, such as another env's ``env_kwargs.noise``, is left out)."""
    parts = [str(v) if k == "env_id" else f"{short_key(k)}={format_value(v)}"
             for k, v in setting if v is not None]
    return " ".join(parts) if parts else "all runs"


def _algo_rank(name: str) -> int:
    from ovde.registry import ALGORITHMS

    names = list(ALGORITHMS)
    return names.index(name) if name in names else len(names)


def _sort_key(obj: Any) -> Any:
    """Sort mixed values (None, numbers, strings, tuples of pairs) without TypeError;
    strings case-insensitively."""
    if isinstance(obj, tuple):
        return tuple(_sort_key(x) for x in obj)
    if obj is None:
        return (0, 0, "")
    if isinstance(obj, bool):
        return (1, int(obj), "")
    if isinstance(obj, int | float):
        return (1, float(obj), "")
    return (2, 0, str(obj).casefold())


# -- reading ----------------------------------------------------------------------------
def find_run_dirs(root: str | Path) -> list[Path]:
    """Every run directory at or below ``root``, in sorted path order. Run directories are
    not searched further (their ``checkpoints/`` holds no runs)."""
    root = Path(root)
    if not root.exists():
        raise ConfigError(f"sweep directory {root}: does not exist")
    if not root.is_dir():
        raise ConfigError(f"sweep directory {root}: not a directory")
    found: list[Path] = []
    seen: set[str] = set()  # symlinked folders are followed, each real folder once
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        real = os.path.realpath(dirpath)
        if real in seen:
            dirnames[:] = []
            continue
        seen.add(real)
        if "config.yaml" in filenames and "metrics.csv" in filenames:
            found.append(Path(dirpath))
            dirnames[:] = []
        else:
            dirnames.sort()
    if not found:
        raise ConfigError(f"sweep directory {root}: no run directories below it (a run "
                          "directory holds config.yaml and metrics.csv)")
    return sorted(found)


def read_config(path: Path) -> dict[str, Any]:
    """A run's config.yaml, flattened, with the keys it predates read as
    ``ovde.config.KEYS_BEFORE_OPTIONS`` (the values it ran with); ConfigError naming the file
    if it is not a mapping with ``algo`` and ``env_id``."""
    from ovde.config import KEYS_BEFORE_OPTIONS, read_yaml_file

    data = read_yaml_file(path, str(path))
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of settings, got {type(data).__name__}")
    for key in ("algo", "env_id"):
        if key not in data:
            raise ConfigError(f"{path}: no {key!r} setting")
    flat = flatten(data, hashable=True)
    for key, value in KEYS_BEFORE_OPTIONS.items():
        flat.setdefault(key, value)
    return flat


class DamagedSummary(ConfigError):
    """A summary.json that cannot be read or is not a JSON object."""


def read_summary(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DamagedSummary(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DamagedSummary(f"{path}: expected a JSON object")
    return data


def _edited_config(run: Run) -> bool:
    """config.yaml differs from the one the run finished with (summary.json's
    ``config_sha256``; summaries written before it was recorded are not checked)."""
    import hashlib

    want = (run.summary or {}).get("config_sha256")
    if not isinstance(want, str):
        return False
    try:
        return hashlib.sha256((run.path / "config.yaml").read_bytes()).hexdigest() != want
    except OSError:
        return True


def _unfinished(run: Run) -> str | None:
    """Why ``run`` is not finished (no summary.json and fewer env steps than its
    total_steps), or None."""
    total = run.config.get("total_steps")
    steps = float(run.metrics["env_steps"][-1]) if run.epochs else 0.0
    if run.summary is None and isinstance(total, int) and steps < total:
        return f"unfinished ({steps:.0f} of {total} env steps)"
    return None


def read_run(path: str | Path) -> Run:
    p = Path(path)
    return Run(p, read_config(p / "config.yaml"), read_metrics(p / "metrics.csv"),
               read_summary(p / "summary.json"))


def load_study(root: str | Path | Sequence[str | Path], finished_only: bool = False,
               algos: Sequence[str] | None = None, seeds: Sequence[int] | None = None
               ) -> Study:
    """Read every run directory below ``root`` (one directory or several, read as one study)
    and find the setting and variant keys.

    Runs without a finished epoch are left out (``Study.skipped``); ConfigError if no run has
    one, or if two runs share setting, algorithm and seed (a sweep holds each run once). A
    run whose summary.json is damaged is left out with a note naming the repair; an
    unfinished run gets a note, and with ``finished_only`` is left out too. ``algos`` and
    ``seeds`` keep only the runs of those algorithms and seeds (ConfigError naming the ones
    there are if an entry matches no run), so that some of one sweep's runs can join another
    sweep's (for example a grid's missing value that a main study already ran).
    """
    roots = [root] if isinstance(root, str | Path) else list(root)
    if not roots:
        raise ConfigError("no sweep directory given")
    dirs: dict[str, Path] = {}  # a directory named twice, or inside another one, is read once
    for r in roots:
        for d in find_run_dirs(r):
            dirs.setdefault(os.path.realpath(d), d)
    where = (f"sweep directory {roots[0]}" if len(roots) == 1
             else "sweep directories " + ", ".join(str(r) for r in roots))
    runs: list[Run] = []
    skipped: list[Run] = []
    notes: list[str] = []
    wanted = None if algos is None else set(algos)
    wanted_seeds = None if seeds is None else set(seeds)
    found_algos: set[str] = set()
    found_seeds: set[int] = set()
    for d in sorted(dirs.values()):
        try:
            run = read_run(d)
        except DamagedSummary as exc:
            notes.append(f"{exc}; left out (rewrite it: ovde train --resume "
                         f"{shlex.quote(str(d))}, or for a sweep: ovde sweep ... --repair)")
            continue
        found_algos.add(run.algo)
        found_seeds.add(run.seed)
        if wanted is not None and run.algo not in wanted:
            continue
        if wanted_seeds is not None and run.seed not in wanted_seeds:
            continue
        if _edited_config(run):
            notes.append(f"{d / 'config.yaml'} was changed after the run finished (its "
                         "SHA-256 is not summary.json's config_sha256); left out (the run's "
                         "own config is in its checkpoint)")
            continue
        why = _unfinished(run) if run.epochs > 0 else None
        if why is not None:
            notes.append(f"{d} is {why}: " + ("left out (--finished-only)" if finished_only
                                              else "averaged over the epochs it has"))
            if finished_only:
                continue
        (runs if run.epochs > 0 else skipped).append(run)
    if wanted is not None and wanted - found_algos:
        raise ConfigError(f"--algos: no run of {', '.join(sorted(wanted - found_algos))} in "
                          f"{where} (its runs' algorithms: {', '.join(sorted(found_algos))})")
    if wanted_seeds is not None and wanted_seeds - found_seeds:
        missing = ", ".join(str(x) for x in sorted(wanted_seeds - found_seeds))
        raise ConfigError(f"--seeds: no run of seed {missing} in {where} (its runs' seeds: "
                          f"{', '.join(str(x) for x in sorted(found_seeds))})")
    if not runs and notes:
        raise ConfigError(f"{where}: no run left to read ({len(notes)} left "
                          f"out; the first: {notes[0]})")
    if not runs:
        raise ConfigError(f"{where}: none of its {len(skipped)} run "
                          "directories has a finished epoch yet")
    study = dataclasses.replace(describe(runs, skipped=[r.path for r in skipped]),
                                notes=tuple(notes))
    seen: dict[tuple[Any, ...], Path] = {}
    for run in study.runs:
        ident = (study.setting_of(run), study.algorithm_of(run), run.seed)
        if ident in seen:
            raise ConfigError(f"runs {seen[ident]} and {run.path} have the same setting, "
                              f"algorithm ({study.algorithm_of(run)}) and seed ({run.seed}); "
                              "a sweep directory should hold each run once")
        seen[ident] = run.path
    return study


def describe(runs: Sequence[Run], skipped: Sequence[Path] = ()) -> Study:
    """The Study of ``runs``: which keys differ and whether each is a setting or a variant
    (the rule is in the module docstring)."""
    from ovde.registry import ALGORITHMS

    def defines(algo: str, key: str) -> bool:
        """The algorithm itself fixes ``key`` (ovde_q's ovd.z_pi, ovde_g_full's
        ovd.ovd_gradient): its value there says nothing beyond the algorithm's name."""
        spec = ALGORITHMS.get(algo)
        return spec is not None and key in dict(spec.overrides)

    keys = sorted(set().union(*(r.config.keys() for r in runs)))
    setting, variant = [], []
    for k in keys:
        if k in IGNORED_KEYS:
            continue
        values = [r.config.get(k) for r in runs if not defines(r.algo, k)]
        if not values:
            continue
        always = k == "env_id" or k.startswith("env_kwargs.")
        if not always and len({_hashable(v) for v in values}) < 2:
            continue
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool)
                      for v in values if v is not None)
        if numeric and not always and not any(
                len({_hashable(r.config.get(k)) for r in runs
                     if r.algo == algo and not defines(algo, k)}) > 1
                for algo in {r.algo for r in runs}):
            # A number that no algorithm's runs vary (one explore step per algorithm, as in
            # a spec per algorithm) names an algorithm, not a grid point: a variant, so the
            # algorithms share their setting and are compared (docs/experiments.md).
            variant.append(k)
        elif always or numeric:
            setting.append(k)
        else:
            variant.append(k)
    setting.sort(key=lambda k: (k != "env_id", not k.startswith("env_kwargs."), k))
    within = frozenset(  # varies among one algorithm's runs of one seed (a grid point each)
        (r.algo, k) for r in runs for k in variant
        if len({_hashable(q.config.get(k)) for q in runs
                if q.algo == r.algo and q.seed == r.seed}) > 1)
    return Study(tuple(runs), tuple(setting), tuple(variant), tuple(skipped), within)


def config_keys(study: Study) -> list[str]:
    """Every flattened config key that any run has."""
    return sorted(set().union(*(r.config.keys() for r in study.runs)))


def _hashable(v: Any) -> Any:
    try:
        hash(v)
    except TypeError:
        return repr(v)
    return v
