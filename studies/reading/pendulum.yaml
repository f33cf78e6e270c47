description: >-
  Reading study 1 (docs/reproduction.md, "Which reading"): OVDE_G with the scale-free "pdf"
  (Eqs. 22-23) and "full" (Eq. 9) gradients at Table 4's explore step 0.05 on study 3's task
  and budget (Noisy InvertedDoublePendulum, horizon 100, paper-noisy-mujoco preset, 40,000 steps
  = 100 warm-up + 300 training epochs), the new relative variance floor, 5 seeds. Prediction:
  the shift stays below 0.2 policy stds and the return is DSAC's (920-935, study 3: 927.74);
  a growing shift or a return under 900 rejects the reading.
preset: paper-noisy-mujoco
algos: [ovde_g]
envs: [ovde/NoisyInvertedDoublePendulum-v0]
seeds: 0-4
grid:
  ovd.ovd_gradient: [pdf, full]
budget: 40000
