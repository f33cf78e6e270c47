description: >-
  Reproduction study 4, row A, the k_form repair (docs/reproduction.md, "Study 4, row A"):
  OVDE_G and OVDE_Q seeds 2-4 again with ovd.k_form eq15, the form seeds 0-1 ran with (ovde
  0.1's code took m inside the K-sample average and predates the option), so that each
  algorithm has 5 seeds of one form. Everything else is studies/gridchaos_A.yaml's. The sweep
  lives below studies/gridchaos_A/k15/, and the one-value grid axis names the setting in the
  run ids, so the reports of studies/gridchaos_A read both sweeps without a clash of names.
  Prediction: before the first reward both forms shift the behaviour mean by about 3e-4 policy
  stds, so each seed's outcome (its first evaluation and training successes, its return over
  the last 100 epochs) is that seed's under eq17, up to the divergence of two runs that differ
  in float rounding. A seed that succeeds under one form and never under the other would say
  that the form matters before a reward, which the shift's size makes unlikely.
preset: paper-gridchaos
algos: [ovde_g, ovde_q]
envs:
  - {env_id: ovde/GridChaos-v0, name: GridChaos-A, set: {env_kwargs: {noise: A}}}
seeds: 2-4
budget: 40000
grid:
  ovd.k_form: [eq15]
set:
  ovd.ovd_gradient: paper
  ovd.var_floor: absolute
  ovd.var_eps: 1.0e-6
