"""A hand as MuJoCo's MJCF: the same links, joints and limits as its URDF.

Written from the ``Design`` (not converted from the URDF), in the URDF's conventions
(``codesign.design.hand``): the palm is fixed to the world with its top face at z = 0,
each segment a body with one hinge ``finger<i>_joint<k>`` about its local -y axis (a
positive angle curls the finger inwards), range ``JOINT_RANGE``, the design's damping
and no joint friction; each link's mass and inertia are the URDF's.

* **Contacts**: as PyBullet's self-collision without parents, no two links joined by a
  joint touch (the palm, fixed to the world, is excluded from its fingers' first
  segments explicitly, as MuJoCo does not exclude a world-fixed parent). Every geom has
  ``condim="4"`` and friction (lateral, spinning, 0): MuJoCo's sliding and torsional
  coefficients take the design's lateral and spinning friction; rolling friction is 0,
  as PyBullet's default.
* **Actuators**: one ``<velocity>`` actuator per joint, named after it, control range
  +-``max_velocity`` (rad/s; MuJoCo has no joint velocity limit), force range
  +-``max_effort`` (N m) and gain ``kv = max_effort / (VELOCITY_SLIP max_velocity)``
  (N m s/rad): the full effort at a velocity error of half the velocity limit. PyBullet's
  velocity motor holds its target exactly up to the effort limit; this servo follows it
  within a few percent under gravity, and a stiffer one chatters at the 2 ms step
  (``implicitfast`` integration keeps it stable short of the force limit).
"""

from __future__ import annotations

import math

from codesign.design.hand import (
    JOINT_RANGE,
    PALM_MASS,
    PALM_RADIUS,
    PALM_THICKNESS,
    TIP_MASS_FRACTION,
    Design,
    _f,
    link_rgba,
    rgba_text,
)

TIMESTEP = 0.002  # s
VELOCITY_SLIP = 0.5  # the velocity error, as a share of the velocity limit, that takes full effort


def _inertial(mass: float, radius: float, length: float | None, z: float) -> str:
    """A solid cylinder's (``length``) or sphere's (None) inertial element at height z."""
    if length is None:
        side = axial = 0.4 * mass * radius**2
    else:
        side, axial = mass * (3 * radius**2 + length**2) / 12, mass * radius**2 / 2
    return (f'<inertial pos="0 0 {_f(z)}" mass="{_f(mass)}" '
            f'diaginertia="{_f(side)} {_f(side)} {_f(axial)}"/>')


def _geom(name: str, shape: str, size: tuple[float, ...], z: float) -> str:
    """A geom of the hand class; ``size`` in MuJoCo's form (radius, half length) (m)."""
    return (f'<geom name="{name}" type="{shape}" size="{" ".join(_f(s) for s in size)}" '
            f'pos="0 0 {_f(z)}" material="{name}" class="hand"/>')


def _finger(design: Design, i: int) -> list[str]:
    """The nested bodies of finger ``i`` (0-based), as lines indented under the palm."""
    finger, angle = f"finger{i + 1}", math.radians(design.mount_angles[i])
    lines, depth = [], 3
    pos = f"{_f(PALM_RADIUS * math.cos(angle))} {_f(PALM_RADIUS * math.sin(angle))} 0"
    rotation = f' euler="0 0 {_f(angle)}"'
    for k, (length, radius) in enumerate(
            zip(design.segment_lengths[i], design.segment_radii[i], strict=True), start=1):
        pad, name = "  " * depth, f"{finger}_seg{k}"
        lines += [f'{pad}<body name="{name}" pos="{pos}"{rotation}>',
                  f'{pad}  <joint name="{finger}_joint{k}" class="hand"/>',
                  f'{pad}  {_inertial(design.segment_mass, radius, length, length / 2)}',
                  f'{pad}  {_geom(name, "cylinder", (radius, length / 2), length / 2)}']
        pos, rotation, depth = f"0 0 {_f(length)}", "", depth + 1
    pad, tip, tip_radius = "  " * depth, f"{finger}_tip", design.tip_radii[i]
    lines += [f'{pad}<body name="{tip}" pos="{pos}">',
              f"{pad}  {_inertial(TIP_MASS_FRACTION * design.segment_mass, tip_radius, None, 0)}",
              f'{pad}  {_geom(tip, "sphere", (tip_radius,), 0)}',
              f"{pad}</body>"]
    for d in range(depth - 1, 2, -1):
        lines.append("  " * d + "</body>")
    return lines


def design_to_mjcf(design: Design) -> str:
    """The MJCF text of ``design`` (see the module docstring); stable bytes."""
    links = ["palm", *(f"finger{i + 1}_{part}" for i, n in enumerate(design.segments)
                       for part in [*(f"seg{k}" for k in range(1, n + 1)), "tip"])]
    joints = [f"finger{i + 1}_joint{k}" for i, n in enumerate(design.segments)
              for k in range(1, n + 1)]
    lo, hi = JOINT_RANGE
    kv = design.max_effort / (VELOCITY_SLIP * design.max_velocity)
    half = PALM_THICKNESS / 2
    friction = f"{_f(design.lateral_friction)} {_f(design.spinning_friction)} 0"
    lines = [
        '<mujoco model="codesign_hand">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(TIMESTEP)}" integrator="implicitfast"/>',
        "  <default>",
        '    <default class="hand">',
        f'      <joint type="hinge" axis="0 -1 0" range="{_f(lo)} {_f(hi)}" '
        f'damping="{_f(design.damping)}" frictionloss="0"/>',
        f'      <geom condim="4" friction="{friction}"/>',
        "    </default>",
        "  </default>",
        "  <asset>",
        *(f'    <material name="{link}" rgba="{rgba_text(link_rgba(link))}"/>' for link in links),
        "  </asset>",
        "  <worldbody>",
        '    <body name="palm">',
        f"      {_inertial(PALM_MASS, PALM_RADIUS, PALM_THICKNESS, -half)}",
        f'      {_geom("palm", "cylinder", (PALM_RADIUS, half), -half)}',
        *(line for i in range(design.n_fingers) for line in _finger(design, i)),
        "    </body>",
        "  </worldbody>",
        "  <contact>",
        *(f'    <exclude body1="palm" body2="finger{i + 1}_seg1"/>'
          for i in range(design.n_fingers)),
        "  </contact>",
        "  <actuator>",
        *(f'    <velocity name="{j}" joint="{j}" kv="{_f(kv)}" '
          f'ctrlrange="{_f(-design.max_velocity)} {_f(design.max_velocity)}" '
          f'forcerange="{_f(-design.max_effort)} {_f(design.max_effort)}"/>' for j in joints),
        "  </actuator>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"
