description: >-
  Noisy MuJoCo, N-Pusher (docs/reproduction.md, "Where the returns go"): our DSAC on calm
  Pusher (ovde/NoisyPusher-v1 with noise_prob 0, as studies/noisy_pusher_calm.yaml: horizon
  100, 10,000 warm-up steps then 1250 training epochs of 100 steps), seed 0, with the four
  settings in which the paper-noisy-mujoco preset follows the reference code and
  Stable-Baselines3's SAC (studies/pusher_peer) does not, set to SB3's practice: warm-up with
  uniform random actions (warmup uniform, not the initial policy), one update after every env
  step (train_every 1, not blocks of 100), nn.Linear's weight init (init torch, not rlkit's), and
  the temperature stepped after the actor (temperature_update after_actor, not first). Why: our
  calm DSAC (seeds 0-1) and all four v1 algorithms (seed 0) reach the object and never push it
  (their object-to-goal term equals the zero action's), while the peer's early evaluations
  (-34 at 33,000 steps) were above our runs' at the same step. Written before this run and
  before the peer's finished. H_settings (those settings keep our DSAC from pushing): this
  run's object-to-goal term (studies/reward_terms.py on its last checkpoint) is at least 2
  above the zero action's on the same seeds and its return over the last 100 epochs is -30 or
  above. H_code (the settings are not it): the term within 1 of the zero action's and the
  return below -35. Anything else does not decide. Read against the peer: if the peer does not
  push either, this run only confirms that the task is unsolved at this budget.
preset: paper-noisy-mujoco
algos: [dsac]
envs:
  - {env_id: ovde/NoisyPusher-v1, name: Pusher-calm-sb3set, set: {env_kwargs: {noise_prob: 0.0}}}
seeds: 0
set:
  update_path: compiled
  ovd.compile: true
  warmup: uniform
  train_every: 1
  init: torch
  temperature_update: after_actor
