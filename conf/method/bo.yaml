# BO on the raw parameters (codesign.optim.BOConfig): BoTorch's current GP, qLogNEI; the best measured.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/bo@_here_
  - _self_
name: bo
options:
  kernel: default
  acquisition: qlognei
  beta: 2.0
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  num_restarts: 4
  raw_samples: 256
  rejected: worst
  warm_start: true
start: []   # designs asked first: reference and/or theta JSON files
