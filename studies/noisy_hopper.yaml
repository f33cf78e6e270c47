description: >-
  Noisy MuJoCo, study 3, second task (docs/reproduction.md, "Noisy MuJoCo where the paper
  claims gains"): Table 3's N-Hopper row, the paper-noisy-mujoco preset (horizon 100, the
  reference loop, 10,000 warm-up steps then 1250 training epochs of 100 steps, 135,000
  steps), DSAC, DOAC, OVDE_G and OVDE_Q with the presets' reading of the OVD step, seeds 0-4,
  as studies/noisy_ant.yaml and studies/noisy_pusher.yaml. Why Hopper second: in the probe
  (studies/noisy_spread_probe.yaml) the return's spread grows linearly with the noise's std
  (2.25 times at 0.5 against 0.1, sqrt(5) = 2.24), so the noise is a signal the critics could
  learn; but the 40,000-step policy stood still, its region-0 states were the first steps
  after a reset and the region held 6.4 steps, so the regions mix and the return is not
  heteroscedastic across them as trained (1.46 against 2.41). The paper (Table 3, at the same 1250 epochs): OVDE_G
  252.09 against DSAC 244.53, a gain of 3%, inside its stds.
  Predictions. H1 (the paper's claim, and the principle at work): OVDE_G above DSAC,
  P(OVDE_G > DSAC) with its interval above 0.5, and by_region.py showing the critics'
  sigma_aleatoric higher in region 0 and OVDE_G's shift lowering it at well over half the
  states by a visible fraction of it. H0: P(OVDE_G > DSAC)'s interval contains 0.5 (the
  paper's own gap, 3%, would most likely give this at 5 seeds). If the critics do not see the
  noise (sigma_aleatoric not higher in region 0), the principle had no signal to act on, as on
  N-Ant; if they do and H0 holds, it had one and did not turn it into return at this budget.
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyHopper-v1]
seeds: 0-4
set:
  update_path: compiled
  ovd.compile: true
