"""Hand-computed numbers for the pure math of ovde/ovd_math.py and ovde/oac_math.py."""

from __future__ import annotations

import math

import pytest
import torch

from ovde import oac_math
from ovde import ovd_math as ovd

F64 = torch.float64
EPS = 1e-6


def t(*values: float) -> torch.Tensor:
    return torch.tensor(values, dtype=F64)


# -- Eqs. 11-12 -------------------------------------------------------------------------------
def test_quantile_moments_hand_computed():
    # B = 1, E = 2, N = 4.
    #   critic 1: [0, 1, 2, 3]
    #   critic 2: [2, 1, 4, 7]
    # mean over critics, per quantile: [1, 1, 3, 5]  -> mu = 10 / 4 = 2.5            (Eq. 11)
    # population var over critics, per quantile: half-differences [1, 0, 1, 2] squared
    #   = [1, 0, 1, 4]  -> sigma_epi^2 = 6 / 4 = 1.5                                 (Eq. 11)
    # population var over quantiles of [1, 1, 3, 5] around 2.5:
    #   (2.25 + 2.25 + 0.25 + 6.25) / 4 = 11 / 4 = 2.75 = sigma_ale^2                (Eq. 12)
    q = torch.tensor([[[0.0, 1.0, 2.0, 3.0], [2.0, 1.0, 4.0, 7.0]]], dtype=F64)
    mu, s_epi, s_ale = ovd.quantile_moments(q, var_eps=EPS, var_floor="absolute")
    torch.testing.assert_close(mu, t(2.5))
    torch.testing.assert_close(s_epi, t(math.sqrt(1.5 + EPS)))
    torch.testing.assert_close(s_ale, t(math.sqrt(2.75 + EPS)))
    # The relative floor (default): var_eps times the second moment mean_ik Z_ik^2 =
    # (0 + 1 + 4 + 9 + 4 + 1 + 16 + 49) / 8 = 84 / 8 = 10.5.
    rel = 1e-3
    _, s_epi, s_ale = ovd.quantile_moments(q, var_eps=rel)
    torch.testing.assert_close(s_epi, t(math.sqrt(1.5 + 10.5 * rel)))
    torch.testing.assert_close(s_ale, t(math.sqrt(2.75 + 10.5 * rel)))
    # Eq. 14 atoms: min over critics [0, 1, 2, 3]; the "mean" variant (E.8): [1, 1, 3, 5].
    torch.testing.assert_close(ovd.quantile_zpi_atoms(q, True), t(0, 1, 2, 3).unsqueeze(0))
    torch.testing.assert_close(ovd.quantile_zpi_atoms(q, False), t(1, 1, 3, 5).unsqueeze(0))


def test_optimistic_and_pessimistic_means():
    # Eq. 11: 2.5 + 2 * 0.5 = 3.5; Eq. 13: 2.5 - 2 * 0.5 = 1.5; OVDE(M): 2.5.
    mu, s = t(2.5), t(0.5)
    torch.testing.assert_close(ovd.optimistic_mean(mu, s, 2.0), t(3.5))
    torch.testing.assert_close(ovd.gaussian_zpi_mean(mu, s, 2.0, True), t(1.5))
    torch.testing.assert_close(ovd.gaussian_zpi_mean(mu, s, 2.0, False), t(2.5))
    # K = 2 reparameterised samples: 3.5 + 2 * [-1, 0.5] = [1.5, 4.5].
    z = ovd.z_bar_samples(t(3.5), t(2.0), torch.tensor([[-1.0, 0.5]], dtype=F64))
    torch.testing.assert_close(z, torch.tensor([[1.5, 4.5]], dtype=F64))
    assert ovd.z_bar_samples(t(3.5), t(2.0), None).shape == (1, 1)


def test_identical_critics_have_zero_epistemic_up_to_the_guard():
    q = torch.randn(5, 1, 7, dtype=F64, generator=torch.Generator().manual_seed(0))
    q = q.expand(5, 3, 7)
    _, s_epi, _ = ovd.quantile_moments(q, var_eps=EPS, var_floor="absolute")
    torch.testing.assert_close(s_epi, torch.full((5,), math.sqrt(EPS), dtype=F64))
    _, s_epi, _ = ovd.quantile_moments(q, var_eps=EPS)  # relative: sqrt(EPS * mean Z^2)
    torch.testing.assert_close(s_epi, torch.sqrt(EPS * q.square().mean(dim=(1, 2))))


def test_relative_floor_is_finite_on_all_zero_quantiles():
    # The tiny absolute part keeps the square root's gradient finite where Z = 0 everywhere.
    q = torch.zeros(2, 2, 5, dtype=F64, requires_grad=True)
    _, s_epi, s_ale = ovd.quantile_moments(q, var_eps=EPS)
    assert torch.all(s_epi > 0) and torch.all(s_ale > 0)
    (g,) = torch.autograd.grad((s_epi + s_ale).sum(), q)
    assert torch.isfinite(g).all()


def test_moments_reject_wrong_rank():
    with pytest.raises(ValueError, match=r"\(3, 4\)"):
        ovd.quantile_moments(torch.zeros(3, 4), var_eps=EPS)


# -- CDFs --------------------------------------------------------------------------------------
def test_gaussian_cdf_and_pdf_hand_computed():
    # Phi(0) = 0.5; N(1, 2^2) at 3 is Phi(1) = 0.8413447461; Phi(-1.96) = 0.0249978952.
    x = t(0.0, 3.0, -1.96)
    mean, std = t(0.0, 1.0, 0.0), t(1.0, 2.0, 1.0)
    torch.testing.assert_close(ovd.gaussian_cdf(x, mean, std), t(0.5, 0.8413447461, 0.0249978952))
    # pdf: 1/sqrt(2 pi) = 0.3989422804; N(1, 4) at 3: exp(-1/2) / (2 sqrt(2 pi)) = 0.1209853623.
    torch.testing.assert_close(ovd.gaussian_pdf(x[:2], mean[:2], std[:2]),
                               t(0.3989422804, 0.1209853623))


def test_quantile_cdf_hand_computed():
    # atoms (unsorted on purpose) [2, 0, 4, 1] -> sorted [0, 1, 2, 4], N = 4,
    # tau = [1/8, 3/8, 5/8, 7/8]. Tails: first gap 1 -> Phi = 0 at 0 - 1/2 = -0.5;
    # last gap 2 -> Phi = 1 at 4 + 2/2 = 5.
    atoms = torch.tensor([[2.0, 0.0, 4.0, 1.0]], dtype=F64)
    x = torch.tensor([[-1.0, -0.5, -0.25, 0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 4.5, 5.0, 6.0]], dtype=F64)
    expected = [
        0.0,     # below the support
        0.0,     # its left end
        1 / 16,  # halfway from -0.5 (0) to 0 (1/8)
        1 / 8,   # at atom 0: tau_1
        1 / 4,   # halfway between 1/8 and 3/8
        3 / 8,   # atom 1
        5 / 8,   # atom 2
        3 / 4,   # halfway from 2 (5/8) to 4 (7/8)
        7 / 8,   # atom 4
        15 / 16,  # halfway from 4 (7/8) to 5 (1)
        1.0,     # right end of the support
        1.0,     # above it
    ]
    torch.testing.assert_close(ovd.quantile_cdf(x, atoms, 1e-3),
                               torch.tensor([expected], dtype=F64))
    # slopes: (1/8)/(1/2) = 1/4 on [-0.5, 0); 1/4 on [0, 1); (1/4)/2 = 1/8 on [2, 4);
    # (1/8)/1 = 1/8 on [4, 5); 0 outside.
    xp = torch.tensor([[-1.0, -0.25, 0.5, 3.0, 4.5, 6.0]], dtype=F64)
    torch.testing.assert_close(ovd.quantile_pdf(xp, atoms, 1e-3),
                               torch.tensor([[0.0, 0.25, 0.25, 0.125, 0.125, 0.0]], dtype=F64))


def test_quantile_cdf_is_monotone_with_tied_atoms_and_single_atom():
    atoms = torch.tensor([[1.0, 1.0, 1.0, 2.0], [0.5, 0.5, 0.5, 0.5]], dtype=F64)
    x = torch.linspace(-1, 3, 401, dtype=F64).expand(2, 401)
    cdf = ovd.quantile_cdf(x, atoms, 1e-3)
    assert torch.all(cdf.diff(dim=-1) >= -1e-12)
    torch.testing.assert_close(cdf[:, 0], torch.zeros(2, dtype=F64))
    torch.testing.assert_close(cdf[:, -1], torch.ones(2, dtype=F64))
    one = ovd.quantile_cdf(torch.tensor([[0.0, 2.0]], dtype=F64),
                           torch.tensor([[1.0]], dtype=F64), 1e-3)
    torch.testing.assert_close(one, torch.tensor([[0.0, 1.0]], dtype=F64))


def test_quantile_cdf_gradients_match_finite_differences():
    # Differentiable almost everywhere in x and in every atom ("pdf" and "full" need both).
    gen = torch.Generator().manual_seed(3)
    atoms = torch.randn(3, 6, generator=gen, dtype=F64, requires_grad=True)
    x = (torch.randn(3, 2, generator=gen, dtype=F64) * 0.8).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x_, a_: ovd.quantile_cdf(x_, a_, 1e-3), (x, atoms))
    # and the pdf is the slope in x
    (dx,) = torch.autograd.grad(ovd.quantile_cdf(x, atoms, 1e-3).sum(), x)
    torch.testing.assert_close(dx, ovd.quantile_pdf(x.detach(), atoms.detach(), 1e-3))


# -- Eq. 15 and Eq. 9 --------------------------------------------------------------------------
def test_multiplier_m_hand_computed():
    c = 0.5
    # Phi = C: log 1 + 1 = 1.  Phi = C/e: -1 + 1 = 0.  Phi = 0.25: log 0.5 + 1 = 0.3068528194.
    # Phi = 1: log 2 + 1 = 1.6931471806.
    # Phi = 1e-9 clamped to 1e-6: log(2e-6) + 1 = 0.6931471806 - 13.8155105580 + 1 = -12.1223633774
    phi = t(0.5, 0.5 / math.e, 0.25, 1.0, 1e-9)
    torch.testing.assert_close(ovd.exploration_multiplier(phi, c, 1e-6),
                               t(1.0, 0.0, 0.3068528194, 1.6931471806, -12.1223633774))


def test_objective_derivative_is_m():
    # d/dPhi [Phi log(Phi / C)] = log(Phi / C) + 1 = m  (no 1/C factor in the objective).
    phi = t(0.1, 0.3, 0.7, 0.99).requires_grad_(True)
    obj = ovd.exploration_objective(phi, 0.5, 1e-6)
    # at Phi = 1 the objective is log 2
    torch.testing.assert_close(ovd.exploration_objective(t(1.0), 0.5, 1e-6), t(math.log(2.0)))
    (d,) = torch.autograd.grad(obj.sum(), phi)
    torch.testing.assert_close(d, ovd.exploration_multiplier(phi.detach(), 0.5, 1e-6))


# -- OAC ---------------------------------------------------------------------------------------
def test_oac_shift_hand_computed():
    # g = [3, 4], std = [1, 2] -> Sigma = diag(1, 4), delta = 2 -> sqrt(2 delta) = 2.
    # Sigma g = [3, 16]; g^T Sigma g = 9 + 64 = 73; ||g||_Sigma = sqrt(73) = 8.5440037453.
    # shift = 2 * [3, 16] / 8.5440037453 = [0.7022469, 3.7453168].
    # check: shift^T Sigma^-1 shift = 4 * (9 / 1 + 256 / 4) / 73 = 4 = 2 delta.
    shift = oac_math.oac_shift(torch.tensor([[3.0, 4.0]], dtype=F64),
                          torch.tensor([[1.0, 2.0]], dtype=F64), 2.0, eps=0.0)
    torch.testing.assert_close(shift, torch.tensor([[0.7022468832, 3.7453167106]], dtype=F64))
    # the default eps = 1e-5 on the norm scales it by 8.544 / (8.544 + 1e-5)
    torch.testing.assert_close(oac_math.oac_shift(torch.tensor([[3.0, 4.0]], dtype=F64),
                                             torch.tensor([[1.0, 2.0]], dtype=F64), 2.0),
                               shift * 8.5440037453 / (8.5440037453 + 1e-5), rtol=1e-9, atol=0)


def test_oac_shift_has_sigma_inverse_norm_sqrt_2_delta():
    gen = torch.Generator().manual_seed(0)
    g = torch.randn(8, 5, generator=gen, dtype=F64) * 10
    std = torch.rand(8, 5, generator=gen, dtype=F64) + 0.1
    delta = 23.53
    shift = oac_math.oac_shift(g, std, delta, eps=0.0)
    norm = torch.sqrt((shift * shift / std**2).sum(-1))
    torch.testing.assert_close(norm, torch.full((8,), math.sqrt(2 * delta), dtype=F64),
                               rtol=1e-12, atol=0)
    # with the default guard eps the norm is sqrt(2 delta) * n / (n + eps), n = ||g||_Sigma
    n = torch.sqrt((g * g * std**2).sum(-1))
    guarded = oac_math.oac_shift(g, std, delta)
    torch.testing.assert_close(torch.sqrt((guarded * guarded / std**2).sum(-1)),
                               math.sqrt(2 * delta) * n / (n + oac_math.OAC_NORM_EPS),
                               rtol=1e-12, atol=0)
    # zero gradient: zero shift, not NaN
    assert torch.equal(oac_math.oac_shift(torch.zeros(1, 2), torch.ones(1, 2), delta),
                       torch.zeros(1, 2))


def test_oac_upper_bound_hand_computed():
    # Q_1 = mean [0, 1, 2, 3] = 1.5; Q_2 = mean [2, 1, 4, 7] = 3.5; mean 2.5, std |2| / 2 = 1.
    # Q_UB = 2.5 + 4.66 * 1 = 7.16.
    q = torch.tensor([[[0.0, 1.0, 2.0, 3.0], [2.0, 1.0, 4.0, 7.0]]], dtype=F64)
    q_ub, sigma = oac_math.oac_upper_bound(q, 4.66)
    torch.testing.assert_close(q_ub, t(7.16))
    torch.testing.assert_close(sigma, t(1.0))
    # identical critics: std 0 and a finite (zero) gradient of the std term
    same = torch.ones(1, 2, 3, dtype=F64, requires_grad=True)
    q_ub, sigma = oac_math.oac_upper_bound(same, 4.66)
    (d,) = torch.autograd.grad(q_ub.sum(), same)
    assert torch.isfinite(d).all() and sigma.item() == 0.0
    torch.testing.assert_close(d, torch.full_like(same, 1 / 6))  # only the mean: 1 / (E N)


def test_ovd_terms_and_surrogate_reject_unknown_modes():
    q = torch.zeros(1, 2, 3)
    with pytest.raises(ValueError, match="z_pi='nope'"):
        ovd.ovd_terms(q, None, beta=1.0, c=0.5, z_pi="nope")
    terms = ovd.ovd_terms(q, None, beta=1.0, c=0.5)
    with pytest.raises(ValueError, match="ovd_gradient='nope'"):
        ovd.ovd_surrogate(terms, "nope")


def test_quantile_cdf_pdf_shares_the_knots_and_its_cached_masses_stay_differentiable():
    # quantile_cdf / quantile_pdf are the two halves of quantile_cdf_pdf, which builds the
    # knots once; the segment masses are cached per (N, dtype, device), so the cache must not
    # hand an inference-mode tensor to autograd when it was first filled inside the loop's
    # inference_mode (autograd cannot save inference tensors for backward).
    ovd._segment_masses.cache_clear()
    gen = torch.Generator().manual_seed(5)
    atoms = torch.randn(2, 7, generator=gen, dtype=F64)
    x = torch.randn(2, 3, generator=gen, dtype=F64)
    with torch.inference_mode():
        cdf_inf, pdf_inf = ovd.quantile_cdf_pdf(x, atoms, 1e-3)
    mass = ovd._segment_masses(7, F64, atoms.device)
    assert not mass.is_inference()
    torch.testing.assert_close(mass, torch.tensor([1 / 14] + [1 / 7] * 6 + [1 / 14], dtype=F64))
    cdf_only, none = ovd.quantile_cdf_pdf(x, atoms, 1e-3, pdf=False)
    assert none is None
    assert torch.equal(cdf_only, cdf_inf) and torch.equal(ovd.quantile_pdf(x, atoms, 1e-3), pdf_inf)
    xg, ag = x.clone().requires_grad_(True), atoms.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x_, a_: ovd.quantile_cdf(x_, a_, 1e-3), (xg, ag))


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
@pytest.mark.parametrize("mode", ["paper", "pdf"])
def test_z_bar_cotangent_is_autograds_gradient_of_the_surrogate(mode, z_pi, k):
    # The explorer back-propagates this hand-derived d surrogate / dZ through the critic
    # instead of the graph of Eqs. 10-15; it must be that graph's gradient.
    gen = torch.Generator().manual_seed(7)
    q = (torch.randn(3, 2, 5, generator=gen, dtype=F64) * 2.0).requires_grad_(True)
    noise = torch.randn(3, k, generator=gen, dtype=F64) if k > 1 else None
    kw = {"beta": 0.7, "c": 0.9, "z_pi": z_pi, "phi_min": 1e-6, "var_eps": 1e-6}
    terms = ovd.ovd_terms(q, noise, **kw)
    (expected,) = torch.autograd.grad(ovd.ovd_surrogate(terms, mode).sum(), q)
    with torch.no_grad():
        t0 = ovd.ovd_terms(q.detach(), noise, **kw)
        got = ovd.z_bar_cotangent(q.detach(), t0, noise, kw["beta"],
                                  ovd.surrogate_weights(t0, mode))
    assert expected.abs().max() > 1e-3
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-14)


def test_surrogate_weights_refuses_the_full_gradient():
    terms = ovd.ovd_terms(torch.randn(2, 2, 3, dtype=F64), None, beta=1.0, c=1.0)
    with pytest.raises(ValueError, match="full"):
        ovd.surrogate_weights(terms, "full")
