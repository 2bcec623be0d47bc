# @package _global_
# Search at a cheap fidelity, judge at the reference one: TuRBO searching under `rapid`,
# its best design tested on the novel objects under `fast`, as is (`protocol.rescore`
# null) and with each new leader re-scored under `fast` (the re-score is what TuRBO is
# told and what the best design is chosen by); paired by seed with Table 1's turbo row
# (`fast` throughout).
# python -m codesign -m experiment=fidelity [budget=200] [taskset=quick]
defaults:
  - override /method: turbo
  - override /protocol: rapid
protocol:
  test: fast
tracking:
  experiment: ${in_world:fidelity}
hydra:
  sweeper:
    params:
      protocol.rescore: null,fast
      seed: 0,1,2,3,4
