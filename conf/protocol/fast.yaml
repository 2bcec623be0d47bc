name: fast
overrides: {}   # e.g. protocol.overrides.solver_iterations=100
