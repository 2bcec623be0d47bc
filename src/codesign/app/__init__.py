"""The Hydra app: config schema, the optimization loop, MLflow tracking, resume.

Entry point: ``python -m codesign`` (``codesign.app.main.cli``).
"""
