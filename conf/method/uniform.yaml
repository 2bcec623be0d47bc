# Uniform sampling in [0, 1]^185 (codesign.optim.UniformConfig: no options).
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/uniform@_here_
  - _self_
name: uniform
options: {}
start: []   # designs asked first: reference and/or theta JSON files
