# Uniform sampling in [0, 1]^185 (codesign.optim.UniformConfig: no options).
defaults:
  - /method_schema/uniform@_here_
  - _self_
