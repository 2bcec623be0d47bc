name: quick
path: null
seed: 0
