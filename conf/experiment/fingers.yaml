# @package _global_
# Table 2: LABO with the finger count fixed to 2..6, over seeds.
# python -m codesign -m experiment=fingers [budget=200] [taskset=quick]
defaults:
  - override /method: labo
tracking:
  experiment: fingers
hydra:
  sweeper:
    params:
      fingers: 2,3,4,5,6
      seed: 0,1,2
