# ovde 0.1.0: the resolved config of this run.
# Rerun: ovde train --config config.yaml --run-dir NEW_DIR
algo: dsac
env_id: ovde/NoisyPusher-v1
env_kwargs:
  horizon: 100
seed: 1
total_steps: 135000
steps_per_epoch: 100
learning_starts: 10000
warmup: policy
train_every: 100
updates_per_step: 1
buffer_size: 1000000
batch_size: 256
gamma: 0.99
tau: 0.005
lr: 0.0003
hidden_sizes:
- 256
- 256
init: rlkit
n_critics: 2
n_quantiles: 20
kappa: 1.0
entropy_coef: auto
temperature_update: first
init_entropy_coef: 1.0
target_entropy: auto
target_policy: true
eval_episodes: 5
device: cpu
update_path: compiled
torch_threads: 1
deterministic: false
checkpoint_every: 10
checkpoint_every_s: 300.0
keep_checkpoints: []
visit_window: 1000
ovd:
  explore_step: 0.05
  beta: 3.2
  c: 0.5
  z_pi: gaussian
  pessimistic: true
  k_samples: 1
  ovd_gradient: pdf
  phi_min: 1.0e-06
  var_eps: 1.0e-12
  var_floor: relative
  k_form: eq17
  step: gradient
  trust_radius: 0.5
  compile: true
oac:
  beta_ub: 4.66
  delta: 23.53
rnd:
  intrinsic_coef: 0.1
  hidden_sizes:
  - 256
  - 256
  embedding_dim: 64
  lr: 0.0003
extensions: {}
