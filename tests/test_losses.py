"""Hand-computed values of the pure losses (arithmetic in the comments)."""

import math

import pytest
import torch

from ovde import losses


def test_quantile_midpoints():
    # tau_i = (2i - 1) / (2N), N = 4: 1/8, 3/8, 5/8, 7/8
    assert torch.allclose(losses.quantile_midpoints(4), torch.tensor([0.125, 0.375, 0.625, 0.875]))
    with pytest.raises(ValueError, match="n_quantiles=1"):
        losses.quantile_midpoints(1)


def test_soft_quantile_target_per_quantile_min():
    # Two critics, N = 3. Per-quantile min: min(1, 2) = 1, min(5, 3) = 3, min(4, 6) = 4.
    next_q = torch.tensor([[[1.0, 5.0, 4.0], [2.0, 3.0, 6.0]]])
    # y_i = r + gamma (1 - d) (min_k Z_i - alpha log pi) with r = 1, gamma = 0.5, alpha = 0.2,
    # log pi = -1: y = 1 + 0.5 * ([1, 3, 4] + 0.2) = [1.6, 2.6, 3.1]
    y = losses.soft_quantile_target(next_q, torch.tensor([-1.0]), torch.tensor([1.0]),
                                    torch.tensor([0.0]), gamma=0.5, entropy_coef=0.2)
    assert torch.allclose(y, torch.tensor([[1.6, 2.6, 3.1]]))
    # Terminal: only the reward remains.
    y_term = losses.soft_quantile_target(next_q, torch.tensor([-1.0]), torch.tensor([1.0]),
                                         torch.tensor([1.0]), gamma=0.5, entropy_coef=0.2)
    assert torch.allclose(y_term, torch.ones(1, 3))


def test_soft_target_is_clipped_double_q_for_one_quantile():
    # N = 1: min(3, 2) = 2; y = 0 + 0.9 * (2 - 0.1 * 0.5) = 1.755
    y = losses.soft_quantile_target(torch.tensor([[[3.0], [2.0]]]), torch.tensor([0.5]),
                                    torch.tensor([0.0]), torch.tensor([0.0]), 0.9, 0.1)
    assert torch.allclose(y, torch.tensor([[1.755]]))


def test_quantile_huber_loss_hand_computed():
    # One critic, N = 2 predicted quantiles Z = [0, 1] at tau = [0.25, 0.75]; target y = [0.5, 3].
    # u_ij = y_i - Z_j:
    #   j = 0 (tau 0.25): u = [0.5, 3.0]  both >= 0, weight 0.25
    #      huber(0.5) = 0.125, huber(3) = 3 - 0.5 = 2.5
    #      -> mean_i 0.25 * (0.125 + 2.5) / 2 = 0.328125
    #   j = 1 (tau 0.75): u = [-0.5, 2.0]; weights |0.75 - 1| = 0.25 and 0.75
    #      huber(-0.5) = 0.125, huber(2) = 1.5
    #      -> mean_i (0.25 * 0.125 + 0.75 * 1.5) / 2 = 0.578125
    # sum_j = 0.90625
    z = torch.tensor([[[0.0, 1.0]]])
    y = torch.tensor([[0.5, 3.0]])
    loss = losses.quantile_huber_loss(z, y, torch.tensor([0.25, 0.75]), kappa=1.0)
    assert math.isclose(loss.item(), 0.90625, rel_tol=1e-6)


def test_quantile_huber_loss_sums_critics_and_averages_batch():
    z = torch.randn(5, 2, 4)
    y = torch.randn(5, 4)
    taus = losses.quantile_midpoints(4)
    total = losses.quantile_huber_loss(z, y, taus)
    per_critic = sum(losses.quantile_huber_loss(z[:, k:k + 1], y, taus) for k in range(2))
    assert torch.allclose(total, per_critic)
    one = [losses.quantile_huber_loss(z[b:b + 1], y[b:b + 1], taus) for b in range(5)]
    assert torch.allclose(total, torch.stack(one).mean())


def test_quantile_huber_gradient_is_zero_at_the_quantiles():
    # For many targets, the loss is minimised when each Z_j sits at the tau_j sample quantile.
    gen = torch.Generator().manual_seed(0)
    y = torch.randn(1, 4001, generator=gen, dtype=torch.float64)
    taus = losses.quantile_midpoints(4, dtype=torch.float64)
    z = torch.quantile(y[0], taus).reshape(1, 1, 4).requires_grad_(True)
    # Small kappa makes the Huber loss nearly the pure quantile loss of Eq. 2.
    losses.quantile_huber_loss(z, y, taus, kappa=1e-3).backward()
    assert z.grad.abs().max() < 2e-3


def test_quantile_huber_no_gradient_into_target():
    y = torch.randn(3, 4, requires_grad=True)
    z = torch.randn(3, 2, 4, requires_grad=True)
    losses.quantile_huber_loss(z, y, losses.quantile_midpoints(4)).backward()
    assert y.grad is None and z.grad is not None


def test_mse_and_actor_and_temperature_losses():
    # MSE: critics 1 and 3 against y = 2: 0.5 * (1 + 1) = 1
    assert losses.mse_critic_loss(torch.tensor([[[1.0], [3.0]]]), torch.tensor([[2.0]])).item() \
        == pytest.approx(1.0)
    # Actor: Q_k = mean_i Z: critic 0 -> 2, critic 1 -> 3; min = 2; 0.5 * (-1) - 2 = -2.5
    q = torch.tensor([[[1.0, 3.0], [2.0, 4.0]]])
    assert losses.actor_loss(q, torch.tensor([-1.0]), 0.5).item() == pytest.approx(-2.5)
    # Temperature: -(log alpha) * (log pi + target) = -(0.1) * (-1 + -2) = 0.3
    assert losses.temperature_loss(torch.tensor(0.1), torch.tensor([-1.0]), -2.0).item() \
        == pytest.approx(0.3)


@pytest.mark.parametrize("fn,args,match", [
    (losses.quantile_huber_loss, (torch.zeros(2, 4), torch.zeros(2, 4), torch.zeros(4)),
     r"\[B, E, N\]"),
    (losses.quantile_huber_loss, (torch.zeros(2, 2, 4), torch.zeros(2, 4), torch.zeros(3)), "taus"),
    (losses.soft_quantile_target, (torch.zeros(2, 2, 4), torch.zeros(3), torch.zeros(2),
                                   torch.zeros(2), 0.9, 0.1), "next_log_prob"),
    (losses.actor_loss, (torch.zeros(2, 2, 4), torch.zeros(3), 0.1), "log_prob"),
])
def test_shape_errors_print_shapes(fn, args, match):
    with pytest.raises(ValueError, match=match):
        fn(*args)
