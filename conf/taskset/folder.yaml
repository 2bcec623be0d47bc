# taskset=folder taskset.path=/abs/path/to/folder
name: folder
path: null
seed: 0
