description: >-
  Noisy MuJoCo, study 2 (docs/reproduction.md, "Noisy MuJoCo where the paper claims gains"):
  Fig. 4(c), OVDE_G's explore step (alpha, Eq. 15) on Noisy Ant, the paper-noisy-mujoco preset
  at Fig. 4(c)'s budget (10,000 warm-up steps then 1250 training epochs of 100 steps, 135,000
  steps), the presets' reading of the OVD step ("pdf", the relative variance floor), 3 seeds;
  four of the paper's nine values spanning its range (0.0005, 0.01, 0.05, 0.25) and App. E.6's
  smaller 0.005 and 0.001. Of these six, Table 4's 0.05 is not in this grid: it is study 1's
  ovde_g (noisy_ant.yaml), config for config, so its seeds 0-2 are that value's runs (as
  study 4a took study 3's; 3 runs, about 1.4 h of the machine, saved). The figure joins them:
  ovde plot studies/noisy_ant_alpha studies/noisy_ant --algos ovde_g --seeds 0-2 --kind
  sensitivity --key ovd.explore_step --out studies/noisy_ant_alpha/figures. Fig. 4(c)'s
  metric: the mean evaluation return of the last 100 epochs. Predictions (rewritten in the
  tenth session, before any run: the first H1 said "robust to alpha", which is App. E.7's
  claim about beta, not Section 5.4's about alpha). H1 (Section 5.4: "alpha should be taken
  in a suitable range"; too small "degenerates to DSAC", larger is "worse"): an inverted U,
  the smallest values (0.0005, 0.001) at DSAC's return (noisy_ant.yaml), some middle value
  (0.005-0.05) above DSAC's by more than the half-std bars, and 0.25 below that middle value.
  H0 (the step is a no-op at this reward scale, as on the noisy pendulum: docs/reproduction.md,
  study 4a): the returns do not depend on alpha and equal DSAC's. H1 is rejected if no middle
  value is above both DSAC and 0.25 by more than the bars. A fall at 0.25 below DSAC with the
  rest at DSAC's says the step acts and only misleads; a rise at the middle, that it acts and
  helps.
preset: paper-noisy-mujoco
algos: [ovde_g]
envs: [ovde/NoisyAnt-v0]
seeds: 0-2
grid:
  ovd.explore_step: [0.0005, 0.01, 0.25, 0.005, 0.001]
set:
  update_path: compiled
  ovd.compile: true
