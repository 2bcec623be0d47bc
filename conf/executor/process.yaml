name: process
workers: 2
address: null
max_trials_per_worker: 500   # then the worker is replaced (PyBullet leaks); 0: never
max_infra_retries: 2   # resumes that retry a trial with an infrastructure error; then it is scored as failed
