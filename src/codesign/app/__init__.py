"""The Hydra app: config schema, the optimization loop, MLflow tracking, resume.

Its entry point, ``python -m codesign``, is :mod:`codesign.run`.
"""
