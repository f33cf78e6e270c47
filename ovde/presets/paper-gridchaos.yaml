# GridChaos protocol (Section 5.2, Tables 4, 5): noise S, mapped noise model, buffer 1e5, the reference loop, 135,000 steps.
# That is 1250 training epochs of 100 steps after the 10,000-step warm-up (rlkit's epochs start after its warm-up).
# One block of 100 env steps and 100 updates per epoch (Algorithm 2; rlkit's epoch).
include: [paper-reference, paper-reading]
env_id: ovde/GridChaos-v0
env_kwargs:
  noise: S
  noise_model: mapped
steps_per_epoch: 100
train_every: 100
total_steps: 135000
buffer_size: 100000
