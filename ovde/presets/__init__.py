"""Named partial configs, shipped as YAML data (``ovde/presets/*.yaml``).

A preset is a mapping of Config fields; ``ovde train --preset NAME`` applies it over the
defaults, before ``--algo``/``--env``/``--seed``/``--total-steps``/``--device`` and ``--set``.
Each file's first comment line is its one-line description. A preset may start from others:
``include: [name, ...]`` merges those first (in order), then its own settings over them.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from ovde.config import ConfigError, load_yaml, merge_settings


def preset_names() -> list[str]:
    """The names of the shipped presets, sorted."""
    return sorted(p.name[:-5] for p in resources.files(__name__).iterdir()
                  if p.name.endswith(".yaml"))


def _text(name: str) -> str:
    if name not in preset_names():
        raise ConfigError(f"preset={name!r}: unknown preset; choose one of "
                          f"{', '.join(preset_names())}")
    return resources.files(__name__).joinpath(f"{name}.yaml").read_text()


def load_preset(name: str, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """The preset's settings as a dict (nested for ``ovd``/``oac``/``rnd``/``env_kwargs``),
    its ``include`` list merged first."""
    if name in _seen:
        raise ConfigError(f"preset={name!r}: includes itself ({' -> '.join([*_seen, name])})")
    data = load_yaml(_text(name), f"preset {name}") or {}
    if not isinstance(data, dict):  # pragma: no cover - shipped files are mappings
        raise ConfigError(f"preset={name!r}: expected a mapping")
    out: dict[str, Any] = {}
    for base in data.pop("include", []) or []:
        out = merge_settings(out, load_preset(base, (*_seen, name)), replace=())
    return merge_settings(out, data, replace=())


def describe(name: str) -> str:
    """The first comment line of the preset's file."""
    for line in _text(name).splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""
