# In this process; the other defaults are codesign.app.config.ExecutorConfig's.
name: serial
workers: 1
max_trials_per_worker: 0   # one PyBullet client for the run
