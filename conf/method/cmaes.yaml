# CMA-ES (pycma, codesign.optim.CMAESConfig) on the unit cube.
name: cmaes
options:
  popsize: null        # null: pycma's 4 + floor(3 ln 185) = 19
  sigma0: 0.25         # initial step, relative to the cube's side
  x0: 0.5              # initial mean of every coordinate
