"""Learners: SAC (scalar critics) and DSAC (quantile critics)."""

from ovde.learners.base import ActorCriticLearner
from ovde.learners.dsac import DSAC
from ovde.learners.sac import SAC

LEARNERS = {"sac": SAC, "dsac": DSAC}

__all__ = ["DSAC", "LEARNERS", "SAC", "ActorCriticLearner"]
