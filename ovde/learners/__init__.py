"""Learners: SAC (scalar critics) and DSAC (quantile critics), registered in their modules
(``ovde.registry.register_learner``)."""

from ovde.learners.base import ActorCriticLearner
from ovde.learners.dsac import DSAC
from ovde.learners.sac import SAC

__all__ = ["DSAC", "SAC", "ActorCriticLearner"]
