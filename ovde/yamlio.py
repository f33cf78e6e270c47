"""ovde's one YAML loader, bounded: config files, sweep specs, presets, suites, ``--set`` values.

PyYAML's safe loader with limits on size, depth and expanded nodes (alias bombs), refusing
duplicate and complex keys, and reading YAML 1.2 exponent floats (``3e-4``) as floats. PyYAML
is imported on first use (``import ovde`` needs no yaml).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any

from ovde.errors import ConfigError

YAML_MAX_BYTES = 1 << 20
"""The largest YAML text ovde reads (config files, specs, presets, suites, ``--set``): 1 MiB."""
YAML_MAX_DEPTH = 64
"""The deepest nesting of mappings and lists in it (a config is 3 levels deep)."""
YAML_MAX_NODES = 100_000
"""The most nodes it may hold once every alias is expanded (an alias bomb has 10**9)."""

_EXP_FLOAT = re.compile(r"[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+")
"""Floats in exponent form without a dot or without a sign (``3e-4``, ``1e5``, ``1.0e5``): YAML
1.2 floats that PyYAML (YAML 1.1) reads as strings."""


def load_yaml(text: str, where: str) -> Any:
    """Parse YAML ``text`` with ovde's one loader; ConfigError, one line naming ``where``.

    The loader is PyYAML's safe loader with bounds and two fixes: text over
    ``YAML_MAX_BYTES``, nesting deeper than ``YAML_MAX_DEPTH``, more than ``YAML_MAX_NODES``
    nodes once aliases are expanded (alias bombs) or a recursive alias are refused before
    anything is built; a key given twice in one mapping, or a key that is a list or a mapping
    (a "complex key"), is an error (PyYAML would keep the last, or fail with a TypeError); and
    YAML 1.2 floats such as ``3e-4`` and ``1e5`` are floats (PyYAML reads them as strings).
    """
    import yaml

    if len(text) > YAML_MAX_BYTES:
        raise ConfigError(f"{where}: {len(text)} characters, more than the {YAML_MAX_BYTES} a "
                          "config or spec may have")
    try:
        return yaml.load(text, Loader=_unique_key_loader())
    except RecursionError:
        raise ConfigError(f"{where}: not valid YAML (nested too deeply)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ConfigError(f"{where}: not valid YAML{at} "
                          f"({' '.join(str(problem).split())})") from None


def read_yaml_file(path: str | Path, where: str | None = None) -> Any:
    """The parsed YAML file at ``path`` (``load_yaml``); ConfigError, one line naming it, when
    it cannot be read, is not UTF-8 or not valid YAML. ``where``: how the message names it."""
    p = Path(path)
    where = where or f"config file {p}"
    try:
        with p.open("rb") as fh:
            raw = fh.read(YAML_MAX_BYTES + 1)
        text = raw.decode("utf-8")
    except OSError as exc:
        raise ConfigError(f"{where}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: not UTF-8 text (byte {exc.object[exc.start]:#04x} "
                          f"at offset {exc.start})") from None
    return load_yaml(text, where)


def parse_scalar(raw: str) -> Any:
    """A ``--set`` value as YAML (``load_yaml``: ``3e-4`` is a float); text that is not valid
    YAML is the string itself."""
    try:
        return load_yaml(raw, "--set")
    except ConfigError:
        return raw



@functools.cache
def _unique_key_loader() -> type:
    """A ``yaml.SafeLoader`` subclass (built on first use: ``import ovde`` needs no yaml)."""
    import yaml
    from yaml.composer import ComposerError
    from yaml.constructor import ConstructorError

    class UniqueKeyLoader(yaml.SafeLoader):
        """PyYAML's safe loader, bounded (``load_yaml``), refusing a key that appears twice
        in one mapping or that is not a scalar, and reading YAML 1.2 exponent floats."""

        _depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            self._depth += 1
            try:
                if self._depth > YAML_MAX_DEPTH:
                    raise ComposerError(None, None, f"nested more than {YAML_MAX_DEPTH} levels "
                                        "deep", self.peek_event().start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

        def compose_document(self) -> Any:
            node = super().compose_document()
            _check_size(node, ComposerError)
            return node

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise ConstructorError(None, None, "a key that is a list or a mapping (a "
                                           "complex key) is not a setting name",
                                           key_node.start_mark)
                key = self.construct_object(key_node, deep=deep)
                line = key_node.start_mark.line + 1
                if key in seen:
                    raise ConstructorError(
                        None, None, f"key {key!r} appears twice (lines {seen[key]} and {line})",
                        key_node.start_mark)
                seen[key] = line
            return super().construct_mapping(node, deep=deep)

    UniqueKeyLoader.yaml_implicit_resolvers = {
        k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    for first in "-+0123456789.":
        UniqueKeyLoader.yaml_implicit_resolvers.setdefault(first, []).insert(
            0, ("tag:yaml.org,2002:float", _EXP_FLOAT))
    return UniqueKeyLoader


def _check_size(root: Any, error: type) -> None:
    """Refuse a node graph with more than ``YAML_MAX_NODES`` nodes once aliases are expanded,
    or with a cycle (a recursive alias); memoised, so an alias bomb is counted in linear
    time."""
    import yaml

    size: dict[int, int] = {}
    active: set[int] = set()

    def count(node: Any) -> int:
        key = id(node)
        if key in size:
            return size[key]
        if key in active:
            raise error(None, None, "a recursive alias (a node that contains itself)",
                        node.start_mark)
        active.add(key)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            total += sum(count(child) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            total += sum(count(k) + count(v) for k, v in node.value)
        active.discard(key)
        if total > YAML_MAX_NODES:
            raise error(None, None, f"more than {YAML_MAX_NODES} values once its aliases are "
                        "expanded (an alias bomb?)", node.start_mark)
        size[key] = total
        return total

    if root is not None:
        count(root)
