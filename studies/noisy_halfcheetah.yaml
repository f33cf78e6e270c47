description: >-
  Noisy MuJoCo, study 3, third task (docs/reproduction.md, "Noisy MuJoCo where the paper
  claims gains"): Table 3's N-HalfCheetah row, the paper-noisy-mujoco preset (horizon 100, the
  reference loop, 10,000 warm-up steps then 1250 training epochs of 100 steps, 135,000
  steps), DSAC, DOAC, OVDE_G and OVDE_Q with the presets' reading of the OVD step, seeds 0-4,
  as studies/noisy_ant.yaml. Why last: in the probe (studies/noisy_spread_probe.yaml) the
  return's spread does not grow with the noise's size (0.94 / 0.92 at std 0.5 against 0.001),
  as on N-Ant, so under our reading of the noise the task tests the learners more than the
  principle. The paper (Table 3, at the same 1250 epochs): OVDE_G 445.28 against DSAC 431.39.
  Predictions. H1 (the paper's claim): P(OVDE_G > DSAC) with its interval above 0.5. H0: the
  interval contains 0.5. As on N-Ant, the probe predicts H0 with sigma_aleatoric not higher in
  region 0 (no signal); H1 there would mean the gain comes from something other than the
  noise-aware part of the principle (by_region.py tells which).
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyHalfCheetah-v1]
seeds: 0-4
set:
  update_path: compiled
  ovd.compile: true
