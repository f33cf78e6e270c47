description: >-
  Reproduction study 1 (docs/reproduction.md): GridChaos noise S, mapped noise model, the
  paper-gridchaos preset (reference loop), 5 seeds, 400 epochs of 100 steps (budget 40,000).
preset: paper-gridchaos
algos: [dsac, doac, ovde_g, ovde_g_full, ovde_q]
envs: [ovde/GridChaos-v0]
seeds: 0-4
budget: 40000
set:  # the reading and ovde 0.1's variance floor, as this study ran (docs/reproduction.md, "Which reading")
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
