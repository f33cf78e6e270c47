# GridChaos protocol (Section 5.2, Table 4, Table 5): 1250 epochs of 100 steps, buffer 1e5.
env_id: ovde/GridChaos-v0
steps_per_epoch: 100
total_steps: 125000
buffer_size: 100000
