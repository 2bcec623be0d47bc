name: process
workers: 2
address: null
