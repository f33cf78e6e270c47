description: >-
  Figure 6 (Appendix E.1): runtime of SAC, DSAC, DOAC, OVDE_G and OVDE_Q on Noisy Ant, one
  trial (seed 0) each as in the paper, for Table 3's Noisy Ant length (2500 training epochs
  of 100 steps after the 10,000-step warm-up; paper-noisy-mujoco preset). Run it on an otherwise idle machine.
preset: paper-noisy-mujoco
algos: [sac, dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyAnt-v1]
seeds: [0]
set:
  total_steps: 260000
