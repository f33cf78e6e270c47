description: >-
  Noisy MuJoCo, study 1's control (docs/reproduction.md, "Noisy MuJoCo where the paper claims
  gains"): DSAC on N-Ant with the noise switched off (env_kwargs noise_prob 0: the same wrapper,
  observation, horizon 100 and budget as studies/noisy_ant.yaml, 10,000 warm-up steps then 1250
  training epochs of 100 steps), seeds 0-2. Why: study 1's first DSAC run returned 96 over its
  last 100 epochs (about 1 per step, the healthy reward alone), against Table 3's 416.38 for
  DSAC on N-Ant at 2500 epochs. Two explanations predict different things here. H_noise (our
  reading of the noise, action perturbations of variance 0.5 of the half-range squared on half
  the steps while the torso is not moving forward, is what holds the Ant still): the calm
  return is well above the noisy one (at least twice, seed for seed). H_task (the budget and
  the v5 task hold the return low whatever the noise): the calm return is within the noisy
  runs' range (below twice the noisy one). Under H_noise the paper's N-Ant numbers may need a
  milder noise than ours, a reading to check against Table 3; under H_task the noise reading
  stands and the gap is the budget's or the task version's.
preset: paper-noisy-mujoco
algos: [dsac]
envs:
  - {env_id: ovde/NoisyAnt-v0, name: Ant-calm, set: {env_kwargs: {noise_prob: 0.0}}}
seeds: 0-2
set:
  update_path: compiled
  ovd.compile: true
