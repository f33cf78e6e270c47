description: >-
  Figure 4(c) (Section 5.4): sensitivity of OVDE_G to the step size alpha (ovd.explore_step)
  on Noisy Ant, the caption's nine values 0.0005-0.8, 5 seeds, 1250 training epochs of 100 steps
  (paper-noisy-mujoco preset).
preset: paper-noisy-mujoco
algos: [ovde_g]
envs: [ovde/NoisyAnt-v1]
seeds: [0, 1, 2, 3, 4]
grid:
  ovd.explore_step: [0.0005, 0.01, 0.025, 0.05, 0.075, 0.1, 0.25, 0.4, 0.8]
