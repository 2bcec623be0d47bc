# TuRBO-1 (codesign.optim.TuRBOConfig): BO in a trust region that restarts when it collapses.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/turbo@_here_
  - _self_
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
