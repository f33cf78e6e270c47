description: >-
  Reading study 2 (docs/reproduction.md, "Which reading"), the trust-region step: OVDE_G with
  ovd.step = trust_region (a shift of 0.5 policy stds along Sigma_T g, ovde's own step, not the
  paper's) with the "paper" (Eq. 17) and the "full" (Eq. 9) direction, on GridChaos S, the
  paper-gridchaos preset, 20,000 steps (100 warm-up + 100 training epochs), each init, seeds
  0-2. Predictions: if the OVD direction is informative before the first reward, a 0.5-std
  shift moves the agent's visits right of the centre (DSAC: 3.5%) and the shift points towards
  the chamber's gate on more than half of the left-half states; if it is not, visits stay
  within DSAC's spread and the share pointing towards the gate is about 0.5.
preset: paper-gridchaos
algos: [ovde_g]
envs: [ovde/GridChaos-v0]
seeds: 0-1
grid:  # one-value axes name the setting in the run ids
  ovd.step: [trust_region]
  ovd.trust_radius: [0.5]
  ovd.ovd_gradient: [paper, full]
  init: [rlkit, torch]
budget: 20000
