description: >-
  Reproduction study 4a (docs/reproduction.md): the explore-step (alpha, Eq. 15) sensitivity of
  OVDE_G (Fig. 4c; the paper measures it on Noisy Ant, App. E.6 lowers it to 0.005 and 0.001 on
  harder tasks) on study 3's task and budget: Noisy InvertedDoublePendulum, horizon 100, the
  paper-noisy-mujoco preset, 3 seeds, 40,000 steps = 100 warm-up + 300 training epochs. Table 4's
  0.05 is study 3's ovde_g; here two smaller values from Fig. 4c's and App. E.6's range.
preset: paper-noisy-mujoco
algos: [ovde_g]
envs: [ovde/NoisyInvertedDoublePendulum-v0]
seeds: 0-2
grid:
  ovd.explore_step: [0.005, 0.0005]
budget: 40000
set:  # the reading and ovde 0.1's variance floor, as this study ran (docs/reproduction.md, "Which reading")
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
