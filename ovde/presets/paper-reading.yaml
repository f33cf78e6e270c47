# The OVD step's reading of the paper presets: the scale-free "pdf" gradient (Eqs. 22-23, Appendix B.2's derivation of Proposition 1) at Table 4's explore step.
# Chosen by the reading study (docs/reproduction.md, "Which reading"; docs/decisions.md): Eq. 17 as printed ("paper") fails Table 3's noisy pendulum row at 0.05, "pdf" and "full" give it.
ovd:
  ovd_gradient: pdf
