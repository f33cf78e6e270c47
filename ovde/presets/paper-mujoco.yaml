# Standard MuJoCo protocol (Tables 3, 4): 1000 steps per epoch, buffer 1e6, the reference loop; pass --env.
# Table 3 trains 250-2500 epochs by task (Hopper 1250, Ant 2500, InvDbPendulum 300):
# set --total-steps to 10,000 (the warm-up, before rlkit's epoch 0) + epochs * 1000.
include: [paper-reference, paper-reading]
steps_per_epoch: 1000
train_every: 1000
total_steps: 1260000
buffer_size: 1000000
