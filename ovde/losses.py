"""Pure loss functions of SAC and DSAC (Eqs. 2-6). Tensors in, tensors out; no state.

Shapes: B batch, E critics, N quantiles (N = 1 for SAC's scalar critics), A action dims.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor


def quantile_midpoints(n: int, device: torch.device | str | None = None,
                       dtype: torch.dtype = torch.float32) -> Tensor:
    """Fixed quantile fractions tau_i = (2i - 1) / (2N), i = 1..N (the tau-hat of Eq. 2). [N]"""
    if n < 2:
        raise ValueError(f"n_quantiles={n}: need at least 2 quantiles")
    return (2 * torch.arange(1, n + 1, device=device, dtype=dtype) - 1) / (2 * n)


def soft_quantile_target(next_quantiles: Tensor, next_log_prob: Tensor, reward: Tensor,
                         terminated: Tensor, gamma: float, entropy_coef: Tensor | float) -> Tensor:
    """Eq. 3-4: y_i = r + gamma (1 - d) [min_k Z_i(s', a'; theta-bar_k) - alpha log pi(a'|s')].

    next_quantiles [B, E, N] from the target critics at a' ~ pi(.|s') (Eq. 4 samples a' from
    the target policy phi-bar); next_log_prob [B]; reward, terminated [B] -> target [B, N].
    The minimum is taken per quantile index i over the E critics. With N = 1 this is SAC's
    clipped double-Q soft target. Only ``terminated`` masks the bootstrap: a time-limit
    truncation still bootstraps.
    """
    if next_quantiles.dim() != 3:
        raise ValueError(f"next_quantiles must be [B, E, N]; got {tuple(next_quantiles.shape)}")
    b = next_quantiles.shape[0]
    for name, t in (("next_log_prob", next_log_prob), ("reward", reward),
                    ("terminated", terminated)):
        if t.shape != (b,):
            raise ValueError(f"{name} must be [B={b}]; got {tuple(t.shape)}")
    soft_next = next_quantiles.min(dim=1).values - entropy_coef * next_log_prob.unsqueeze(-1)
    not_done = (1.0 - terminated.to(soft_next.dtype)).unsqueeze(-1)
    return reward.unsqueeze(-1) + gamma * not_done * soft_next


def _check_quantile_loss_inputs(quantiles: Tensor, target: Tensor, taus: Tensor) -> None:
    """ValueError with the shapes unless quantiles [B, E, N], target [B, M], taus [N]."""
    if quantiles.dim() != 3 or target.dim() != 2 or target.shape[0] != quantiles.shape[0]:
        raise ValueError(
            f"quantiles must be [B, E, N] and target [B, M]; got {tuple(quantiles.shape)} and "
            f"{tuple(target.shape)}"
        )
    if taus.shape != (quantiles.shape[-1],):
        raise ValueError(f"taus must be [N={quantiles.shape[-1]}]; got {tuple(taus.shape)}")


def quantile_huber_loss(quantiles: Tensor, target: Tensor, taus: Tensor,
                        kappa: float = 1.0) -> Tensor:
    """Eq. 2 with the Huber threshold kappa (QR-DQN): the sum over the E critics of

        mean_b  sum_j  mean_i  |tau_j - 1{u_ij < 0}| * L_kappa(u_ij) / kappa,
        u_ij = y_i - Z_j(s, a; theta_k),
        L_kappa(u) = u^2 / 2 if |u| <= kappa else kappa (|u| - kappa / 2)

    quantiles [B, E, N] (the online critics), target [B, M] (no gradient flows into it; usually
    M = N), taus [N] the fractions of the predicted quantiles -> scalar.

    Departure from the paper's notation: Eq. 2 writes the fraction index on the target quantile
    (rho_{tau_i} with delta_ij = y_i - Z_j); the quantile-regression loss is only consistent when
    the fraction belongs to the quantile being fitted, so tau_j goes with Z_j, as in QR-DQN.
    """
    _check_quantile_loss_inputs(quantiles, target, taus)
    target = target.detach()
    u = target[:, None, None, :] - quantiles[..., :, None]  # [B, E, N_pred, M]
    abs_u = u.abs()
    huber = torch.where(abs_u <= kappa, 0.5 * u.pow(2), kappa * (abs_u - 0.5 * kappa))
    weight = (taus[:, None] - (u.detach() < 0).to(u.dtype)).abs()
    per = weight * huber / kappa
    return per.mean(dim=-1).sum(dim=-1).mean(dim=0).sum()


class _FusedQuantileHuber(torch.autograd.Function):
    """The forward value and the gradient w.r.t. the quantiles of ``quantile_huber_loss`` in a
    few elementwise passes over the pairwise [B, E, N, M] tensor.

    With u = y_i - Z_j, c = clamp(u, -kappa, kappa) and w = |tau_j - 1{u < 0}|:
    L_kappa(u) = c (u - c / 2) and L_kappa'(u) = c. Since sign(c) = sign(u),
    g = w c = tau_j c + (1 - 2 tau_j) min(c, 0), and

        loss = s sum g (u - c / 2),    dloss / dZ_j = -s sum_i g_ij,    s = 1 / (B M kappa).

    Six elementwise passes (sub, two clamps, mul, addcmul, add) and two reductions, against
    about twenty forward and backward kernels through autograd for the reference.
    """

    @staticmethod
    def forward(ctx: Any, quantiles: Tensor, target: Tensor, taus: Tensor,  # noqa: D102
                kappa: float) -> Tensor:
        b = quantiles.shape[0]
        m = target.shape[1]
        tau = taus[:, None]  # [N, 1]: tau_j along the predicted-quantile axis
        # The critics' [B, E, N] is a transpose of [E, B, N]: made contiguous (a small copy),
        # u is laid out row-major, so the reshapes below are views, not [B, E, N, M] copies.
        quantiles = quantiles.contiguous()
        u = target[:, None, None, :] - quantiles[..., :, None]  # [B, E, N, M]
        c = u.clamp(-kappa, kappa)
        g = u.clamp(-kappa, 0.0).mul_(1.0 - 2.0 * tau).addcmul_(tau, c)  # w c
        scale = 1.0 / (b * m * kappa)
        loss = torch.dot(g.reshape(-1), u.add_(c, alpha=-0.5).reshape(-1)) * scale
        ctx.save_for_backward(g.sum(dim=-1).mul_(-scale))
        return loss

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad_out: Tensor) -> tuple[Tensor | None, ...]:  # noqa: D102
        (grad,) = ctx.saved_tensors
        return grad * grad_out, None, None, None


def fused_quantile_huber_loss(quantiles: Tensor, target: Tensor, taus: Tensor,
                              kappa: float = 1.0) -> Tensor:
    """``quantile_huber_loss`` (Eq. 2) with a hand-derived backward; the same value and
    gradient w.r.t. ``quantiles`` up to float rounding (the sums are reassociated), no gradient
    into ``target`` or ``taus``. Shapes as there. Not twice differentiable.

    DSAC's critic step uses this one (docs/benchmarks.md: the pairwise tensor's elementwise
    kernels were the largest cost of a small update); tests/test_fast_path.py pins it to the
    reference.
    """
    _check_quantile_loss_inputs(quantiles, target, taus)
    return _FusedQuantileHuber.apply(quantiles, target.detach(), taus.detach(), float(kappa))


def mse_critic_loss(q: Tensor, target: Tensor) -> Tensor:
    """SAC's critic loss: sum over critics of 0.5 * mean_b (Q_k(s, a) - y)^2.

    q [B, E, 1] (scalar critics), target [B, 1] -> scalar.
    """
    if q.dim() != 3 or q.shape[-1] != 1 or target.shape != (q.shape[0], 1):
        raise ValueError(f"q must be [B, E, 1] and target [B, 1]; got {tuple(q.shape)} and "
                         f"{tuple(target.shape)}")
    return 0.5 * (q - target.detach().unsqueeze(1)).pow(2).mean(dim=0).sum()


def actor_loss(quantiles: Tensor, log_prob: Tensor, entropy_coef: Tensor | float) -> Tensor:
    """Eqs. 5-6: mean_b [alpha log pi(a|s) - min_k (1/N) sum_i Z_i(s, a; theta_k)].

    quantiles [B, E, N] at a = f(s, eps; phi) (reparameterised), log_prob [B] -> scalar.
    """
    if quantiles.dim() != 3 or log_prob.shape != (quantiles.shape[0],):
        raise ValueError(f"quantiles must be [B, E, N] and log_prob [B]; got "
                         f"{tuple(quantiles.shape)} and {tuple(log_prob.shape)}")
    q = quantiles.mean(dim=-1).min(dim=-1).values
    return (entropy_coef * log_prob - q).mean()


def temperature_loss(log_entropy_coef: Tensor, log_prob: Tensor, target_entropy: float) -> Tensor:
    """SAC v2's temperature loss: -mean_b log(alpha) * (log pi(a|s) + target_entropy).

    Its gradient raises alpha when the policy's entropy is below ``target_entropy``.
    """
    return -(log_entropy_coef * (log_prob.detach() + target_entropy)).mean()
