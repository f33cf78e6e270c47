# Noisy MuJoCo protocol (Section 5.3, Appendix E.6): horizon 100, steps per epoch = horizon, the reference loop, 135,000 steps.
# That is 1250 training epochs after the 10,000-step warm-up (Table 3's epochs E are 10,000 + 100 E steps).
# Pass --env ovde/Noisy<Task>-v0. For Appendix E.6's longer horizons set
# --set env_kwargs.horizon=H --set steps_per_epoch=H --set train_every=H.
include: [paper-reference, paper-reading]
env_kwargs:
  horizon: 100
steps_per_epoch: 100
train_every: 100
total_steps: 135000
buffer_size: 1000000
