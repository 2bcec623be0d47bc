# TuRBO-1 (codesign.optim.TuRBOConfig): BO in a trust region that restarts when it collapses.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/turbo@_here_
  - _self_
name: turbo
options:
  kernel: default
  acquisition: qlognei
  beta: 2.0
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  num_restarts: 4
  raw_samples: 256
  rejected: worst
  warm_start: true
  length_init: 0.8
  length_min: 0.03125
  length_max: 1.6
  success_tolerance: 3
  failure_tolerance: 3
start: []   # designs asked first: reference and/or theta JSON files
