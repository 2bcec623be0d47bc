# taskset=folder taskset.path=/abs/path/to/folder
name: folder
