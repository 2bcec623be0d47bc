# BO as in the paper's supplementary: Matern-5/2 with Gamma priors, q-UCB, 10 restarts x 1024 raw samples.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/bo@_here_
  - _self_
name: bo
label: bo_paper   # tags, run names and the report
options:
  kernel: matern   # paper
  acquisition: qucb   # paper
  beta: 2.0
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  num_restarts: 10   # paper
  raw_samples: 1024   # paper
  rejected: worst
  warm_start: false   # paper
start: []   # designs asked first: reference and/or theta JSON files
