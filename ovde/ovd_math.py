"""Pure math of OVD-Explorer (Eqs. 9-17, 22-23); OAC's shift is in ``ovde.oac_math``.

Every function takes tensors and returns tensors: no state, no modules, no optimiser, no global
randomness. Shapes use B (states), E (critics), N (quantiles per critic), K (z-bar samples per
state) and A (action dimensions). The explorer in ``ovde/explorers/ovd.py`` only wires these
functions to a critic and takes one gradient.

Conventions fixed here (docs/explorers.md gives the reasons):

* Variances are population variances (divide by E and by N, not E - 1 or N - 1). For E = 2 the
  epistemic standard deviation of one quantile is then |Z_i1 - Z_i2| / 2, the same convention
  as OAC's std over its two critics.
* Standard deviations are ``sqrt(var + floor)``: smooth everywhere and with a finite gradient
  at var = 0 (identical critics, a scalar critic with N = 1). The floor is relative by default,
  ``var_eps * mean_ik Z_ik^2`` (``variance_floor``), so that scaling every quantile by c scales
  every standard deviation by c and leaves the "pdf" and "full" shifts unchanged; ovde 0.1's
  absolute floor ``var_eps`` is ``var_floor="absolute"`` (docs/explorers.md, "Scale").
* The quantile Z^pi (Eq. 14) has a piecewise-linear CDF through (z_(i), tau_i), tau_i =
  (2i - 1) / (2N), extended linearly to 0 and 1 half a spacing outside the end atoms.
* The Eq. 9 objective is returned without its constant factor 1 / C, so that its derivative
  with respect to Phi is exactly m = log(Phi / C) + 1 of Eq. 15.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import torch
from torch import Tensor

_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)

# -- Eqs. 11-12: moments of the ensemble of quantile critics -----------------------------------
class Moments(NamedTuple):
    mu: Tensor
    """[B] Eq. 11: mean over critics and quantiles, the Q estimate."""
    sigma_epistemic: Tensor
    """[B] Eq. 11: sqrt(mean_i var_k Z_ik + var_eps)."""
    sigma_aleatoric: Tensor
    """[B] Eq. 12: sqrt(var_i mean_k Z_ik + var_eps)."""


VAR_FLOORS = ("relative", "absolute")


def variance_floor(quantiles: Tensor, var_eps: float, var_floor: str = "relative") -> Tensor:
    """[B] the amount added to each variance of ``quantile_moments`` before its square root.

    * "relative": var_eps * mean_ik Z_ik^2 + tiny, with the second moment detached (the floor is
      a constant of every gradient) and tiny = ``torch.finfo(dtype).tiny`` so that all-zero
      quantiles still give a finite gradient. Scaling every Z_ik by c scales it by c^2 (up to
      tiny), so every standard deviation scales by c: the floor has no scale of its own.
    * "absolute": var_eps, in squared return units (ovde 0.1). At var_eps = 1e-6 it is a floor
      of 1e-3 on every standard deviation, as large as GridChaos's epistemic spread before the
      first reward (docs/explorers.md, "Scale").

    Args:
        quantiles: [B, E, N]. var_eps: > 0. var_floor: "relative" or "absolute".
    """
    if var_floor == "relative":
        second_moment = quantiles.detach().square().mean(dim=(1, 2))
        return second_moment * var_eps + torch.finfo(quantiles.dtype).tiny
    if var_floor == "absolute":
        return torch.full(quantiles.shape[:1], var_eps, dtype=quantiles.dtype,
                          device=quantiles.device)
    raise ValueError(f"var_floor={var_floor!r}: must be one of {', '.join(VAR_FLOORS)}")


def quantile_moments(quantiles: Tensor, var_eps: float, var_floor: str = "relative") -> Moments:
    """Eqs. 11-12: mu, sigma_epistemic and sigma_aleatoric of an ensemble of quantile critics.

    mu = mean_i mean_k Z_ik;  sigma_epi^2 = mean_i var_k Z_ik;  sigma_ale^2 = var_i mean_k Z_ik,
    with population variances (1/E over critics k, 1/N over quantiles i) and standard
    deviations sqrt(var + floor), floor = ``variance_floor(quantiles, var_eps, var_floor)``.

    Args:
        quantiles: [B, E, N] quantile values Z_ik (k the critic, i the quantile).
        var_eps: > 0, the floor's coefficient. var_floor: "relative" (default) or "absolute".

    Returns:
        Moments(mu [B], sigma_epistemic [B], sigma_aleatoric [B]).
    """
    if quantiles.dim() != 3:
        raise ValueError(f"quantiles must be [B, E, N]; got {tuple(quantiles.shape)}")
    mean_over_critics = quantiles.mean(dim=1)  # [B, N]: mean_k Z_ik
    mu = mean_over_critics.mean(dim=-1)
    var_epi = quantiles.var(dim=1, correction=0).mean(dim=-1)
    var_ale = mean_over_critics.var(dim=-1, correction=0)
    floor = variance_floor(quantiles, var_eps, var_floor)
    return Moments(mu, torch.sqrt(var_epi + floor), torch.sqrt(var_ale + floor))


# -- Eqs. 10-11: the optimistic value distribution Z-bar ---------------------------------------
def optimistic_mean(mu: Tensor, sigma_epistemic: Tensor, beta: float) -> Tensor:
    """Eq. 11: mu_Zbar = mu + beta * sigma_epistemic. Z-bar ~ N(mu_Zbar, sigma_aleatoric^2)
    (Eq. 10). Shapes: [B] -> [B]."""
    return mu + beta * sigma_epistemic


def z_bar_samples(mu_zbar: Tensor, sigma_aleatoric: Tensor, noise: Tensor | None) -> Tensor:
    """z-bar of Eq. 15/17: K samples of Z-bar per state.

    ``noise is None`` (K = 1): z-bar is the mean mu_Zbar (the choice of Section 3.3).
    Otherwise the reparameterised samples z_k = mu_Zbar + sigma_aleatoric * noise_k, so that
    d z_k / da also flows through sigma_aleatoric.

    Args:
        mu_zbar: [B]; sigma_aleatoric: [B]; noise: [B, K] standard-normal draws, or None.

    Returns:
        [B, K] (K = 1 when noise is None).
    """
    if noise is None:
        return mu_zbar.unsqueeze(-1)
    if noise.dim() != 2 or noise.shape[0] != mu_zbar.shape[0]:
        raise ValueError(f"noise must be [B={mu_zbar.shape[0]}, K]; got {tuple(noise.shape)}")
    return mu_zbar.unsqueeze(-1) + sigma_aleatoric.unsqueeze(-1) * noise


# -- Eqs. 13-14: the value distribution Z^pi of the policy --------------------------------------
def gaussian_zpi_mean(mu: Tensor, sigma_epistemic: Tensor, beta: float,
                      pessimistic: bool = True) -> Tensor:
    """Eq. 13: the mean of the Gaussian Z^pi ~ N(mu_Zpi, sigma_aleatoric^2).

    pessimistic=True: mu - beta * sigma_epistemic (Eq. 13). False: mu, the OVDE(M) /
    OVDE_G(mean) variant of Appendix E.4 and E.8. Shapes: [B] -> [B].
    """
    return mu - beta * sigma_epistemic if pessimistic else mu


def quantile_zpi_atoms(quantiles: Tensor, pessimistic: bool = True) -> Tensor:
    """Eq. 14: the atoms of the uniform Z^pi over N values.

    pessimistic=True: z_i = min_k Z_ik (Eq. 14). False: z_i = mean_k Z_ik, the OVDE_Q(mean)
    variant of Appendix E.8. Shapes: [B, E, N] -> [B, N].
    """
    return quantiles.min(dim=1).values if pessimistic else quantiles.mean(dim=1)


# -- CDFs and pdfs of Z^pi ----------------------------------------------------------------------
def gaussian_cdf(x: Tensor, mean: Tensor, std: Tensor) -> Tensor:
    """Phi of N(mean, std^2) at x: 0.5 * (1 + erf((x - mean) / (std * sqrt 2))). Broadcasts."""
    return 0.5 * (1.0 + torch.erf((x - mean) / (std * _SQRT2)))


def gaussian_pdf(x: Tensor, mean: Tensor, std: Tensor) -> Tensor:
    """phi of N(mean, std^2) at x, the slope of ``gaussian_cdf`` in x. Broadcasts."""
    t = (x - mean) / std
    return torch.exp(-0.5 * t * t) * _INV_SQRT_2PI / std


def _build_segment_masses(n: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    """[N+1] the masses of the CDF's segments: 1/(2N), 1/N, ..., 1/N, 1/(2N)."""
    mass = torch.full((n + 1,), 1.0 / n, dtype=dtype, device=device)
    mass[0] = mass[-1] = 0.5 / n
    return mass


@functools.lru_cache(maxsize=32)
def _segment_masses(n: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    """``_build_segment_masses``, built once per (N, dtype, device) (its two item assignments
    cost ~40 us per eager explorer call); callers must not modify it. Made outside inference
    mode so that autograd may save it."""
    with torch.inference_mode(False):
        return _build_segment_masses(n, dtype, device)


def _quantile_cdf_knots(atoms: Tensor,
                        min_spacing: float | Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Left knots [B, N+1], widths [B, N+1] and masses [N+1] of the piecewise-linear CDF."""
    n = atoms.shape[-1]
    z = torch.sort(atoms, dim=-1).values  # differentiable: the gradient follows the permutation
    if n >= 2:
        lo_gap = z[:, 1:2] - z[:, 0:1]
        hi_gap = z[:, -1:] - z[:, -2:-1]
    else:
        lo_gap = hi_gap = torch.zeros_like(z)
    knots = torch.cat([z[:, :1] - 0.5 * lo_gap, z, z[:, -1:] + 0.5 * hi_gap], dim=-1)  # [B, N+2]
    widths = knots[:, 1:] - knots[:, :-1]
    if isinstance(min_spacing, Tensor):  # [B]: one floor per state
        widths = torch.maximum(widths, min_spacing.unsqueeze(-1))
    else:
        widths = widths.clamp_min(min_spacing)
    # CDF values at the knots: 0, tau_1, ..., tau_N, 1 with tau_i = (2i - 1) / (2N); the mass of
    # each segment is their difference: 1/(2N), 1/N, ..., 1/N, 1/(2N).
    masses = _build_segment_masses if torch.compiler.is_compiling() else _segment_masses
    return knots[:, :-1], widths, masses(n, atoms.dtype, atoms.device)


def quantile_cdf(x: Tensor, atoms: Tensor, min_spacing: float | Tensor) -> Tensor:
    """Phi of the quantile Z^pi (Eq. 14) made continuous: piecewise-linear interpolation.

    With sorted atoms z_(1) <= ... <= z_(N) and tau_i = (2i - 1) / (2N), Phi(z_(i)) = tau_i and
    Phi is linear between neighbouring atoms. Below z_(1) the first segment's slope continues
    down to Phi = 0 at z_(1) - (z_(2) - z_(1)) / 2; above z_(N) the last one continues up to
    Phi = 1 at z_(N) + (z_(N) - z_(N-1)) / 2; Phi is 0 and 1 beyond. This is the CDF of a
    proper distribution (density 1/(N * spacing) on each segment, total mass 1), continuous,
    and differentiable almost everywhere in x and in every atom. Segments narrower than
    ``min_spacing`` (tied atoms) are widened to it, which keeps Phi monotone and the slope
    finite.

    Computed as a sum of clamped ramps, Phi(x) = sum_j mass_j * clamp((x - l_j) / w_j, 0, 1),
    over the N + 1 segments j with left knot l_j, width w_j and mass 1/N (1/(2N) at the ends).

    Args:
        x: [B, K] points. atoms: [B, N] (any order). min_spacing: > 0, a float or [B].

    Returns:
        [B, K] values in [0, 1] (up to float rounding of the summed masses, ~1e-7 in float32).
    """
    return quantile_cdf_pdf(x, atoms, min_spacing, pdf=False)[0]


def quantile_pdf(x: Tensor, atoms: Tensor, min_spacing: float | Tensor) -> Tensor:
    """The slope of ``quantile_cdf`` in x: mass_j / w_j on the segment j that holds x, 0 outside
    the support. Shapes as ``quantile_cdf``: x [B, K], atoms [B, N] -> [B, K]."""
    pdf = quantile_cdf_pdf(x, atoms, min_spacing)[1]
    assert pdf is not None
    return pdf


def quantile_cdf_pdf(x: Tensor, atoms: Tensor, min_spacing: float | Tensor,
                     pdf: bool = True) -> tuple[Tensor, Tensor | None]:
    """(``quantile_cdf``, ``quantile_pdf``) from one computation of the knots (the sort, the
    cat and the [B, K, N+1] offsets are shared; the same kernels, so the same numbers as the
    two functions). ``pdf=False`` skips the pdf and returns None in its place.
    Shapes as ``quantile_cdf``."""
    left, widths, mass = _quantile_cdf_knots(atoms, min_spacing)
    d = x.unsqueeze(-1) - left.unsqueeze(1)  # [B, K, N+1]
    w = widths.unsqueeze(1)
    cdf = ((d / w).clamp(0.0, 1.0) * mass).sum(dim=-1)
    if not pdf:
        return cdf, None
    inside = (d >= 0) & (d < w)
    return cdf, (inside.to(x.dtype) * mass / w).sum(dim=-1)


# -- Eqs. 9, 15, 23: the objective and its multipliers ------------------------------------------
def exploration_multiplier(phi: Tensor, c: float, phi_min: float) -> Tensor:
    """Eq. 15: m = log(max(Phi, phi_min) / C) + 1. Elementwise.

    m < 0 when Phi < C / e; the paper's formula is kept (the shift then points away from higher
    z-bar). m is d/dPhi of the Eq. 9 objective Phi * log(Phi / C).
    """
    return torch.log(phi.clamp_min(phi_min) / c) + 1.0


def exploration_objective(phi: Tensor, c: float, phi_min: float) -> Tensor:
    """Eq. 9 per state and z-bar sample, without the constant 1 / C: Phi * log(Phi / C), with
    Phi clamped to >= phi_min first. Its derivative in Phi is ``exploration_multiplier`` wherever
    Phi > phi_min (and 0 below it). Elementwise."""
    p = phi.clamp_min(phi_min)
    return p * torch.log(p / c)


class OVDTerms(NamedTuple):
    """Every quantity of Algorithm 1 for a batch of states."""

    mu: Tensor
    """[B] Eq. 11."""
    sigma_epistemic: Tensor
    """[B] Eq. 11."""
    sigma_aleatoric: Tensor
    """[B] Eq. 12."""
    z_bar: Tensor
    """[B, K] samples (or the mean) of Z-bar, Eqs. 10-11."""
    phi: Tensor
    """[B, K] Phi_{Z^pi}(z_bar), Eq. 13 or 14."""
    pdf: Tensor
    """[B, K] phi_{Z^pi}(z_bar), the pdf factor of Eq. 23."""
    m: Tensor
    """[B, K] Eq. 15."""
    objective: Tensor
    """[B, K] Eq. 9 without 1 / C."""
    pdf_at_mean: Tensor
    """[B, 1] phi_{Z^pi} at z_bar = mu_Zbar (the same as ``pdf`` when K = 1)."""
    m_at_mean: Tensor
    """[B, 1] m of Eq. 17, at z_bar = mu_Zbar (the same as ``m`` when K = 1)."""


def ovd_terms(quantiles: Tensor, noise: Tensor | None, *, beta: float, c: float,
              z_pi: str = "gaussian", pessimistic: bool = True, phi_min: float = 1e-6,
              var_eps: float = 1e-12, var_floor: str = "relative") -> OVDTerms:
    """Algorithm 1, lines 2-3 and the pieces of line 4, at one action per state.

    Args:
        quantiles: [B, E, N] the critics' quantiles at the action.
        noise: [B, K] standard-normal draws for K > 1 z-bar samples, or None for K = 1.
        beta, c, z_pi, pessimistic, phi_min, var_eps, var_floor: as in ``OVDConfig``. The
            quantile CDF's minimum segment width is the square root of the variance floor
            (``variance_floor``), the same floor as the standard deviations'.

    Returns:
        OVDTerms; everything is differentiable w.r.t. ``quantiles``.
    """
    mom = quantile_moments(quantiles, var_eps, var_floor)
    mu_zbar = optimistic_mean(mom.mu, mom.sigma_epistemic, beta)
    z_bar = z_bar_samples(mu_zbar, mom.sigma_aleatoric, noise)
    at = z_bar if noise is None else torch.cat([mu_zbar.unsqueeze(-1), z_bar], dim=-1)
    if z_pi == "gaussian":
        mean = gaussian_zpi_mean(mom.mu, mom.sigma_epistemic, beta, pessimistic).unsqueeze(-1)
        std = mom.sigma_aleatoric.unsqueeze(-1)
        phi, pdf = gaussian_cdf(at, mean, std), gaussian_pdf(at, mean, std)
    elif z_pi == "quantile":
        atoms = quantile_zpi_atoms(quantiles, pessimistic)
        spacing: float | Tensor
        if var_floor == "absolute":
            spacing = math.sqrt(var_eps)
        else:
            spacing = torch.sqrt(variance_floor(quantiles, var_eps, var_floor))
        phi, pdf = quantile_cdf_pdf(at, atoms, spacing)  # type: ignore[assignment]
    else:
        raise ValueError(f"z_pi={z_pi!r}: must be 'gaussian' or 'quantile'")
    m = exploration_multiplier(phi, c, phi_min)
    if noise is None:
        return OVDTerms(mom.mu, mom.sigma_epistemic, mom.sigma_aleatoric, z_bar, phi, pdf, m,
                        exploration_objective(phi, c, phi_min), pdf, m)
    phi_k = phi[:, 1:]
    return OVDTerms(mom.mu, mom.sigma_epistemic, mom.sigma_aleatoric, z_bar, phi_k,
                    pdf[:, 1:], m[:, 1:], exploration_objective(phi_k, c, phi_min),
                    pdf[:, :1], m[:, :1])


K_FORMS = ("eq17", "eq15")


def ovd_surrogate(terms: OVDTerms, ovd_gradient: str, k_form: str = "eq17") -> Tensor:
    """[B] a scalar per state whose gradient w.r.t. the action is the mean-shift direction g.

    * "paper" (Eq. 17): stop_grad(m) * mean_k z_bar_k with m at z_bar = mu_Zbar, outside the
      average, as Eq. 17 prints it (``k_form="eq17"``); ``k_form="eq15"`` keeps m_k inside,
      mean_k stop_grad(m_k) z_bar_k, the sample estimate of Eq. 15's expectation (ovde 0.1's
      form). For K = 1 the two are the same.
    * "pdf" (Eqs. 22-23): the same with the weight pdf * m (Z^pi held fixed).
    * "full": mean_k of the Eq. 9 objective Phi_{Z^pi(a)}(z_bar_k(a)) log(Phi / C) (the sample
      estimate of Eq. 21); its gradient also flows through Z^pi's dependence on the action.
      ``k_form`` does not apply.
    """
    if ovd_gradient == "full":
        return terms.objective.mean(dim=-1)
    if ovd_gradient in ("paper", "pdf"):
        return (surrogate_weights(terms, ovd_gradient, k_form) * terms.z_bar).mean(dim=-1)
    raise ValueError(f"ovd_gradient={ovd_gradient!r}: must be 'paper', 'pdf' or 'full'")


def surrogate_weights(terms: OVDTerms, ovd_gradient: str, k_form: str = "eq17") -> Tensor:
    """[B, K] the factor held constant in front of z_bar_k by the "paper" (m) and "pdf"
    (pdf * m) surrogates of ``ovd_surrogate``; detached. ``k_form="eq17"``: one weight per
    state, at z_bar = mu_Zbar, repeated over k; "eq15": the weight at each sample."""
    if k_form == "eq17":
        m, pdf = terms.m_at_mean, terms.pdf_at_mean
    elif k_form == "eq15":
        m, pdf = terms.m, terms.pdf
    else:
        raise ValueError(f"k_form={k_form!r}: must be one of {', '.join(K_FORMS)}")
    if ovd_gradient == "paper":
        w = m
    elif ovd_gradient == "pdf":
        w = pdf * m
    else:
        raise ValueError(
            f"ovd_gradient={ovd_gradient!r}: only 'paper' and 'pdf' hold a weight fixed")
    return w.detach().expand_as(terms.z_bar)


def trust_region_shift(grad: Tensor, std: Tensor, radius: float) -> Tensor:
    """[B, A] the shift of length ``radius`` in the policy's Sigma_T^-1 metric along ``grad``:
    radius * Sigma g / sqrt(g^T Sigma g), Sigma = diag(std^2); 0 where g = 0.

    The maximiser of g^T d subject to d^T Sigma^-1 d <= radius^2, the linearised trust-region
    step that OAC derives for its own direction (Ciosek et al. 2019, with radius = sqrt(2
    delta)); here applied to the OVD direction. Not in the OVD-Explorer paper (ovde's
    ``ovd.step = "trust_region"``, docs/explorers.md). It depends on g only through its
    direction, so it has no scale: ||shift / std||_2 = radius whenever g != 0.

    Args:
        grad: [B, A]. std: [B, A] the policy's pre-tanh std (> 0). radius: >= 0.
    """
    if grad.shape != std.shape:
        raise ValueError(f"grad and std must match; got {tuple(grad.shape)}, {tuple(std.shape)}")
    sigma = std * std
    norm = torch.sqrt((grad * grad * sigma).sum(dim=-1, keepdim=True))
    safe = torch.where(norm > 0, norm, torch.ones_like(norm))
    return torch.where(norm > 0, radius * sigma * grad / safe, torch.zeros_like(grad))


def shift_in_std(shift: Tensor, std: Tensor) -> Tensor:
    """[B] ||shift / std||_2, the shift's length in units of the policy's std (its Sigma_T^-1
    norm). Shapes: shift, std [B, A]."""
    return (shift / std).norm(dim=-1)


def z_bar_cotangent(quantiles: Tensor, terms: OVDTerms, noise: Tensor | None, beta: float,
                    weights: Tensor) -> Tensor:
    """d/dZ of sum_b mean_k w_bk z_bar_bk with the weights w held fixed: the gradient of the
    "paper" and "pdf" surrogates w.r.t. the quantiles, by hand.

    z_bar_k = mu + beta sigma_epi + sigma_ale eps_k (Eqs. 10-12; eps = 0 for K = 1). With
    Zbar_i = mean_k Z_ik and population variances,

        d mu / dZ_ik = 1 / (E N),
        d sigma_epi / dZ_ik = (Z_ik - Zbar_i) / (E N sigma_epi),
        d sigma_ale / dZ_ik = (Zbar_i - mu) / (E N sigma_ale),

    (the sigmas as ``quantile_moments`` returns them, sqrt(var + var_eps)), so with
    a = mean_k w_k and b = mean_k w_k eps_k,

        cotangent_ik = a / (E N) * (1 + beta (Z_ik - Zbar_i) / sigma_epi)
                       + b / (E N sigma_ale) * (Zbar_i - mu).

    The same numbers as autograd through ``ovd_terms`` up to float rounding
    (tests/test_ovd_math.py); the explorer uses it to back-propagate once through the critic
    with this cotangent instead of through the whole graph of Eqs. 10-15.

    Args:
        quantiles: [B, E, N]. terms: ``ovd_terms`` of these quantiles. noise: [B, K] or None.
        beta: as in ``ovd_terms``. weights: [B, K] (``surrogate_weights``).

    Returns:
        [B, E, N].
    """
    e, n = quantiles.shape[1], quantiles.shape[2]
    zbar = quantiles.mean(dim=1, keepdim=True)  # [B, 1, N]
    a = weights.mean(dim=-1) / (e * n)  # [B]
    cot = (quantiles - zbar).mul_((beta / terms.sigma_epistemic)[:, None, None]).add_(1.0)
    cot = cot.mul_(a[:, None, None])
    if noise is not None:
        b = (weights * noise).mean(dim=-1) / (e * n * terms.sigma_aleatoric)  # [B]
        cot = cot.add_((zbar - terms.mu[:, None, None]).mul_(b[:, None, None]))
    return cot
