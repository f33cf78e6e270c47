description: >-
  GridChaos at the paper's budget, study 2 (docs/reproduction.md, "GridChaos at the paper's
  budget"): Table 5's row E (no noise anywhere: variance 0 in all four quadrants), mapped noise
  model, the paper-gridchaos preset (10,000 warm-up steps then 1250 training epochs of 100
  steps, 135,000 steps), DSAC, DOAC and OVDE_G as printed (the "paper" reading and ovde 0.1's
  absolute variance floor, as row S's main sweep), seeds 0-4; the candidate runs beside it
  (gridchaos_E_1250_candidate.yaml; both sweeps live below studies/gridchaos_E_1250/). The
  paper: OVDE FRG 185 ("OVDE learns quickly even without noise"), DSAC 1250+, DOAC 1118.
  Predictions. H1 (the paper's claim): most OVDE_G seeds first reach the goal (evaluation) well
  inside 1250 epochs and earlier than DSAC's and DOAC's; log-rank p < 0.05 against DSAC at 5
  seeds. H0 (the reading study: before the first reward the OVD direction carries no
  information about where the goal is): OVDE_G's first-success times are DSAC's (p > 0.05).
  Row E against row S, same algorithm: without noise the noise cannot mislead anyone, so a
  difference between OVDE and DSAC that appears on S but not on E is about noise; one that
  appears on both is about exploration in general; one on neither rejects H1 on both rows.
preset: paper-gridchaos
algos: [dsac, doac, ovde_g]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-E, set: {env_kwargs: {noise: E}}}
seeds: 0-4
set:  # row S's main sweep: the reading and floor of study 1, and the fast paths
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
  update_path: compiled
  ovd.compile: true
