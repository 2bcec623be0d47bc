name: serial
workers: 1
address: null
