name: process
workers: 2
address: null
max_trials_per_worker: 500   # then the worker is replaced (PyBullet leaks); 0: never
