"""Nested settings as dotted keys: ``{"ovd": {"beta": 1}}`` <-> ``{"ovd.beta": 1}``.

The flattener of config mappings: the run configs ``ovde.analysis.collect`` reads
(``hashable=True``); ``keep_empty=True`` keeps an empty mapping as a value, as a sweep spec's
settings need. Standard library only.
"""

from __future__ import annotations

from typing import Any


def flatten(data: dict[str, Any], prefix: str = "", *, hashable: bool = False,
            keep_empty: bool = False) -> dict[str, Any]:
    """``{"ovd": {"beta": 1}}`` -> ``{"ovd.beta": 1}`` (keys joined with ``.`` after
    ``prefix``).

    ``hashable``: lists become tuples (a list of lists, a tuple of tuples), so that values
    can be compared and hashed. ``keep_empty``: an empty mapping stays as the value of its
    key (``{"env_kwargs": {}}`` is kept, not dropped).
    """
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and (v or not keep_empty):
            out.update(flatten(v, key + ".", hashable=hashable, keep_empty=keep_empty))
        elif hashable and isinstance(v, list):
            out[key] = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        else:
            out[key] = v
    return out
