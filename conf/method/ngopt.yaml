# Nevergrad's NGOpt meta-optimizer (codesign.optim.NGOptConfig): a peer from another library.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/ngopt@_here_
  - _self_
name: ngopt
options:
  optimizer: NGOpt   # or any name of nevergrad.optimizers.registry (CMA, TwoPointsDE, ...)
  budget: ${budget}   # NGOpt picks its algorithm from the budget ...
  num_workers: ${batch}   # ... and the designs evaluated at once
  sigma: 0.5   # the parametrization's step (null: Nevergrad's 1/6)
  rejected: worst
start: []   # designs asked first: reference and/or theta JSON files
