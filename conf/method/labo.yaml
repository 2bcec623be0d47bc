# LABO (codesign.optim.LABOConfig): BO in a learned latent space, short schedules, a small KL weight, a latent trust region; the best measured.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/labo@_here_
  - _self_
options:
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
