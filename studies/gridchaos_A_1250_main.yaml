description: >-
  GridChaos at the paper's budget, study 3 (docs/reproduction.md, "GridChaos at the paper's
  budget"): Table 5's row A (noise A: variance 0.0 in quadrant 1, the goal's, 0.5 in quadrant
  2, 0.1 in 3 and 4), mapped noise model, the paper-gridchaos preset (10,000 warm-up steps then
  1250 training epochs of 100 steps, 135,000 steps), DSAC, DOAC and OVDE_G as printed (the
  "paper" reading and ovde 0.1's absolute variance floor, as row S's main sweep), seeds 0-4;
  the candidate runs beside it (gridchaos_A_1250_candidate.yaml; both sweeps live below
  studies/gridchaos_A_1250/). The paper: OVDE 58.99 +- 48.18 with FRG 180, DSAC 18.94 +- 37.87
  and 1161, DOAC 38.42 +- 47.08 and 662. Predictions. H1 (the paper's claim: with the goal's
  quadrant calm, OVDE reaches it first): most OVDE_G seeds first reach the goal (evaluation)
  well inside 1250 epochs and earlier than DSAC's; log-rank p < 0.05 against DSAC at 5 seeds.
  H0 (the reading study: before the first reward the OVD direction carries no information
  about where the goal is): OVDE_G's first-success times are DSAC's (p > 0.05). Row A at 400
  epochs (studies/gridchaos_A.yaml) saw no success in any arm by training epoch 300; the
  budget is what this study adds.
preset: paper-gridchaos
algos: [dsac, doac, ovde_g]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-A, set: {env_kwargs: {noise: A}}}
seeds: 0-4
set:  # row S's main sweep: the reading and floor of study 1, and the fast paths
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
  update_path: compiled
  ovd.compile: true
