"""Resume state as strict JSON: reading it builds only data, never runs code.

An optimizer's ``state_dict()`` is plain data with tensors in it (LABO adds its
network's weights and Adam's moments, whose dicts have integer keys). It is
written as standard JSON (no NaN literals): dicts with string keys stay
objects, and everything JSON lacks becomes a one-key object whose key is a
marker: ``{"__tensor__": {...}}`` (dtype, shape, little-endian bytes in
base64), ``{"__ndarray__": ...}``, ``{"__tuple__": [...]}``,
``{"__dict__": [[key, value], ...]}`` (non-string keys, or a key that looks
like a marker) and ``{"__float__": "nan" | "inf" | "-inf"}``. Decoding accepts
only these, with dtypes from a fixed list, so a file from an untrusted
artifact store can at worst be refused. The same encoding can sit inside a
run record: it is plain data.
"""

from __future__ import annotations

import base64
import json
import math
import sys
from typing import Any

import numpy as np

FORMAT = "codesign-state/1"
# torch is imported only to read a tensor (a process that never made one, such as the
# report or ``results list``, starts without it); these are the dtypes a tensor may have.
_TORCH_DTYPES = ("float16", "bfloat16", "float32", "float64", "int8", "int16", "int32",
                 "int64", "uint8", "bool")
_NUMPY_DTYPES = ("float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8",
                 "uint16", "uint32", "uint64", "bool")
_MARKERS = ("__tensor__", "__ndarray__", "__tuple__", "__dict__", "__float__")


class StateError(ValueError):
    """A state file that is not valid resume state (truncated, foreign or tampered with)."""


def _float(x: float) -> float | dict[str, str]:
    return x if math.isfinite(x) else {"__float__": repr(x)}


def encode(value: Any, where: str = "state") -> Any:
    """``value`` as JSON-ready data (see the module docstring).

    Raises:
        TypeError: a value of another type, naming where it sits.
    """
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, np.generic):
        return encode(value.item(), where)
    torch = sys.modules.get("torch")  # a tensor exists only where torch is imported
    if torch is not None and isinstance(value, torch.Tensor):
        flat = value.detach().cpu().contiguous().reshape(-1)
        raw = flat.view(torch.uint8).numpy().tobytes() if flat.numel() else b""
        return {"__tensor__": {"dtype": str(value.dtype).removeprefix("torch."),
                               "shape": list(value.shape),
                               "data": base64.b64encode(raw).decode("ascii")}}
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value).astype(value.dtype.newbyteorder("<"), copy=False)
        return {"__ndarray__": {"dtype": array.dtype.name, "shape": list(array.shape),
                                "data": base64.b64encode(array.tobytes()).decode("ascii")}}
    if isinstance(value, list):
        return [encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, dict):
        if all(isinstance(k, str) and k not in _MARKERS for k in value):
            return {k: encode(v, f"{where}.{k}") for k, v in value.items()}
        return {"__dict__": [[encode(k, where), encode(v, f"{where}[{k!r}]")]
                             for k, v in value.items()]}
    raise TypeError(f"{where}: a {type(value).__name__} cannot be written as resume state")


def _buffer(spec: Any, allowed: Any) -> tuple[str, list[int], bytes]:
    if not isinstance(spec, dict) or set(spec) != {"dtype", "shape", "data"}:
        raise StateError("an array entry needs exactly dtype, shape and data")
    dtype, shape = spec["dtype"], spec["shape"]
    if dtype not in allowed:
        raise StateError(f"array dtype {dtype!r} is not allowed")
    if not isinstance(shape, list) or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise StateError(f"array shape {shape!r} is not a list of sizes")
    try:
        raw = base64.b64decode(spec["data"], validate=True)
    except (TypeError, ValueError) as err:
        raise StateError(f"array data is not base64 ({err})") from err
    return dtype, shape, raw


def decode(data: Any) -> Any:
    """The value ``encode`` wrote.

    Raises:
        StateError: anything ``encode`` cannot have written.
    """
    if data is None or isinstance(data, bool | int | float | str):
        return data
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        raise StateError(f"unexpected {type(data).__name__} in state")
    if len(data) != 1 or next(iter(data)) not in _MARKERS:
        return {k: decode(v) for k, v in data.items()}
    (marker, body), = data.items()
    if marker == "__float__":
        if body not in ("nan", "inf", "-inf"):
            raise StateError(f"unknown float {body!r}")
        return float(body)
    if marker == "__tuple__":
        if not isinstance(body, list):
            raise StateError("a tuple entry needs a list")
        return tuple(decode(v) for v in body)
    if marker == "__dict__":
        if not isinstance(body, list) or not all(isinstance(p, list) and len(p) == 2
                                                 for p in body):
            raise StateError("a dict entry needs a list of [key, value] pairs")
        return {decode(k): decode(v) for k, v in body}
    if marker == "__ndarray__":
        dtype, shape, raw = _buffer(body, _NUMPY_DTYPES)
        kind = np.dtype(dtype).newbyteorder("<")
        if len(raw) != kind.itemsize * math.prod(shape):
            raise StateError(f"array data holds {len(raw)} bytes, not {dtype} {shape}")
        return np.frombuffer(raw, dtype=kind).astype(dtype).reshape(shape)
    import torch

    dtype, shape, raw = _buffer(body, _TORCH_DTYPES)
    kind = getattr(torch, dtype)
    size = torch.empty((), dtype=kind).element_size()
    if len(raw) != size * math.prod(shape):
        raise StateError(f"tensor data holds {len(raw)} bytes, not {dtype} {shape}")
    if not raw:
        return torch.empty(shape, dtype=kind)
    return torch.frombuffer(bytearray(raw), dtype=torch.uint8).view(kind).reshape(shape).clone()


def dumps(run_id: str, evaluations: int, state: dict[str, Any]) -> str:
    """The state file of run ``run_id`` after ``evaluations`` told evaluations."""
    if sys.byteorder != "little":
        raise RuntimeError("resume state is written little-endian; this machine is big-endian")
    payload = {"format": FORMAT, "run_id": run_id, "evaluations": evaluations,
               "state": encode(state)}
    return json.dumps(payload, allow_nan=False, separators=(",", ":"))


def loads(text: str, run_id: str) -> tuple[int, dict[str, Any]]:
    """``(evaluations, state)`` from a state file of run ``run_id``.

    Raises:
        StateError: not valid JSON state (e.g. an upload cut short), another format,
            or another run's state.
    """
    def no_constants(name: str) -> None:
        raise StateError(f"non-standard JSON constant {name}")

    try:
        payload = json.loads(text, parse_constant=no_constants)
    except json.JSONDecodeError as err:
        raise StateError(f"not complete JSON ({err})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise StateError(f"not a {FORMAT} file")
    if payload.get("run_id") != run_id:
        raise StateError(f"state of run {payload.get('run_id')!r}, not of {run_id!r}")
    evaluations = payload.get("evaluations")
    if not isinstance(evaluations, int) or isinstance(evaluations, bool) or evaluations < 0:
        raise StateError(f"evaluations {evaluations!r} is not a count")
    state = decode(payload.get("state"))
    if not isinstance(state, dict):
        raise StateError("the state is not a mapping")
    return evaluations, state
