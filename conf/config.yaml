# codesign (or python -m codesign) [group=option ...] [key=value ...]
# The schema codesign.app.config.Config comes first: it holds every key's default, and
# unknown keys and wrong types fail. docs/usage.md ("Configuration reference") explains
# each key; this file chooses the groups' options and sets Hydra's folders.
# ${project_root:}: the checkout's root, or the working directory of an installed package.
defaults:
  - codesign_schema
  - method: turbo
  - taskset: quick
  - protocol: fast
  - executor: process
  - _self_
  - experiment: null

hydra:
  job:
    name: codesign
  run:
    dir: ${project_root:}/outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${project_root:}/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
