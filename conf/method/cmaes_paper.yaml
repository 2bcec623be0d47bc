# CMA-ES with pycma's defaults (full covariance), as in the paper.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/cmaes@_here_
  - _self_
name: cmaes
label: cmaes_paper   # tags, run names and the report
options:
  popsize: null
  sigma0: 0.25
  x0: 0.5
  separable: false   # paper
start: []   # designs asked first: reference and/or theta JSON files
