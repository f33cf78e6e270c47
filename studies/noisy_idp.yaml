description: >-
  Reproduction study 3 (docs/reproduction.md): Noisy InvertedDoublePendulum (v5 with the
  heteroscedastic noise of docs/envs.md), horizon 100, the paper-noisy-mujoco preset
  (reference loop), DSAC, DOAC, OVDE_G and OVDE_Q, 5 seeds, Table 3's 300 training epochs of
  100 steps after the 10,000-step warm-up (budget 40,000 = 100 warm-up + 300 training epochs,
  as ovde counts epochs; docs/decisions.md).
preset: paper-noisy-mujoco
algos: [dsac, doac, ovde_g, ovde_q]
envs: [ovde/NoisyInvertedDoublePendulum-v0]
seeds: 0-4
budget: 40000
set:  # the reading and ovde 0.1's variance floor, as this study ran (docs/reproduction.md, "Which reading")
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
