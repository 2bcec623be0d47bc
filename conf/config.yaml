# codesign (or python -m codesign) [group=option ...] [key=value ...]
# <project>: the checkout's root, or the working directory of an installed package
# The schema (codesign.app.config.Config) comes first: unknown keys and wrong types fail.
defaults:
  - codesign_schema
  - method: turbo  # the best hands here (docs/results.md); make run names labo
  - taskset: quick
  - protocol: fast
  - executor: process   # 2 workers; executor=serial for one core (e.g. sweeps run side by side)
  - _self_
  - experiment: null

world: v3      # the grasp world (docs/world.md); v2: the easier world of the first tables
fingers: null   # null: the optimizer chooses 2..6; else fixed
seed: 0
budget: 40      # evaluations; the paper used 200 (budget=200); 40 keeps `make run` within 15 min on 2 cores
batch: 2        # designs per iteration (the paper's 2)
best_by: score  # the design tested on novel objects: score (the paper's) or success (highest training success, ties by score)
resume: null    # an MLflow run id, a record folder (results/<experiment>/<id>) or auto: continue that run
resume_finished: false      # true: resume a FINISHED run anyway (its final evaluation runs again)
resume_changed_code: false  # true: resume although codesign.design/sim/optim changed since
results_dir: ${oc.env:CODESIGN_RESULTS,${project_root:}/results}  # run records, meant to be committed; null: none
deadline: null  # Unix time: stop at the next batch boundary after it (python -m codesign.campaign sets it)
keep_going: false  # true: in a sweep, a refused job prints its error and the next job runs (the campaign sets it)
tracking:
  uri: null     # null: sqlite:///<project>/mlflow.db, artifacts in <project>/mlruns
  experiment: codesign

hydra:
  job:
    name: codesign
  run:
    dir: ${project_root:}/outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${project_root:}/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
