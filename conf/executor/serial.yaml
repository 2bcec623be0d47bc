name: serial
workers: 1
address: null
max_trials_per_worker: 0   # replace the PyBullet client after this many trials; 0: never
