# LABO (codesign.optim.LABOConfig): BO in a learned latent space, short schedules, KL 1e-4, latent trust region; the best measured.
# The schema (codesign.app.config.method_schema) types every option; the values below
# are the library's (tested): docs/optimizers.md explains each.
defaults:
  - /method_schema/labo@_here_
  - _self_
name: labo
options:
  kernel: default
  acquisition: qlognei
  beta: 2.0
  n_init: ${initial_design:${budget},${batch}}  # 5% of the budget, >= 2 batches
  num_restarts: 4
  raw_samples: 256
  rejected: worst
  warm_start: true
  length_init: 0.8
  length_min: 0.03125
  length_max: 1.6
  success_tolerance: 3
  failure_tolerance: 3
  trust_region: true
  anchored: true
  latent_dim: 32
  pretrain_samples: 2000
  pretrain_steps: 2000
  train_steps: 200
  batch_size: 32
  lr: 0.001
  kl_weight: 0.0001
  cache: true
  cache_dir: null
  log_every: 50
  rank_weight_k: null   # weighted retraining (Tripp et al. 2020): off
  metric_weight: 0.0    # metric-learning term (Grosnit et al. 2021): off
  surrogate: latent     # the GP models the score over latents (raw: over designs)
  candidates: 2048      # decoded latents per proposal (surrogate=raw)
  design_share: 0.0     # share of the candidates drawn in the design space (surrogate=raw)
  shortlist: 0          # candidates the batch acquisition scores, by analytic EI (0: all)
  restart: false        # a collapsed latent box is reset (true: restarted, as turbo's)
start: []   # designs asked first: reference and/or theta JSON files
