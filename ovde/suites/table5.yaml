description: >-
  Table 5 (Appendix E.3): GridChaos noise rows S, A-E x DSAC, OVDE_G, OVDE_Q, DOAC,
  5 seeds, 1250 training epochs of 100 steps (paper-gridchaos preset).
preset: paper-gridchaos
algos: [dsac, ovde_g, ovde_q, doac]
envs: [ovde/GridChaos-v0]
seeds: [0, 1, 2, 3, 4]
grid:
  env_kwargs.noise: [S, A, B, C, D, E]
