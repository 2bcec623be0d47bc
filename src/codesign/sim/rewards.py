"""Per-step rewards, as the supplementary gives them.

All three grasp types share the grasp-phase reward ``-0.01 I_sc + 0.01 r_to`` and
the perturbation reward ``I_v m_f 1e-5 - 0.05 (1 - I_v) + r_to 1e-5``; they
differ in the vicinity check I_v, which each grasp task owns
(:meth:`codesign.sim.grasps.GraspTask.in_vicinity`). Distances in m, angles in rad.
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
