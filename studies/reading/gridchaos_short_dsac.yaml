description: >-
  Reading study 2 (docs/reproduction.md, "Which reading"), the DSAC baseline of the short
  GridChaos S runs: the paper-gridchaos preset, 20,000 steps (100 warm-up + 100 training
  epochs), each init ("rlkit", the preset's, and "torch"), seeds 0-2.
preset: paper-gridchaos
algos: [dsac]
envs: [ovde/GridChaos-v0]
seeds: 0-2
grid:
  init: [rlkit, torch]
budget: 20000
