# CMA-ES with pycma's defaults (full covariance), as in the paper (codesign.optim.CMAES_PAPER).
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/cmaes_paper@_here_
  - _self_
