"""ovde: noise-aware exploration for continuous control (OVD-Explorer and its baselines).

``import ovde`` registers the ``ovde/`` envs with Gymnasium and imports no torch: the
training entry points (``ovde.train``, ``ovde.Trainer``, the callbacks) load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ovde._version import __version__
from ovde.config import Config, ConfigError, OACConfig, OVDConfig, RNDConfig
from ovde.envs import register_envs
from ovde.errors import NonFiniteError, RunError, RunFinished, RunInterrupted
from ovde.registry import (
    ALGORITHMS,
    AlgorithmSpec,
    get_algorithm,
    register_algorithm,
    register_explorer,
    register_learner,
)

register_envs()

_LAZY = {
    "train": ("ovde.runs", "train"),
    "RunResult": ("ovde.runs", "RunResult"),
    "Trainer": ("ovde.trainer", "Trainer"),
    "Callback": ("ovde.callbacks", "Callback"),
    "load": ("ovde.agent", "load"),
    "Agent": ("ovde.agent", "Agent"),
}
"""Public names whose modules import torch: loaded by ``__getattr__`` on first use."""

if TYPE_CHECKING:
    from ovde.agent import Agent, load
    from ovde.callbacks import Callback
    from ovde.runs import RunResult, train
    from ovde.trainer import Trainer


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ovde' has no attribute {name!r}")


__all__ = [
    "ALGORITHMS",
    "Agent",
    "AlgorithmSpec",
    "Callback",
    "Config",
    "ConfigError",
    "NonFiniteError",
    "OACConfig",
    "OVDConfig",
    "RNDConfig",
    "RunError",
    "RunFinished",
    "RunInterrupted",
    "RunResult",
    "Trainer",
    "__version__",
    "get_algorithm",
    "load",
    "register_algorithm",
    "register_explorer",
    "register_learner",
    "train",
]
