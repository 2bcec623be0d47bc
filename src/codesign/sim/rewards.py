"""Per-step rewards and the vicinity check I_v, as the supplementary gives them.

All three grasp types share the grasp-phase reward ``-0.01 I_sc + 0.01 r_to`` and
the perturbation reward ``I_v m_f 1e-5 - 0.05 (1 - I_v) + r_to 1e-5``; they
differ in the vicinity check. Distances in m, angles in rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

TWO_PI = 2 * math.pi

SELF_COLLISION_PENALTY = 0.01
TIP_CONTACT_BONUS = 0.01
PERTURB_FORCE_WEIGHT = 1e-5
OUT_OF_VICINITY_PENALTY = 0.05
PERTURB_TIP_WEIGHT = 1e-5

# (xy radius, z rule) per grasp type, supplementary "Detailed Reward Function"
POWER_XY, POWER_Z = 3.0, 1.0
PINCH_XY, PINCH_MIN_LIFT = 2.0, 0.05
LATERAL_XY, LATERAL_Z, LATERAL_MAX_TURN = 3.0, 0.3, 2.5


def grasp_reward(self_collision: bool, tip_ratio: float) -> float:
    """Per-step reward before the perturbations."""
    return -SELF_COLLISION_PENALTY * float(self_collision) + TIP_CONTACT_BONUS * tip_ratio


def perturb_reward(in_vicinity: bool, force: float, tip_ratio: float) -> float:
    """Per-step reward during the perturbations; ``force`` is m_f in N."""
    if in_vicinity:
        return force * PERTURB_FORCE_WEIGHT + tip_ratio * PERTURB_TIP_WEIGHT
    return -OUT_OF_VICINITY_PENALTY + tip_ratio * PERTURB_TIP_WEIGHT


def orientation_change(start_euler: Sequence[float], euler: Sequence[float]) -> float:
    """d_orn: total absolute difference of roll, pitch and yaw, each wrapped to [0, pi]."""
    total = 0.0
    for a, b in zip(start_euler, euler, strict=True):
        diff = abs(b - a) % TWO_PI
        total += min(diff, TWO_PI - diff)
    return total


def in_vicinity(grasp_type: str, start: Sequence[float], position: Sequence[float],
                start_euler: Sequence[float], euler: Sequence[float]) -> bool:
    """I_v: the object is near where it started (lifted, for pinch).

    The xy rule is a Euclidean distance in the horizontal plane. Plain floats on
    purpose: this runs every perturbation step.
    """
    dx, dy, dz = position[0] - start[0], position[1] - start[1], position[2] - start[2]
    xy = math.hypot(dx, dy)
    if grasp_type == "power":
        return xy <= POWER_XY and abs(dz) <= POWER_Z
    if grasp_type == "pinch":
        return xy <= PINCH_XY and dz >= PINCH_MIN_LIFT
    if grasp_type == "lateral":
        return (xy <= LATERAL_XY and abs(dz) <= LATERAL_Z
                and orientation_change(start_euler, euler) < LATERAL_MAX_TURN)
    raise ValueError(f"unknown grasp type {grasp_type!r}")


def vicinity_floor(grasp_type: str) -> float:
    """The lowest height change (m) from the start that is still in the vicinity."""
    floors = {"power": -POWER_Z, "pinch": PINCH_MIN_LIFT, "lateral": -LATERAL_Z}
    if grasp_type not in floors:
        raise ValueError(f"unknown grasp type {grasp_type!r}")
    return floors[grasp_type]


def perturb_directions(n: int) -> np.ndarray:
    """The n perturbation directions, unit vectors, shape (n, 3).

    For n = 8 these are the cube corners (every octant once), in a fixed order;
    other n use a Fibonacci sphere.
    """
    if n == 8:
        corners = np.array([[x, y, z] for x in (1, -1) for y in (1, -1) for z in (1, -1)], float)
        return corners / math.sqrt(3)
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azimuth = math.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                     np.cos(polar)], axis=1)


def worst_reward(grasp_steps: int, perturb_steps: int) -> float:
    """Reward of a trial that produced none (it blew up, raised or killed its worker):
    every grasp step in self-collision, every perturbation step out of the vicinity."""
    return -(SELF_COLLISION_PENALTY * grasp_steps + OUT_OF_VICINITY_PENALTY * perturb_steps)
