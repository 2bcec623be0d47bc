# Nevergrad's NGOpt meta-optimizer (codesign.optim.NGOptConfig): a peer from another library.
# Each option's default and meaning: codesign.optim.configs (docs/optimizers.md);
# this file names only what the app sets otherwise.
defaults:
  - /method_schema/ngopt@_here_
  - _self_
options:
  budget: ${budget}   # NGOpt picks its algorithm from the budget ...
  num_workers: ${batch}   # ... and the designs evaluated at once
