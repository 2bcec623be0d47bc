"""The hand-made reference design: a hand that should grasp well.

Three fingers at 0/120/240 degrees with two segments each, strong joints and
high friction; every grasp type curls the palm joints inward at full speed and holds
the fingertip joints straight. Its
theta is ``reference_theta()``; ``docs/design.md`` documents it, and the
calibration (``docs/world.md``, "Calibration") shows how it does.
"""

from __future__ import annotations

import numpy as np

from codesign.design.hand import Design, encode
from codesign.design.layout import GRASP_TYPES

#: palm, self, tip: the palm joints full speed inward, the tips held (two segments: no
#: finger-self joint, self 0)
_CURL: tuple[float, float, float] = (1.0, 0.0, 0.0)


def reference_design() -> Design:
    """The reference hand as a Design (see the module docstring)."""
    n = 3
    return Design(
        segments=(2,) * n,
        hand_height=0.0,
        segment_mass=1.0,
        segment_lengths=((1.5, 1.5),) * n,
        segment_radii=((0.3, 0.3),) * n,
        tip_radii=(0.35,) * n,
        lateral_friction=5.0,
        spinning_friction=1.0,
        max_velocity=1.0,
        damping=1.0,
        max_effort=4000.0,
        mount_angles=(0.0, 120.0, 240.0),
        controls=tuple((_CURL,) * n for _ in GRASP_TYPES),
    )


def reference_theta() -> np.ndarray:
    """theta (shape (185,)) of the reference design."""
    return encode(reference_design())
