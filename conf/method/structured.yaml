# structured (codesign.optim.StructuredConfig): TuRBO's trust region on the design layer's
# structure: a GP per grasp type on live coordinates and per-task rewards, the exact cost,
# rejected designs never asked, restarts at the hand the model rates best.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/structured@_here_
  - _self_
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
