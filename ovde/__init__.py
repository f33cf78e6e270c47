"""ovde: noise-aware exploration for continuous control (OVD-Explorer and its baselines)."""

from ovde.config import Config, ConfigError, OACConfig, OVDConfig, RNDConfig
from ovde.registry import ALGORITHMS, AlgorithmSpec, get_algorithm

__version__ = "0.1.0"

from ovde.envs import register_envs  # noqa: E402

register_envs()

__all__ = [
    "ALGORITHMS",
    "AlgorithmSpec",
    "Config",
    "ConfigError",
    "OACConfig",
    "OVDConfig",
    "RNDConfig",
    "get_algorithm",
    "__version__",
]

# ``ovde.train(config)`` is the function (the module stays importable as ``ovde.train`` via
# ``from ovde.train import ...``).
from ovde.train import RunResult, train  # noqa: E402

__all__ += ["RunResult", "train"]
