"""Compile a Design to URDF: one pure function, no randomness, stable bytes.

Kinematics (palm frame: z along the palm normal, the side the fingers point to):

* ``palm``: a thin cylinder of radius ``PALM_RADIUS`` and thickness
  ``PALM_THICKNESS``, its top face at z = 0. It is the base link.
* finger ``i`` is mounted on the palm rim at ``mount_angles[i]``; it starts
  straight along +z. Its joints ``finger{i}_joint{k}`` are revolute about the
  rim tangent, so a positive angle curls the finger towards the palm centre.
  Joint 1 is the palm-finger joint, the last joint the fingertip joint.
* ``finger{i}_seg{k}``: a cylinder of the segment's length and radius, from its
  joint up to the next one; ``finger{i}_tip``: a sphere fixed at the end of the
  last segment.

Every movable joint takes the design's damping, effort and velocity limits and
the fixed range ``JOINT_RANGE`` (rad). Masses: ``segment_mass`` per segment,
``TIP_MASS_FRACTION`` of it per tip, ``PALM_MASS`` for the palm (the palm is
fixed in every trial, so its mass does not act).
"""

from __future__ import annotations

import math

from codesign.design.hand import Design

PALM_RADIUS = 2.0  # m
PALM_THICKNESS = 0.2  # m
PALM_MASS = 10.0  # kg
TIP_MASS_FRACTION = 0.25
JOINT_RANGE = (-math.pi / 2, math.pi / 2)  # rad, every movable joint


def _f(x: float) -> str:
    """Stable text for a float (9 significant digits, no '-0')."""
    text = f"{x:.9g}"
    return "0" if text == "-0" else text


def _cylinder_inertia(mass: float, radius: float, length: float) -> str:
    side = mass * (3 * radius**2 + length**2) / 12
    axial = mass * radius**2 / 2
    return (
        f'<inertia ixx="{_f(side)}" ixy="0" ixz="0" iyy="{_f(side)}" iyz="0" izz="{_f(axial)}"/>'
    )


def _link(name: str, shape: str, origin_z: float, mass: float, inertia: str, design: Design) -> str:
    origin = f'<origin xyz="0 0 {_f(origin_z)}" rpy="0 0 0"/>'
    return (
        f'  <link name="{name}">\n'
        f"    <contact><lateral_friction value=\"{_f(design.lateral_friction)}\"/>"
        f"<spinning_friction value=\"{_f(design.spinning_friction)}\"/></contact>\n"
        f"    <inertial>{origin}<mass value=\"{_f(mass)}\"/>{inertia}</inertial>\n"
        f"    <visual>{origin}<geometry>{shape}</geometry></visual>\n"
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        f"  </link>\n"
    )


def design_to_urdf(design: Design) -> str:
    """The URDF text of ``design`` (see the module docstring for conventions)."""
    parts = ['<?xml version="1.0"?>\n<robot name="codesign_hand">\n']
    palm_shape = f'<cylinder radius="{_f(PALM_RADIUS)}" length="{_f(PALM_THICKNESS)}"/>'
    parts.append(
        _link("palm", palm_shape, -PALM_THICKNESS / 2, PALM_MASS,
              _cylinder_inertia(PALM_MASS, PALM_RADIUS, PALM_THICKNESS), design)
    )
    lo, hi = JOINT_RANGE
    for i in range(design.n_fingers):
        finger = f"finger{i + 1}"
        angle = math.radians(design.mount_angles[i])
        parent = "palm"
        origin = (
            f'<origin xyz="{_f(PALM_RADIUS * math.cos(angle))} '
            f'{_f(PALM_RADIUS * math.sin(angle))} 0" '
            f'rpy="0 0 {_f(angle)}"/>'
        )
        for k, (length, radius) in enumerate(
            zip(design.segment_lengths[i], design.segment_radii[i], strict=True), start=1
        ):
            link = f"{finger}_seg{k}"
            shape = f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'
            parts.append(_link(link, shape, length / 2, design.segment_mass,
                               _cylinder_inertia(design.segment_mass, radius, length), design))
            parts.append(
                f'  <joint name="{finger}_joint{k}" type="revolute">\n'
                f'    <parent link="{parent}"/><child link="{link}"/>{origin}\n'
                f'    <axis xyz="0 -1 0"/>\n'
                f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(design.max_effort)}" '
                f'velocity="{_f(design.max_velocity)}"/>\n'
                f'    <dynamics damping="{_f(design.damping)}" friction="0"/>\n'
                f"  </joint>\n"
            )
            parent = link
            origin = f'<origin xyz="0 0 {_f(length)}" rpy="0 0 0"/>'
        tip_radius = design.tip_radii[i]
        tip_mass = TIP_MASS_FRACTION * design.segment_mass
        tip_inertia = 0.4 * tip_mass * tip_radius**2
        parts.append(
            _link(f"{finger}_tip", f'<sphere radius="{_f(tip_radius)}"/>', 0.0, tip_mass,
                  f'<inertia ixx="{_f(tip_inertia)}" ixy="0" ixz="0" iyy="{_f(tip_inertia)}" '
                  f'iyz="0" izz="{_f(tip_inertia)}"/>', design)
        )
        parts.append(
            f'  <joint name="{finger}_tip_joint" type="fixed">\n'
            f'    <parent link="{parent}"/><child link="{finger}_tip"/>{origin}\n'
            f"  </joint>\n"
        )
    parts.append("</robot>\n")
    return "".join(parts)
