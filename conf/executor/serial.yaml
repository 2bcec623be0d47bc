name: serial
workers: 1
address: null
max_trials_per_worker: 0   # replace the PyBullet client after this many trials; 0: never
max_infra_retries: 2   # resumes that retry a trial with an infrastructure error; then it is scored as failed
