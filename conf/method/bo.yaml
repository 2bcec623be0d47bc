# BO with raw parameters: GP-UCB on the 185-d design (codesign.optim.BOConfig); paper values.
name: bo
options:
  kernel: default      # BoTorch's current SingleTaskGP prior | matern (the paper's; flat in 185-d)
  beta: 2.0            # UCB: mu + sqrt(beta) sigma
  n_init: 10           # uniform random designs before the first GP fit
  num_restarts: 10     # paper: 10
  raw_samples: 1024    # paper: 1024
  rejected: worst      # worst | exclude
