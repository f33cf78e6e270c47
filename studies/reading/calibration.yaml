description: >-
  Reading study (docs/reproduction.md, "Which reading"), calibration: OVDE_G with the "pdf"
  and "full" gradients at Table 4's explore step 0.05 on GridChaos S (paper-gridchaos preset),
  20,000 steps (100 warm-up + 100 training epochs), each init, one seed (100, outside the
  study's seeds). Its shift_std (the shift in policy stds) sets the explore step of study 2's
  "pdf" and "full" arms (the step that gives ~0.5 std).
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: [100]
grid:
  ovd.ovd_gradient: [pdf, full]
  init: [rlkit, torch]
budget: 20000
