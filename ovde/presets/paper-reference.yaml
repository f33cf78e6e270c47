# The reference code's training loop (OAC's and DSAC's, both on rlkit): 10,000 policy warm-up steps, blocks of steps and updates, temperature first, rlkit init.
# docs/decisions.md ("The loop") gives each setting's source. The task presets include this.
warmup: policy
learning_starts: 10000
train_every: 1000
temperature_update: first
init: rlkit
