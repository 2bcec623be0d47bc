# @package _global_
# Table 1: the four methods over seeds, free finger count.
# python -m codesign -m experiment=table1 [budget=200] [taskset=quick]
fingers: null
tracking:
  experiment: table1
hydra:
  sweeper:
    params:
      method: uniform,cmaes,bo,labo
      seed: 0,1,2
