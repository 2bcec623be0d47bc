"""Benchmark scripts, each run as ``python benchmarks/NAME.py`` (its docstring says how);
the tests import their harnesses as ``benchmarks.NAME``."""
