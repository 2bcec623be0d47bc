"""The design space: theta in [0, 1]^185 and the hand it describes.

Public API: ``DIM``, ``N_MORPHOLOGY``, ``N_CONTROL``, ``GRASP_TYPES``, ``LAYOUT``,
``Design``, ``decode``, ``encode``, ``morphology_cost``, ``random_feasible``, ``reference_theta``,
``reference_design``, ``MIN_FINGER_SEPARATION_DEG``; ``codesign.design.structure``: which
coordinates a given hand reads (``live_mask``, ``canonical``, the grasp-type blocks).
"""

from codesign.design.hand import (
    JOINT_RANGE,
    MIN_FINGER_SEPARATION_DEG,
    PALM_RADIUS,
    PALM_THICKNESS,
    Design,
    check_fingers,
    check_theta,
    decode,
    encode,
    morphology_cost,
    random_feasible,
)
from codesign.design.layout import DIM, GRASP_TYPES, LAYOUT, N_CONTROL, N_MORPHOLOGY
from codesign.design.reference import reference_design, reference_theta

__all__ = [
    "DIM",
    "GRASP_TYPES",
    "JOINT_RANGE",
    "LAYOUT",
    "MIN_FINGER_SEPARATION_DEG",
    "N_CONTROL",
    "N_MORPHOLOGY",
    "PALM_RADIUS",
    "PALM_THICKNESS",
    "Design",
    "check_fingers",
    "check_theta",
    "decode",
    "encode",
    "morphology_cost",
    "random_feasible",
    "reference_design",
    "reference_theta",
]
