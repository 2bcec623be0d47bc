# LABO as in the paper's supplementary: its schedules (100,000 pretraining and 2,000 steps per iteration), lr 1e-4, KL weight 1, Matern, q-UCB.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/labo@_here_
  - _self_
name: labo
label: labo_paper   # tags, run names and the report
options:
  kernel: matern   # paper
  acquisition: qucb   # paper
  beta: 2.0
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  num_restarts: 10   # paper
  raw_samples: 1024   # paper
  rejected: worst
  warm_start: false   # paper
  length_init: 0.8
  length_min: 0.03125
  length_max: 1.6
  success_tolerance: 3
  failure_tolerance: 3
  trust_region: false   # paper
  anchored: false   # paper (no region to anchor)
  latent_dim: 32
  pretrain_samples: 10000   # paper
  pretrain_steps: 100000   # paper
  train_steps: 2000   # paper
  batch_size: 32
  lr: 0.0001   # paper
  kl_weight: 1.0   # paper
  cache: true
  cache_dir: null
  log_every: 50
  rank_weight_k: null   # weighted retraining (Tripp et al. 2020): off
  metric_weight: 0.0    # metric-learning term (Grosnit et al. 2021): off
  surrogate: latent     # the GP models the score over latents (raw: over designs)
  candidates: 2048      # decoded latents per proposal (surrogate=raw)
  restart: false        # a collapsed latent box is reset (true: restarted, as turbo's)
start: []   # designs asked first: reference and/or theta JSON files
