"""Which coordinates of theta shape a hand: live masks, the canonical form, the blocks of
each grasp type and the always-inert dimensions.

A coordinate is *live* for a design when changing it (alone) can change the decoded
``Design``; the others are *inert* for it. ``decode`` reads, for a hand of ``n`` fingers
(``n`` from theta, or fixed by ``fingers``) whose finger ``i`` has ``s_i`` segments:

* every scalar block (height, mass, frictions, joint limits, damping, effort);
* the finger count, unless ``fingers`` fixes it;
* per used finger ``i < n``: its segment count, its tip radius, its mount offset, the
  length and radius of its slots ``j < s_i``, and per grasp type its palm and tip target
  velocities, and its self velocity only when ``s_i > 2`` (a 2-segment finger has no
  finger-self joint).

Always inert (``ALWAYS_INERT``, 33 dims): segment slots 7-8 of every finger in both size
blocks (24) and the reserved control dimensions of every grasp type (9).

``canonical`` sets the inert coordinates to ``INERT_VALUE`` (0.5, what ``encode`` writes)
and the live integer coordinates (finger and segment counts) to the centre of their bin,
so two thetas of the same hand are one point: ``decode(canonical(t, k), k) == decode(t, k)``
and ``canonical`` is idempotent.
"""

from __future__ import annotations

import numpy as np

from codesign.design.hand import check_fingers, check_theta
from codesign.design.layout import (
    CONTROL_GROUPS,
    CONTROL_RESERVED,
    DIM,
    GRASP_TYPES,
    LAYOUT,
    MAX_FINGERS,
    MAX_SEGMENTS,
    N_MORPHOLOGY,
    SEGMENT_SLOTS,
)

__all__ = [
    "ALWAYS_INERT",
    "CONTROL",
    "INERT_VALUE",
    "MAYBE_LIVE",
    "MORPHOLOGY",
    "canonical",
    "grasp_inputs",
    "live_mask",
]

#: The value ``canonical`` gives an inert coordinate (``encode``'s for unused dimensions).
INERT_VALUE = 0.5
_SCALARS = ("hand_height", "segment_mass", "lateral_friction", "spinning_friction",
            "max_velocity", "damping", "max_effort")
_PER_FINGER = ("n_segments", "tip_radius", "mount_offset")
_SIZES = ("segment_length", "segment_radius")
_SELF = CONTROL_GROUPS.index("self")


def _readonly(index: np.ndarray) -> np.ndarray:
    index.flags.writeable = False
    return index


def _always_inert() -> np.ndarray:
    dims = []
    for name in _SIZES:
        slots = np.arange(LAYOUT.slice(name).start, LAYOUT.slice(name).stop)
        dims.append(slots.reshape(MAX_FINGERS, SEGMENT_SLOTS)[:, MAX_SEGMENTS:].ravel())
    for grasp in GRASP_TYPES:
        dims.append(np.arange(LAYOUT.slice(f"control_{grasp}").stop - CONTROL_RESERVED,
                              LAYOUT.slice(f"control_{grasp}").stop))
    return np.sort(np.concatenate(dims))


#: Indices of the morphology dimensions, shape (122,).
MORPHOLOGY: np.ndarray = _readonly(np.arange(N_MORPHOLOGY))
#: Per grasp type, the indices of its control block, shape (21,) each.
CONTROL: dict[str, np.ndarray] = {
    g: _readonly(np.arange(LAYOUT.slice(f"control_{g}").start, LAYOUT.slice(f"control_{g}").stop))
    for g in GRASP_TYPES
}
#: Indices of the dimensions no design reads, shape (33,).
ALWAYS_INERT: np.ndarray = _readonly(_always_inert())
#: Indices of the dimensions some design reads, shape (152,): the complement of
#: ``ALWAYS_INERT``.
MAYBE_LIVE: np.ndarray = _readonly(np.setdiff1d(np.arange(DIM), ALWAYS_INERT))


def grasp_inputs(grasp: str) -> np.ndarray:
    """Indices (sorted) of what grasp type ``grasp``'s trials can depend on: the morphology
    dims and its own control dims, without ``ALWAYS_INERT``; shape (131,)."""
    if grasp not in CONTROL:
        raise ValueError(f"grasp type must be one of {GRASP_TYPES}, got {grasp!r}")
    return np.intersect1d(np.concatenate([MORPHOLOGY, CONTROL[grasp]]), MAYBE_LIVE)


def _rows(theta: np.ndarray, fingers: int | None) -> np.ndarray:
    """``theta`` (185,) or (n, 185) as checked rows, shape (n, 185)."""
    check_fingers(fingers)
    arr = np.asarray(theta, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != DIM:
        raise ValueError(f"theta must have shape ({DIM},) or (n, {DIM}), got {arr.shape}")
    rows = arr.reshape(-1, DIM)
    for row in rows:
        check_theta(row)
    return rows


def _block_masks(rows: np.ndarray, fingers: int | None) -> dict[str, np.ndarray]:
    """Per block of the layout, which of its coordinates are live, shape (n, size)."""
    n = len(rows)
    count = (np.full(n, fingers) if fingers is not None
             else LAYOUT.block("n_fingers").to_value(rows[:, LAYOUT.slice("n_fingers")])[:, 0])
    used = np.arange(MAX_FINGERS)[None, :] < count[:, None]  # (n, fingers)
    segments = LAYOUT.block("n_segments").to_value(rows[:, LAYOUT.slice("n_segments")])
    slots = used[:, :, None] & (np.arange(SEGMENT_SLOTS)[None, None, :] < segments[:, :, None])
    groups = np.repeat(used[:, :, None], len(CONTROL_GROUPS), axis=2)
    groups[:, :, _SELF] &= segments > 2
    control = np.concatenate([groups.reshape(n, -1), np.zeros((n, CONTROL_RESERVED), bool)], 1)
    masks = {name: np.ones((n, 1), bool) for name in _SCALARS}
    masks["n_fingers"] = np.full((n, 1), fingers is None)
    masks.update({name: used for name in _PER_FINGER})
    masks.update({name: slots.reshape(n, -1) for name in _SIZES})
    masks.update({f"control_{g}": control for g in GRASP_TYPES})
    return masks


def live_mask(theta: np.ndarray, fingers: int | None = None) -> np.ndarray:
    """Which coordinates ``decode(theta, fingers)`` reads (see the module docstring).

    Args:
        theta: one design (185,) or designs (n, 185) in [0, 1].
        fingers: the finger count fixed by the run (2..6), or None to read it from theta.

    Returns:
        Booleans of theta's shape.

    Raises:
        ValueError: theta of the wrong shape, with NaN or outside [0, 1]; bad ``fingers``.
    """
    rows = _rows(theta, fingers)
    masks = _block_masks(rows, fingers)
    mask = np.concatenate([masks[b.name] for b in LAYOUT.blocks], axis=1)
    return mask.reshape(np.shape(theta))


def canonical(theta: np.ndarray, fingers: int | None = None) -> np.ndarray:
    """The representative of theta's hand: inert coordinates at ``INERT_VALUE``, live
    integer coordinates at the centre of their bin, the others as given.

    Args:
        theta: one design (185,) or designs (n, 185) in [0, 1].
        fingers: the finger count fixed by the run (2..6), or None to read it from theta.

    Returns:
        An array of theta's shape; ``decode(canonical(theta, k), k) == decode(theta, k)``.
    """
    rows = _rows(theta, fingers)
    mask = live_mask(rows, fingers)
    out = np.where(mask, rows, INERT_VALUE)
    for block in LAYOUT.blocks:
        if block.integer:
            s = LAYOUT.slice(block.name)
            centre = block.to_unit(block.to_value(rows[:, s]))
            out[:, s] = np.where(mask[:, s], centre, INERT_VALUE)
    return out.reshape(np.shape(theta))
