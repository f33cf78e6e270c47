description: >-
  Reading study 2 (docs/reproduction.md, "Which reading"): OVDE_G with the "full" gradient on
  GridChaos S at the explore step that gives a shift of about 0.5 policy stds with init "torch"
  (0.5: 0.05 times 0.5 over the mean shift_std of the calibration run's first training epochs,
  studies/reading/calibration), the paper-gridchaos preset, 20,000 steps (100 warm-up + 100
  training epochs), seeds 0-2. Predictions as in gridchaos_short_tr.yaml.
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: 0-1
grid:  # one-value axes name the setting in the run ids
  ovd.ovd_gradient: [full]
  ovd.explore_step: [0.5]
  init: [torch]
budget: 20000
