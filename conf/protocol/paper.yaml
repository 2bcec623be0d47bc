name: paper
overrides: {}   # e.g. protocol.overrides.solver_iterations=100
