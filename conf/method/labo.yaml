# LABO: GP-UCB in a learned latent space (codesign.optim.LABOConfig).
# preset sets the network schedules: fast (shortened, so that `make run` takes minutes) or
# paper (the supplementary's). A null option takes the preset's value; any other value
# overrides it, e.g. method.options.preset=paper or method.options.train_steps=500.
name: labo
options:
  preset: fast
  pretrain_samples: null  # fast 2000, paper 10000 uniform designs for pretraining
  pretrain_steps: null    # fast 2000, paper 100000 Adam steps of pretraining
  train_steps: null       # fast 200, paper 2000 Adam steps per iteration
  lr: null                # fast 1e-3, paper 1e-4
  num_restarts: null      # fast 4, paper 10 starts of the acquisition's optimizer
  raw_samples: null       # fast 256, paper 1024 raw samples for those starts
  latent_dim: 32          # paper: 32
  batch_size: 32          # paper: 32
  kl_weight: 1.0e-4       # paper: 1 (plain KL); at 1 the VAE collapses to the cube centre (docs/optimizers.md)
  kernel: default         # BoTorch's current prior | matern (the paper: flat in 185-d, docs/optimizers.md)
  beta: 2.0               # UCB: mu + sqrt(beta) sigma
  n_init: 10              # uniform random designs before the first GP proposal
  rejected: worst         # what the GP makes of a rejected design: worst | exclude
  cache: true             # reuse pretrained networks (~/.cache/codesign/labo or $CODESIGN_CACHE)
  cache_dir: null
  log_every: 50
