# executor=ray [executor.address=ray://head:10001]; null starts a local Ray
name: ray
workers: 2
address: null
