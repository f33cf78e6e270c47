description: >-
  GridChaos at the paper's budget, study 1 (docs/reproduction.md, "GridChaos at the paper's
  budget"): Table 5's row S (noise S, mapped noise model, the paper-gridchaos preset: 10,000
  warm-up steps then 1250 training epochs of 100 steps, 135,000 steps), DSAC, DOAC and OVDE_G
  as printed (the "paper" reading of Eq. 17 and ovde 0.1's absolute variance floor, as study 1
  ran it), seeds 0-4; the reading study's candidate runs beside it (gridchaos_S_1250_candidate.yaml; both sweeps live below studies/gridchaos_S_1250/).
  The paper: OVDE 59.30 +- 48.42 with FRG 229, DSAC 0.00 and 1250+, DOAC 3.02 and 1222.
  Predictions. H1 (the paper's claim: OVDE reaches the goal and DSAC / DOAC rarely): most OVDE_G
  seeds first reach the goal (evaluation) well inside 1250 epochs and few DSAC / DOAC seeds do;
  the Kaplan-Meier curves separate (log-rank p < 0.05 at 5 seeds needs about 4 of 5 against
  0-1 of 5). H0 (the reading study's answer: before the first reward the OVD direction carries
  no information about the goal, and the "paper" reading's step is tiny at this reward scale):
  OVDE_G's first-success times are DSAC's (the same share succeeded, p > 0.05), and a longer
  budget does not change this. Study 1 at 300 training epochs saw no success in any arm, so
  the budget is the only thing this study changes. The speed settings (the compiled update and
  explorer step, docs/benchmarks.md) change numbers only by float rounding.
preset: paper-gridchaos
algos: [dsac, doac, ovde_g]
envs: [ovde/GridChaos-v0]
seeds: 0-4
set:  # the reading and floor of study 1 (docs/reproduction.md, "Which reading"); the fast paths
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
  update_path: compiled
  ovd.compile: true
