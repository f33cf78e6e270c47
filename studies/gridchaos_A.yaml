description: >-
  Reproduction study 4, row A (docs/reproduction.md): GridChaos noise A (Table 5: variance 0.0
  in quadrant 1, 0.5 in 2, 0.1 in 3 and 4), mapped noise model, the paper-gridchaos preset
  (reference loop), DSAC, OVDE_G, OVDE_Q and DOAC (the table5 suite's algorithms), 5 seeds,
  400 epochs of 100 steps (budget 40,000), as studies 1 and 2. The paper's OVDE first reaches
  the goal on row A at training epoch 180, inside this budget.
preset: paper-gridchaos
algos: [dsac, ovde_g, ovde_q, doac]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-A, set: {env_kwargs: {noise: A}}}
seeds: 0-4
budget: 40000
set:  # the reading and ovde 0.1's variance floor, as this study ran (docs/reproduction.md, "Which reading")
# Seeds 0-1 ran on ovde 0.1's code, with m inside the K-sample average (ovd.k_form eq15,
# which it predates); seeds 2-4 ran later with the default eq17, so the tables label
# ovde_g and ovde_q by k_form (docs/reproduction.md, "Study 4, row A").
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
