# LABO as in the paper's supplementary (codesign.optim.LABO_PAPER): its schedules, learning rate and KL weight, Matern, q-UCB.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/labo_paper@_here_
  - _self_
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
