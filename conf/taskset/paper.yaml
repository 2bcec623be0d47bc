name: paper
path: null
seed: 0
