description: >-
  SUPERSEDED after two runs (DSAC s0, DOAC s0) by studies/noisy_pusher.yaml, which runs the
  v1 task: this spec ran ovde/NoisyPusher-v0, whose reward also charges the noise as control
  cost (docs/envs.md, "Who pays for the noise"). Kept as it ran, for its two runs.
  Noisy MuJoCo, study 3, first task (docs/reproduction.md, "Noisy MuJoCo where the paper
  claims gains"): Table 3's N-Pusher row, the paper-noisy-mujoco preset (horizon 100, the
  reference loop, 10,000 warm-up steps then 1250 training epochs of 100 steps, 135,000
  steps), DSAC, DOAC, OVDE_G and OVDE_Q with the presets' reading of the OVD step, seeds 0-4,
  as studies/noisy_ant.yaml. Why Pusher first: in the probe (studies/noisy_spread_probe.yaml)
  it is the only task where our noise makes the true return heteroscedastic across the
  regions. From states of the noisy region the return's std is 2.0 times that from the calm
  one, and the noisy region holds for whole episodes. On N-Ant and N-HalfCheetah the return's
  spread barely depends on the noise's size (0.79-1.37 times for a 22 times larger std). So this is where OVDE's principle has a
  signal to act on. The paper (Table 3, at the same 1250 epochs): OVDE_G -23.41 against DSAC -25.31 and DOAC -39.13.
  Predictions. H1 (the paper's claim, and the principle at work): OVDE_G above DSAC,
  P(OVDE_G > DSAC) with its interval above 0.5, and by_region.py showing the critics'
  sigma_aleatoric higher in region 0 and OVDE_G's shift lowering it at well over half the
  states by a visible fraction of it. H0: P(OVDE_G > DSAC)'s interval contains 0.5. If H0
  holds while the critics do see the noise (sigma_aleatoric higher in region 0), the principle
  had its signal and did not turn it into return at this budget. If the critics do not see
  it (as in the 40,000-step probe: 0.68 and 0.69), the failure is the critics'
  learning, not the principle.
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyPusher-v0]
seeds: 0-4
set:
  update_path: compiled
  ovd.compile: true
