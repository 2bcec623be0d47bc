# Ray actors: executor=ray [executor.address=ray://head:10001]; the defaults are
# codesign.app.config.ExecutorConfig's.
name: ray
