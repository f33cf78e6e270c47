description: >-
  Table 6 (Appendix E.4): GridChaos noise rows F-J (high noise around the goal) x DSAC,
  OVDE_G, OVDE_Q (OVDE(P)), their mean variants ovde_g_mean, ovde_q_mean (OVDE(M)) and DOAC,
  5 seeds, 1250 training epochs of 100 steps (paper-gridchaos preset).
preset: paper-gridchaos
algos: [dsac, ovde_g, ovde_q, doac, ovde_g_mean, ovde_q_mean]
envs: [ovde/GridChaos-v0]
seeds: [0, 1, 2, 3, 4]
grid:
  env_kwargs.noise: [F, G, H, I, J]
