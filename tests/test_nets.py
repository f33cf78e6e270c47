"""The batched ensemble equals separate MLPs; the tanh-Gaussian log-probability is right."""

import math

import pytest
import torch

from ovde.nets import EnsembleMLP, QuantileCritics, TanhGaussianActor, tanh_gaussian_sample


def test_ensemble_equals_per_member_linear_layers():
    gen = torch.Generator().manual_seed(0)
    net = EnsembleMLP(3, 5, (7, 6), 4, gen)
    x = torch.randn(9, 5, generator=gen)
    out = net(x)
    assert out.shape == (3, 9, 4)
    for k in range(3):
        h = x
        for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
            h = h @ w[k] + b[k]
            if i < len(net.weights) - 1:
                h = torch.relu(h)
        assert torch.allclose(out[k], h, atol=1e-6)


def test_critics_shape_and_errors():
    c = QuantileCritics(3, 2, (8,), n_critics=2, n_quantiles=5)
    assert c(torch.zeros(4, 3), torch.zeros(4, 2)).shape == (4, 2, 5)
    with pytest.raises(ValueError, match=r"\(4, 1\)"):
        c(torch.zeros(4, 3), torch.zeros(4, 1))


def test_detached_critics_build_no_weight_gradients():
    c = QuantileCritics(3, 2, (8,), n_critics=2, n_quantiles=5)
    a = torch.zeros(4, 2, requires_grad=True)
    c(torch.randn(4, 3), a, detached=True).sum().backward()
    assert a.grad is not None
    assert all(p.grad is None for p in c.parameters())


def test_actor_outputs_and_log_prob_match_torch_distributions():
    # Seeded (the global RNG made this depend on test order), and the reference computed in
    # float64: the textbook log(1 - tanh(u)^2) loses digits in float32 once |u| is a few
    # units, which is why the code uses the stable softplus form.
    gen = torch.Generator().manual_seed(0)
    actor = TanhGaussianActor(3, 2, (8,), gen)
    mean, std = actor(torch.randn(5, 3, generator=gen))
    assert mean.shape == std.shape == (5, 2) and (std > 0).all()
    noise = torch.randn(5, 2, generator=gen) * 3  # some |u| of several units
    action, log_prob = tanh_gaussian_sample(mean, std, noise)
    m64, s64, n64 = mean.double(), std.double(), noise.double()
    u = m64 + s64 * n64
    base = torch.distributions.Normal(m64, s64)
    expected = (base.log_prob(u) - torch.log(1 - torch.tanh(u) ** 2)).sum(-1)
    assert torch.allclose(action.double(), torch.tanh(u), atol=1e-6)
    assert torch.allclose(log_prob.double(), expected, atol=1e-4)
    # Standard normal at 0 in 1-d: log N(0) = -0.5 log(2 pi); tanh'(0) = 1.
    _, lp = tanh_gaussian_sample(torch.zeros(1, 1), torch.ones(1, 1), torch.zeros(1, 1))
    assert lp.item() == pytest.approx(-0.5 * math.log(2 * math.pi), abs=1e-6)


@pytest.mark.parametrize("b", [1, 7])
def test_action_grad_forward_is_detached_forward_with_one_graph_node(b):
    # The explorers' critic: the same quantiles and the same input gradient, bit for bit, as
    # forward(detached=True) through autograd, no weight gradient, and one graph node.
    gen = torch.Generator().manual_seed(1)
    c = QuantileCritics(3, 2, (16, 8), n_critics=2, n_quantiles=5, generator=gen)
    obs = torch.randn(b, 3, generator=gen)
    cot = torch.randn(b, 2, 5, generator=gen)
    a1 = torch.randn(b, 2, generator=gen).requires_grad_(True)
    a2 = a1.detach().clone().requires_grad_(True)
    ref = c(obs, a1, detached=True)
    fast = c.action_grad_forward(obs, a2)
    assert torch.equal(ref, fast)
    (g_ref,) = torch.autograd.grad(ref, a1, cot)
    (g_fast,) = torch.autograd.grad(fast, a2, cot)
    assert torch.equal(g_ref, g_fast) and g_fast.abs().max() > 0
    assert all(p.grad is None for p in c.parameters())
    assert type(fast.grad_fn).__name__ == "TransposeBackward0"
    assert "_InputGradMLP" in type(fast.grad_fn.next_functions[0][0]).__name__
    with pytest.raises(ValueError, match=r"\(4, 1\)"):
        c.action_grad_forward(torch.zeros(4, 3), torch.zeros(4, 1))


def test_action_grad_forward_matches_finite_differences_in_float64():
    c = QuantileCritics(3, 2, (6,), n_critics=2, n_quantiles=4,
                        generator=torch.Generator().manual_seed(2)).double()
    obs = torch.randn(3, 3, dtype=torch.float64, requires_grad=True)
    a = torch.randn(3, 2, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(c.action_grad_forward, (obs, a))
