description: >-
  Noisy MuJoCo, study 3, first task (docs/reproduction.md, "Noisy MuJoCo where the paper
  claims gains"): Table 3's N-Pusher row on ovde/NoisyPusher-v1, where the noise acts on the
  transition and the control cost is charged on the commanded action (docs/envs.md, "Who pays
  for the noise"). The paper-noisy-mujoco preset (horizon 100, the reference loop, 10,000
  warm-up steps then 1250 training epochs of 100 steps, 135,000 steps), DSAC, DOAC, OVDE_G and
  OVDE_Q with the presets' reading of the OVD step, seeds 0-4, as studies/noisy_ant.yaml. It
  replaces studies/noisy_pusher_v0.yaml, stopped after two runs on v0 (DSAC s0 -95.02, DOAC s0
  -94.28), where the noise's share of the control cost was 46.90 and 48.00 an episode at
  their policies. Why Pusher first: in the probe (studies/noisy_spread_probe.yaml) it is the
  only task where our noise makes the true return heteroscedastic across the regions. The
  paper (Table 3, at the same 1250 epochs): OVDE_G -23.41 against DSAC -25.31 and DOAC -39.13.
  Predictions. H_level (the reading explains v0's level): DSAC's mean at or above -60, i.e.
  v0's -95 less most of the noise's charge; below -70 rejects it (the gap to Table 3 is then
  the learner's or the dynamics' noise, not the reward's). H1 (the paper's claim, and the
  principle at work): OVDE_G above DSAC, P(OVDE_G > DSAC) with its interval above 0.5, and
  by_region.py showing the critics' sigma_aleatoric higher in region 0 and OVDE_G's shift
  lowering it at well over half the states by a visible fraction of it. H0: P(OVDE_G > DSAC)'s
  interval contains 0.5. If H0 holds while the critics do see the noise (sigma_aleatoric
  higher in region 0), the principle had its signal and did not turn it into return at this
  budget. If the critics do not see it (as in the 40,000-step probe: 0.68 and 0.69), the
  failure is the critics' learning, not the principle.
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyPusher-v1]
seeds: 0-4
set:
  update_path: compiled
  ovd.compile: true
