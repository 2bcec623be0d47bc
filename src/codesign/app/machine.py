"""The machine a run's process evaluates on: its CPU and the float kernels its libraries pick.

Another CPU, BLAS or thread count can change a design's numbers in the last digits (numpy's
SIMD kernels, BLAS's, torch's); the files that identify a run do not depend on them (the
object files are written in a canonical form), so a run continues anywhere. Each process
that makes or continues a run adds one entry, a *segment*, to its record
(``RunRecord.meta["machines"]``), so that a reader sees where a run moved.
"""

from __future__ import annotations

import platform
from importlib import metadata
from pathlib import Path
from typing import Any

#: The libraries whose versions a segment notes (those that decide a design's numbers).
LIBRARIES = ("numpy", "torch", "pybullet", "botorch", "cma", "scipy", "optuna", "nevergrad")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's word for it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def numpy_kernels() -> list[str]:
    """The SIMD targets numpy dispatches to on this CPU (e.g. ``["X86_V3"]``, or with
    AVX-512 ``["X86_V3", "X86_V4", ...]``); empty where numpy does not say."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return []
    return [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]


def blas() -> list[str]:
    """Each BLAS or OpenMP pool the process loaded (numpy's and torch's may differ):
    ``"openblas 0.3.31 Haswell, 1 thread(s)"``."""
    from threadpoolctl import threadpool_info

    return [" ".join(str(p[k]) for k in ("internal_api", "version", "architecture") if p.get(k))
            + f", {p.get('num_threads')} thread(s)" for p in threadpool_info()]


def segment(first: int) -> dict[str, Any]:
    """This process's machine, from evaluation ``first`` (1-based) on.

    Returns:
        ``{"from": first, "cpu", "machine", "numpy_kernels", "torch_kernels", "blas",
        "python", "libraries": {name: version}}``.
    """
    import torch

    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return {"from": first, "cpu": cpu_model(), "machine": platform.machine(),
            "numpy_kernels": numpy_kernels(),
            "torch_kernels": torch.backends.cpu.get_cpu_capability(), "blas": blas(),
            "python": platform.python_version(), "libraries": versions}


def same_machine(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two segments ran on the same kind of machine (all but ``from``)."""
    return {k: v for k, v in a.items() if k != "from"} == \
        {k: v for k, v in b.items() if k != "from"}
