description: >-
  Table 3, noisy rows (Section 5.3): the five noisy MuJoCo tasks, horizon 100 (100 steps per
  epoch), each for Table 3's training epochs after the 10,000-step warm-up (N-Ant 2500,
  N-HalfCheetah 1250, N-Hopper 1250, N-Pusher 1250, N-InvDbPendulum 300) x SAC, DSAC, DOAC, OVDE_G, OVDE_Q, 5 seeds
  (paper-noisy-mujoco preset).
preset: paper-noisy-mujoco
algos: [sac, dsac, doac, ovde_g, ovde_q]
envs:
  - {env_id: ovde/NoisyAnt-v1, set: {total_steps: 260000}}
  - {env_id: ovde/NoisyHalfCheetah-v1, set: {total_steps: 135000}}
  - {env_id: ovde/NoisyHopper-v1, set: {total_steps: 135000}}
  - {env_id: ovde/NoisyPusher-v1, set: {total_steps: 135000}}
  - {env_id: ovde/NoisyInvertedDoublePendulum-v1, set: {total_steps: 40000}}
seeds: [0, 1, 2, 3, 4]
