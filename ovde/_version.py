"""The package version (one home: ``ovde.__version__``, checkpoints, config files)."""

__version__ = "0.1.0"
