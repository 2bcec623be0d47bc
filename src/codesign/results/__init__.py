"""Run records under ``results/`` (meant to be committed) and their MLflow mirror:
``record`` (the format), ``store`` (records into an MLflow store), ``python -m
codesign.results`` (load, list)."""
