description: >-
  Reproduction study 2 (docs/reproduction.md): GridChaos noise F (high noise around the goal,
  Table 6), mapped noise model, the paper-gridchaos preset (reference loop), DSAC, DOAC,
  OVDE_G (OVDE(P)) and OVDE_G(mean) (OVDE(M)), 5 seeds, 400 epochs of 100 steps (budget
  40,000), as study 1.
preset: paper-gridchaos
algos: [dsac, doac, ovde_g, ovde_g_mean]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-F, set: {env_kwargs: {noise: F}}}
seeds: 0-4
budget: 40000
set:  # the reading and ovde 0.1's variance floor, as this study ran (docs/reproduction.md, "Which reading")
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
