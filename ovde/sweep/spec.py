"""A sweep's spec: its YAML form, the command-line flags over it, seeds and the shipped suites.

Torch-free (``import ovde.sweep.spec`` loads no torch): ``ovde sweep --help`` lists the suites
through :func:`suite_names`, and a spec is checked for its shape here before any run is
expanded (``ovde.sweep.plan``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ovde.dotted import flatten
from ovde.errors import ConfigError
from ovde.yamlio import load_yaml, read_yaml_file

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
MAX_RUNS = 100_000
"""The most runs one sweep may have (a grid typed wrong can ask for 10**12)."""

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


def _settings(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}={value!r}: expected a mapping of setting: value")
    return flatten(value, keep_empty=True)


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
