description: >-
  Reading study 3 (docs/reproduction.md, "Which reading"), confound of the "full" arm with init
  rlkit (explore step 25, gridchaos_short_full_rlkit.yaml): ovde 0.1's absolute variance floor
  (var_eps 1e-6) instead of the relative one, with the tuned entropy coefficient; GridChaos S, the paper-gridchaos preset, 20,000 steps, seed 0.
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: [0]
grid:  # one-value axes name the setting in the run ids
  ovd.ovd_gradient: [full]
  ovd.explore_step: [25.0]
  init: [rlkit]
  ovd.var_floor: [absolute]
  ovd.var_eps: [1.0e-6]
  entropy_coef: [auto]
budget: 20000
