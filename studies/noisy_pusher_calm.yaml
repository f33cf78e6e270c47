description: >-
  Noisy MuJoCo, N-Pusher's control (docs/reproduction.md, "Noisy MuJoCo where the paper claims
  gains"): DSAC on Pusher with the noise switched off (ovde/NoisyPusher-v1 with env_kwargs
  noise_prob 0: the same wrapper, observation, horizon 100 and budget as
  studies/noisy_pusher.yaml, 10,000 warm-up steps then 1250 training epochs of 100 steps),
  seeds 0-2. Why: on v1 the first DSAC run (seed 0) returned -41.12 over its last 100
  epochs, against Table 3's -25.31 for DSAC on N-Pusher at the same 1250 epochs (on v0 it was
  -95.02). Two explanations predict different things. H_noise (the noise's effect on the
  transitions, variance 0.5 of the half-range squared on half the steps over the whole task,
  which lies in region 0, is what keeps the return below Table 3's): the calm return is at or
  above -30 (within 5 of Table 3's -25.31) on every seed. H_learner (the budget, the learner
  or the v5 task keep it low whatever the noise): the calm return is below -35 on every seed,
  near the noisy one. Between the two lines, or with seeds on both sides, the test does not
  decide (this sentence amended at 23:14 of the twelfth session, before any calm run had
  finished: the first version covered only values between the lines). Under H_noise the
  paper's N-Pusher numbers need a milder noise than ours on Pusher (a reading to check against
  Table 3 with a controller); under H_learner the reading stands and the gap is the budget's,
  the learner's or the task version's.
preset: paper-noisy-mujoco
algos: [dsac]
envs:
  - {env_id: ovde/NoisyPusher-v1, name: Pusher-calm, set: {env_kwargs: {noise_prob: 0.0}}}
seeds: 0-2
set:
  update_path: compiled
  ovd.compile: true
