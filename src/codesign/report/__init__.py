"""The paper's tables and convergence plots from MLflow runs (``python -m codesign.report``)."""
