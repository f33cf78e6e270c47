description: >-
  Reading study 4 (docs/reproduction.md, "Which reading"): the best candidate of study 2 on
  GridChaos S at study 1's budget (400 epochs: 100 warm-up + 300 training; paper-gridchaos
  preset, rlkit init), 5 seeds, beside study 1's DSAC, DOAC and OVDE_G. The candidate is OVDE_G
  with the scale-free "full" gradient (Eq. 9) at explore step 25, the step that gives ~0.5
  policy stds with the rlkit init: of study 2's readings that moved the behaviour by ~0.5 std,
  the only one whose training steps right of the centre stayed near DSAC's (2.6% against 3.0%
  in 100 training epochs; the others fell to 0.8-1.9%). Prediction (H0 of study 2: the OVD
  direction carries no information about the goal before the first reward): no seed reaches
  the goal in 300 training epochs and its share right of the centre is DSAC's (study 1: 3.5%)
  or lower; a first success in more than one of five seeds, or a share clearly above DSAC's,
  rejects H0.
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: 0-4
grid:  # one-value axes name the setting in the run ids
  ovd.ovd_gradient: [full]
  ovd.explore_step: [25.0]
budget: 40000
