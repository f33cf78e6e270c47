"""The explorer protocol: how a behaviour action is chosen from the target policy and critics.

An explorer's core is a batched, stateless function

    behaviour_mean(obs, pre_tanh_mean, std, critic, config, *, action_scale=1.0,
                   action_bias=0.0, generator=None) -> ExploreOutput

that knows nothing of our learner. ``critic`` is any callable ``(obs [B, O], action [B, A]) ->
quantiles [B, E, N]`` (a scalar critic returns N = 1); it is evaluated at the squashed and
scaled action ``tanh(u) * action_scale + action_bias`` and the shift is applied to the
pre-tanh mean ``u`` (docs/decisions.md, "where the shift happens"). The behaviour policy is
then ``tanh(mu_E + std * eps)`` with Sigma_E = Sigma_T (Eq. 16).

Each explorer module also offers a small stateful object (``Explorer``) that the training loop
holds: it binds the config and, for RND, owns networks, an optimiser and running statistics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import torch
from torch import Tensor

from ovde.ovd_math import shift_in_std

CriticFn = Callable[[Tensor, Tensor], Tensor]
"""``(obs [B, O], action [B, A]) -> quantiles [B, E, N]``."""


@dataclass
class ExploreOutput:
    """What an explorer returns for a batch of B states."""

    mean: Tensor
    """[B, A] behaviour mean mu_E in pre-tanh space."""
    diagnostics: dict[str, Tensor] = field(default_factory=dict)
    """Per-state diagnostics, each [B] (e.g. sigma_epistemic, sigma_aleatoric, phi, m, shift)."""


def check_policy_inputs(obs: Tensor, pre_tanh_mean: Tensor, std: Tensor) -> None:
    """Raise ValueError, printing the shapes, unless obs is [B, O] and mean, std are [B, A]."""
    if obs.dim() != 2 or pre_tanh_mean.dim() != 2 or std.shape != pre_tanh_mean.shape:
        raise ValueError(
            "explorer inputs must be obs [B, O], pre_tanh_mean [B, A], std [B, A]; got obs "
            f"{tuple(obs.shape)}, pre_tanh_mean {tuple(pre_tanh_mean.shape)}, "
            f"std {tuple(std.shape)}"
        )
    if obs.shape[0] != pre_tanh_mean.shape[0]:
        raise ValueError(
            f"batch sizes differ: obs {tuple(obs.shape)} vs pre_tanh_mean "
            f"{tuple(pre_tanh_mean.shape)}"
        )


def check_quantiles(q: Tensor, batch: int) -> None:
    """Raise ValueError unless the critic output is [B, E, N] with E >= 1."""
    if q.dim() != 3 or q.shape[0] != batch:
        raise ValueError(
            f"critic must return quantiles [B={batch}, E, N]; got {tuple(q.shape)}"
        )


def grad_wrt(out: Tensor, u: Tensor, cotangent: Tensor | None = None) -> Tensor:
    """sum(cotangent * d out / d u) (``out`` a scalar when ``cotangent`` is None), zeros where
    ``out`` does not depend on u (a critic that ignores the action). Only ``u`` is an input:
    nothing accumulates in any parameter's ``.grad``."""
    if not out.requires_grad:
        return torch.zeros_like(u)
    (g,) = torch.autograd.grad(out, u, grad_outputs=cotangent, allow_unused=True)
    return torch.zeros_like(u) if g is None else g


def shift_diagnostics(shift: Tensor, std: Tensor) -> dict[str, Tensor]:
    """The shift's size per state, [B] each: shift_norm ||shift||_2 (pre-tanh units),
    shift_std ||shift / std||_2 (policy stds) and frac_shift_over_0p1_std (1.0 where shift_std
    > 0.1: the epoch's mean is the share of behaviour actions shifted by more than a tenth of
    the policy's std). Shared by OVD and DOAC."""
    in_std = shift_in_std(shift, std)
    return {"shift_norm": shift.norm(dim=-1), "shift_std": in_std,
            "frac_shift_over_0p1_std": (in_std > 0.1).to(shift.dtype)}


def squash(pre_tanh: Tensor, action_scale: float | Tensor = 1.0,
           action_bias: float | Tensor = 0.0) -> Tensor:
    """The action the critic sees: tanh(u) * scale + bias."""
    return torch.tanh(pre_tanh) * action_scale + action_bias


@runtime_checkable
class Explorer(Protocol):
    """What the training loop needs from an explorer."""

    name: str

    def behaviour_mean(self, obs: Tensor, pre_tanh_mean: Tensor, std: Tensor,
                       critic: CriticFn) -> ExploreOutput:
        """mu_E for each state of the batch."""
        ...

    def train_reward(self, obs: Tensor, reward: Tensor, next_obs: Tensor) -> Tensor:
        """The reward the learner trains on (RND adds its bonus; others return ``reward``)."""
        ...

    def update(self, obs: Tensor, next_obs: Tensor) -> dict[str, Tensor]:
        """One training step of the explorer's own networks on a replay batch (RND)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class ActionShiftExplorer:
    """Shared plumbing for explorers that only shift the mean: no reward change, no state."""

    name = "base"

    def train_reward(self, obs: Tensor, reward: Tensor, next_obs: Tensor) -> Tensor:
        return reward

    def update(self, obs: Tensor, next_obs: Tensor) -> dict[str, Tensor]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None
