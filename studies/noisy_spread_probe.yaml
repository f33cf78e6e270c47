description: >-
  Noisy MuJoCo, a probe before study 3 (docs/reproduction.md, "Noisy MuJoCo where the paper
  claims gains"): DSAC on N-Hopper, N-Pusher and N-HalfCheetah, seed 0, a short budget (10,000
  warm-up steps then 300 training epochs of 100 steps, 40,000 steps), kept only for its
  checkpoints. They are the policies `studies/return_spread.py` branches from. Why: on N-Ant
  the noise's size reaches the return's mean and not its spread: a noise std 22 times larger
  changes the return's std by -6..+6 of 20-31, because the Ant's contacts amplify any
  perturbation. If that holds on a task, OVDE's principle (avoid actions whose return the
  critics know to be noisier) has no signal there under our noise reading, and its 1250-epoch
  sweep tests the budget rather than the principle. Predictions, per task, from
  `return_spread.py RUN --var 0.001` (paired over snapshots). H_signal: the return's std at
  variance 0.5 everywhere is at least 1.5 times that at 0.001 from both regions' states.
  H_chaos (N-Ant's case): below 1.5 times. Expected before the run: Pusher (an arm without
  falls, smooth dynamics) H_signal; Hopper (falls) H_chaos; HalfCheetah (contacts, no falls)
  either. The result orders study 3: tasks under H_signal first. Caveat: a 40,000-step policy,
  not a trained one.
preset: paper-noisy-mujoco
algos: [dsac]
envs:
  - {env_id: ovde/NoisyHopper-v0, name: NoisyHopper-v0}
  - {env_id: ovde/NoisyPusher-v0, name: NoisyPusher-v0}
  - {env_id: ovde/NoisyHalfCheetah-v0, name: NoisyHalfCheetah-v0}
seeds: 0
set:
  total_steps: 40000
  update_path: compiled
  ovd.compile: true
