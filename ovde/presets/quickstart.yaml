# A short OVD-Explorer run on GridChaos (a few minutes on 2 CPU cores), small networks.
algo: ovde_g
env_id: ovde/GridChaos-v0
steps_per_epoch: 100
total_steps: 15000
learning_starts: 1000
buffer_size: 100000
batch_size: 64
hidden_sizes: [64, 64]
n_quantiles: 8
eval_episodes: 2
checkpoint_every: 25
torch_threads: 1
