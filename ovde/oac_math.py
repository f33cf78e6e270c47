"""Pure math of OAC's optimistic shift (Ciosek et al. 2019) on quantile critics: DOAC
(Appendix D.2). The explorer in ``ovde/explorers/oac.py`` wires it to a critic.

Tensors in, tensors out: no state, no modules, no global randomness. B states, E critics,
N quantiles per critic, A action dimensions.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

OAC_NORM_EPS = 1e-5
"""Added to ||g||_Sigma before dividing by it in OAC's shift (OAC's code writes ``10e-6``,
i.e. 1e-5); with g = 0 the shift is 0 instead of NaN."""


def _safe_sqrt(x: Tensor) -> Tensor:
    """sqrt(x) for x >= 0 with gradient 0 (not inf or NaN) at x = 0."""
    positive = x > 0
    return torch.where(positive, torch.sqrt(torch.where(positive, x, torch.ones_like(x))),
                       torch.zeros_like(x))


def oac_upper_bound(quantiles: Tensor, beta_ub: float) -> tuple[Tensor, Tensor]:
    """OAC's Q_UB on quantile critics (DOAC): Q_k = mean_i Z_ik; Q_UB = mean_k Q_k + beta_UB *
    std_k Q_k with the population std (|Q_1 - Q_2| / 2 for E = 2, exactly as OAC's code, also
    in its gradient, which is 0 where the critics agree).

    Args:
        quantiles: [B, E, N].

    Returns:
        (q_ub [B], sigma_q [B]) with sigma_q the std over the critics' expected values.
    """
    q = quantiles.mean(dim=-1)  # [B, E]
    sigma_q = _safe_sqrt(q.var(dim=-1, correction=0))
    return q.mean(dim=-1) + beta_ub * sigma_q, sigma_q


def oac_shift(grad: Tensor, std: Tensor, delta: float, eps: float = OAC_NORM_EPS) -> Tensor:
    """OAC's mean shift: sqrt(2 delta) * Sigma g / (||g||_Sigma + eps), Sigma = diag(std^2),
    ||g||_Sigma = sqrt(g^T Sigma g) (Ciosek et al. 2019; OAC's code adds eps to the norm).

    The shift is the maximiser of g^T shift subject to shift^T Sigma^-1 shift <= 2 delta, so
    its Sigma^-1 norm is sqrt(2 delta) (times ||g||_Sigma / (||g||_Sigma + eps)).

    Args:
        grad: [B, A] dQ_UB/du. std: [B, A] the policy's std. delta: >= 0.

    Returns:
        [B, A] the shift of the pre-tanh mean.
    """
    if grad.shape != std.shape:
        raise ValueError(f"grad and std must match; got {tuple(grad.shape)}, {tuple(std.shape)}")
    sigma = std * std
    norm = torch.sqrt((grad * grad * sigma).sum(dim=-1, keepdim=True)) + eps
    return math.sqrt(2.0 * delta) * sigma * grad / norm
