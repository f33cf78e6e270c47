description: >-
  GridChaos at the paper's budget, study 1, the reading study's candidate (docs/reproduction.md,
  "Which reading" and "GridChaos at the paper's budget"): OVDE_G with the scale-free "full"
  gradient (Eq. 9, ovde_g_full) at explore step 25 (about 0.5 policy stds with the rlkit init),
  the relative variance floor; Table 5's row S, the paper-gridchaos preset at its 135,000
  steps (1250 training epochs), seeds 0-4, beside gridchaos_S_1250_main.yaml's DSAC, DOAC and
  OVDE_G. At 300 training epochs (reading study 4, seeds 0-1) it never reached the goal and put
  2.46% of its steps right of the centre (DSAC 3.5%). Prediction (H0 of the reading study): its
  first-success times are DSAC's; a first success in more seeds than DSAC's with log-rank
  p < 0.05 rejects H0.
preset: paper-gridchaos
algos: [ovde_g_full]
envs: [ovde/GridChaos-v0]
seeds: 0-4
grid:  # one-value axes name the setting in the run ids
  ovd.explore_step: [25.0]
set:
  update_path: compiled
