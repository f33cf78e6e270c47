"""Explorers: sampling, oac (DOAC), ovd (OVD-Explorer), rnd (DSAC+RND).

Each module has a batched, stateless ``behaviour_mean`` function usable in any actor-critic
loop, and a small ``*Explorer`` object that the training loop holds.
"""

from ovde.explorers.base import CriticFn, ExploreOutput, Explorer
from ovde.explorers.oac import OACExplorer
from ovde.explorers.ovd import OVDExplorer
from ovde.explorers.rnd import RNDExplorer
from ovde.explorers.sampling import SamplingExplorer

__all__ = ["CriticFn", "ExploreOutput", "Explorer", "OACExplorer", "OVDExplorer", "RNDExplorer",
           "SamplingExplorer"]
