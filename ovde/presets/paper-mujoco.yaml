# Standard MuJoCo protocol (Table 4, Table 3): 1000 steps per epoch, buffer 1e6; pass --env.
# Table 3 trains 250-2500 epochs by task (Hopper 1250, Ant 2500, InvDbPendulum 300):
# set --total-steps to epochs * 1000.
steps_per_epoch: 1000
total_steps: 1250000
buffer_size: 1000000
