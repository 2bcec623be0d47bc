# Uniform sampling in [0, 1]^185 (codesign.optim.UniformConfig: no options).
name: uniform
options: {}
