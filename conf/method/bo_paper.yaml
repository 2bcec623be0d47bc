# BO as in the paper's supplementary (codesign.optim.BO_PAPER): Matern-5/2 with Gamma priors, q-UCB, more acquisition restarts.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/bo_paper@_here_
  - _self_
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
