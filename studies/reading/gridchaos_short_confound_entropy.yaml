description: >-
  Reading study 3 (docs/reproduction.md, "Which reading"), confound of the "full" arm with init
  rlkit (explore step 25, gridchaos_short_full_rlkit.yaml): a fixed entropy coefficient of 0.01
  instead of the tuned one (whose soft values are pure entropy bonus before the first reward),
  with the relative floor; GridChaos S, the paper-gridchaos preset, 20,000 steps, seed 0.
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: [0]
grid:  # one-value axes name the setting in the run ids
  ovd.ovd_gradient: [full]
  ovd.explore_step: [25.0]
  init: [rlkit]
  entropy_coef: [0.01]
budget: 20000
