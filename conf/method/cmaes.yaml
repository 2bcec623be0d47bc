# CMA-ES (pycma, codesign.optim.CMAESConfig), separable (diagonal covariance): the best measured.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/cmaes@_here_
  - _self_
name: cmaes
options:
  popsize: null
  sigma0: 0.25
  x0: 0.5
  separable: true
start: []   # designs asked first: reference and/or theta JSON files
