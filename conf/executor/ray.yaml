# executor=ray [executor.address=ray://head:10001]; null starts a local Ray
name: ray
workers: 2
address: null
max_trials_per_worker: 500   # then the worker is replaced (PyBullet leaks); 0: never
max_infra_retries: 2   # resumes that retry a trial with an infrastructure error; then it is scored as failed
