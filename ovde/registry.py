"""Named algorithms: each is a learner plus an explorer (DESIGN.md section 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class AlgorithmSpec:
    """How a named algorithm is put together."""

    name: str
    learner: Literal["sac", "dsac"]
    explorer: Literal["sampling", "oac", "ovd", "rnd"]
    ovd_overrides: tuple[tuple[str, object], ...] = ()
    """OVD settings that define the algorithm (z_pi, pessimistic); they win over the config."""
    description: str = ""


ALGORITHMS: dict[str, AlgorithmSpec] = {
    s.name: s
    for s in [
        AlgorithmSpec("sac", "sac", "sampling", description="SAC: twin scalar critics"),
        AlgorithmSpec("dsac", "dsac", "sampling", description="DSAC: twin quantile critics"),
        AlgorithmSpec("doac", "dsac", "oac", description="DOAC: OAC's shift on DSAC"),
        AlgorithmSpec("ovde_g", "dsac", "ovd",
                      (("z_pi", "gaussian"), ("pessimistic", True)),
                      "OVD-Explorer, Gaussian Z^pi (Eq. 13)"),
        AlgorithmSpec("ovde_q", "dsac", "ovd",
                      (("z_pi", "quantile"), ("pessimistic", True)),
                      "OVD-Explorer, quantile Z^pi (Eq. 14)"),
        AlgorithmSpec("ovde_g_mean", "dsac", "ovd",
                      (("z_pi", "gaussian"), ("pessimistic", False)),
                      "OVDE_G(mean) / OVDE(M) ablation (Appendix E.4, E.8)"),
        AlgorithmSpec("ovde_q_mean", "dsac", "ovd",
                      (("z_pi", "quantile"), ("pessimistic", False)),
                      "OVDE_Q(mean) ablation (Appendix E.8)"),
        AlgorithmSpec("dsac_rnd", "dsac", "rnd", description="DSAC+RND (Appendix E.9)"),
    ]
}


def get_algorithm(name: str) -> AlgorithmSpec:
    """The spec of ``name``; ValueError listing the known names otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"algo={name!r}: unknown algorithm; choose one of {', '.join(sorted(ALGORITHMS))}"
        ) from None
