description: >-
  GridChaos at the paper's budget, study 3, the reading study's candidate (docs/reproduction.md,
  "GridChaos at the paper's budget"): OVDE_G with the scale-free "full" gradient (Eq. 9,
  ovde_g_full) at explore step 25 and the relative variance floor, as row S's candidate sweep,
  on Table 5's row A (noise A), the paper-gridchaos preset at its 135,000 steps, seeds 0-4,
  beside gridchaos_A_1250_main.yaml. Prediction (H0): its first-success times are DSAC's on
  this row; a first success in more seeds than DSAC's with log-rank p < 0.05 rejects H0.
preset: paper-gridchaos
algos: [ovde_g_full]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-A, set: {env_kwargs: {noise: A}}}
seeds: 0-4
grid:  # one-value axes name the setting in the run ids
  ovd.explore_step: [25.0]
set:
  update_path: compiled
