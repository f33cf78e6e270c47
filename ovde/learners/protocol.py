"""The learner protocol: everything the loop (``ovde.trainer``) and the callbacks use.

A learner is any object with these members; nothing needs to subclass
``ovde.learners.base.ActorCriticLearner`` (tests/test_architecture.py trains one written
from scratch). Register its factory with ``ovde.registry.register_learner``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from torch import Tensor

    from ovde.replay import Batch


@runtime_checkable
class Learner(Protocol):
    """What the Trainer needs from a learner."""

    actor: Callable[[Tensor], tuple[Tensor, Tensor]]
    """``obs [B, O] -> (pre-tanh mean mu_T [B, A], std sigma_T [B, A])``; the loop calls it
    under ``torch.no_grad``, acts with tanh(mu_E + sigma_T eps) and evaluates with
    tanh(mu_T)."""

    critic_fn: Callable[[Tensor, Tensor], Tensor]
    """``(obs [B, O], action [B, A]) -> quantiles [B, E, N]``, handed to the explorer
    (``ovde.explorers.base.CriticFn``; a scalar critic returns N = 1)."""

    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step on a replay batch; detached scalar (or [B]) tensors, each a
        metrics column (the loop averages them per epoch on the device)."""
        ...

    def named_parameters(self) -> Iterator[tuple[str, Tensor]]:
        """Every trained tensor with a name (``actor.net.0.weight``, ...): the non-finite
        guard checks them once per epoch and names the first bad one."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Tensors and plain data: everything an exact resume needs (networks, optimisers)."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...
