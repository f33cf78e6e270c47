"""Explorers: sampling, oac (DOAC), ovd (OVD-Explorer), rnd (DSAC+RND)."""

from ovde.explorers.base import CriticFn, Explorer, ExploreOutput

__all__ = ["CriticFn", "Explorer", "ExploreOutput"]
