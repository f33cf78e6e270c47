description: >-
  Noisy MuJoCo, study 1 (docs/reproduction.md, "Noisy MuJoCo where the paper claims gains"):
  Table 3's N-Ant row, the paper-noisy-mujoco preset (horizon 100, the reference loop, 10,000
  warm-up steps then 1250 training epochs of 100 steps: Fig. 4(c)'s budget, 135,000 steps),
  DSAC, DOAC, OVDE_G and OVDE_Q with the presets' reading of the OVD step ("pdf", the relative
  variance floor: docs/reproduction.md, "Which reading"), seeds 0-4. Table 3's metric is the
  mean evaluation return of the last 8% of the training epochs. The paper (2500 epochs):
  OVDE_G 492.54 +- 50.44, DSAC 416.38 +- 42.16, DOAC 337.39 +- 11.96. Predictions. H1 (the
  paper's claim): OVDE_G above DSAC and DOAC below DSAC, the probability of
  improvement P(OVDE_G > DSAC) with its interval above 0.5; the curves
  separate (Fig. 4(b): OVDE above DSAC from about the middle of training). H0: OVDE_G's
  return is DSAC's (P(OVDE_G > DSAC) interval containing 0.5) and its shift does not turn away
  from the noisy region (sigma_aleatoric higher where the noise is, the shift's share towards
  it not lower than DOAC's). A reversal (OVDE_G below DSAC with an interval below 0.5) rejects
  the claim outright.
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyAnt-v0]
seeds: 0-4
set:
  update_path: compiled
  ovd.compile: true
