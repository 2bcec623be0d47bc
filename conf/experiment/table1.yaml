# @package _global_
# Table 1: the paper's four methods with the paper's settings, and the best of
# the new line-up (bo, turbo, labo: docs/optimizers_benchmark.md) and the peers users would pick
# instead (tpe: Optuna's TPE, ngopt: Nevergrad's NGOpt), over seeds, free finger count.
# python -m codesign -m experiment=table1 [budget=200] [taskset=quick]
# Seed-major: the first param varies slowest, so all methods of seed 0 run before seed 1 and a
# sweep cut short compares methods, not the seeds of a few.
tracking:
  experiment: ${in_world:table1}
hydra:
  sweeper:
    params:
      seed: 0,1,2
      method: uniform,cmaes_paper,bo_paper,labo_paper,bo,turbo,labo,tpe,ngopt
