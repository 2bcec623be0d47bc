# CMA-ES (pycma, codesign.optim.CMAESConfig), separable (diagonal covariance): the best measured.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/cmaes@_here_
  - _self_
