"""One run from the command line: ``python -m codesign`` (``codesign.run.main.cli``).

``run.main`` is the Hydra entry point (validation, preflight, one line for a refused
run); ``run.job`` builds one job from its config, runs the optimization loop of
:mod:`codesign.app`, tracks it in MLflow and keeps its record (:mod:`codesign.results`);
``run.faults`` runs it with kill points for the fault tests.
"""
