# @package _global_
# Table 2: LABO with the finger count fixed to 2..6, over seeds.
# python -m codesign -m experiment=fingers [budget=200] [taskset=quick]
# Seed-major, as table1: every finger count of seed 0 before seed 1.
defaults:
  - override /method: labo
tracking:
  experiment: ${in_world:fingers}
hydra:
  sweeper:
    params:
      seed: 0,1,2
      fingers: 2,3,4,5,6
