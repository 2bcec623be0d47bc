# @package _global_
# Table 1 (issue 15): the paper's four methods with the paper's settings, and the best of
# the new line-up (bo, turbo, labo: docs/optimizers_benchmark.md), over seeds, free finger count.
# python -m codesign -m experiment=table1 [budget=200] [taskset=quick]
fingers: null
tracking:
  experiment: table1
hydra:
  sweeper:
    params:
      method: uniform,cmaes_paper,bo_paper,labo_paper,bo,turbo,labo
      seed: 0,1,2
