name: smoke
path: null
seed: 0
