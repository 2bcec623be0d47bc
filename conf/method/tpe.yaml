# Optuna's TPESampler, multivariate, seeded (codesign.optim.TPEConfig): a peer from another library.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/tpe@_here_
  - _self_
name: tpe
options:
  sampler: tpe   # or gp, qmc, random (other Optuna samplers)
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  multivariate: true
  constant_liar: true
  n_ei_candidates: 24
  rejected: worst
start: []   # designs asked first: reference and/or theta JSON files
