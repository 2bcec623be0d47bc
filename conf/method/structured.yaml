# structured (codesign.optim.StructuredConfig): TuRBO's trust region on the design layer's
# structure: a GP per grasp type on live coordinates, per-task rewards, the exact cost,
# rejected designs never asked, restarts at the hand the model rates best.
# The schema (codesign.app.config.method_schema) types every option and holds its default:
# docs/optimizers.md explains each.
defaults:
  - /method_schema/structured@_here_
  - _self_
name: structured
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
start: []   # designs asked first: reference and/or theta JSON files
