"""A hand design: the decoded form of theta, with its cost and feasibility.

A ``Design`` holds only what the hand uses: parameters of fingers beyond
``n_fingers``, of segments beyond a finger's count and the self velocity of a
2-segment finger are dropped by ``decode`` (the velocity is held as 0) and filled
with the middle of their range by ``encode``. ``codesign.design.structure`` says
which coordinates of theta a given hand reads.

``Design.to_urdf`` compiles the hand to URDF: pure, no randomness, stable bytes.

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
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np

from codesign.design.layout import (
    CONTROL_GROUPS,
    DIM,
    GRASP_TYPES,
    LAYOUT,
    MAX_FINGERS,
    MAX_SEGMENTS,
    SEGMENT_SLOTS,
)

PALM_RADIUS = 2.0  # m
PALM_THICKNESS = 0.2  # m
PALM_MASS = 10.0  # kg
TIP_MASS_FRACTION = 0.25
JOINT_RANGE = (-math.pi / 2, math.pi / 2)  # rad, every movable joint
MIN_FINGER_SEPARATION_DEG = 12.0  # supplementary: reject fingers mounted closer than this
CostForm = Literal["total", "per_finger"]
_FLOAT_RTOL = 1e-9  # equality tolerance for physical values (encode/decode rounding)

FingerControl = tuple[float, float, float]  # (palm, self, tip) as fractions of max_velocity
PALM_RGBA = (0.55, 0.57, 0.6, 1.0)  # colour of the palm in exported files
FINGER_RGBA = ((0.85, 0.33, 0.1, 1.0), (0.0, 0.45, 0.74, 1.0), (0.47, 0.67, 0.19, 1.0),
               (0.93, 0.69, 0.13, 1.0), (0.49, 0.18, 0.56, 1.0), (0.3, 0.75, 0.93, 1.0))
TIP_RGBA = (0.2, 0.2, 0.2, 1.0)  # colour of every fingertip in exported files


@dataclass(frozen=True, eq=False)
class Design:
    """Everything a hand and its three open-loop controllers need.

    Lengths in metres, masses in kg, angles in degrees, velocities in rad/s.

    Attributes:
        segments: segment count of each finger; ``len(segments)`` is the finger count.
        hand_height: palm offset along its normal from the task's nominal pose (m).
        segment_mass: mass of every segment (kg).
        segment_lengths: per finger, the length of each segment (m).
        segment_radii: per finger, the radius of each segment (m).
        tip_radii: radius of each finger's sphere tip (m).
        lateral_friction, spinning_friction: friction coefficients of the hand links.
        max_velocity: joint velocity limit (rad/s).
        damping: joint damping (N m s / rad).
        max_effort: joint torque limit (N m).
        mount_angles: where each finger sits on the palm rim (deg); finger i lies in
            its sector [360 i / n, 360 (i + 1) / n] (see ``layout``).
        controls: per grasp type (``GRASP_TYPES`` order), per finger, the target
            velocities of its (palm, self, tip) joints as fractions of ``max_velocity``;
            the self velocity of a 2-segment finger (which has no finger-self joint) is 0.
    """

    segments: tuple[int, ...]
    hand_height: float
    segment_mass: float
    segment_lengths: tuple[tuple[float, ...], ...]
    segment_radii: tuple[tuple[float, ...], ...]
    tip_radii: tuple[float, ...]
    lateral_friction: float
    spinning_friction: float
    max_velocity: float
    damping: float
    max_effort: float
    mount_angles: tuple[float, ...]
    controls: tuple[tuple[FingerControl, ...], ...]

    def __post_init__(self) -> None:
        n = len(self.segments)
        if not 2 <= n <= MAX_FINGERS:
            raise ValueError(f"a design has 2..{MAX_FINGERS} fingers, got {n}")
        if any(not 2 <= s <= MAX_SEGMENTS for s in self.segments):
            raise ValueError(f"each finger has 2..{MAX_SEGMENTS} segments, got {self.segments}")
        per_finger = {
            "segment_lengths": self.segment_lengths,
            "segment_radii": self.segment_radii,
            "tip_radii": self.tip_radii,
            "mount_angles": self.mount_angles,
        }
        for name, value in per_finger.items():
            if len(value) != n:
                raise ValueError(f"{name} needs one entry per finger ({n}), got {len(value)}")
        for name in ("segment_lengths", "segment_radii"):
            counts = tuple(len(f) for f in getattr(self, name))
            if counts != self.segments:
                raise ValueError(
                    f"{name} has {counts} entries per finger, segments are {self.segments}"
                )
        if len(self.controls) != len(GRASP_TYPES) or any(len(c) != n for c in self.controls):
            raise ValueError(f"controls need {len(GRASP_TYPES)} grasp types x {n} fingers")
        if any(c[i][1] != 0.0 for c in self.controls for i, s in enumerate(self.segments)
               if s == 2):
            raise ValueError("a finger of 2 segments has no finger-self joint: "
                             "its self velocity must be 0")

    # --- derived quantities -------------------------------------------------
    @property
    def n_fingers(self) -> int:
        return len(self.segments)

    @property
    def n_segments(self) -> int:
        """Total number of segments over all fingers."""
        return sum(self.segments)

    @property
    def cost(self) -> float:
        """Morphology cost, the supplementary's form (see ``morphology_cost``)."""
        return morphology_cost(self, "total")

    @property
    def rejection(self) -> str | None:
        """Why this design must never be simulated, or None when it may be."""
        return finger_spacing_rejection(self.mount_angles)

    def joint_velocities(self, grasp_type: str) -> tuple[float, ...]:
        """Target velocities (rad/s) of every movable joint, in URDF joint order.

        A finger's first joint takes its palm velocity, its last joint its tip
        velocity, and the joints between take its self velocity.
        """
        control = self.controls[GRASP_TYPES.index(grasp_type)]
        out: list[float] = []
        for n_seg, (palm, middle, tip) in zip(self.segments, control, strict=True):
            out.append(palm)
            out.extend([middle] * (n_seg - 2))
            out.append(tip)
        return tuple(v * self.max_velocity for v in out)

    def to_urdf(self, materials: bool = False) -> str:
        """This hand as a URDF string; the same design gives the same bytes.

        ``materials`` gives every visual a ``<material>`` colour (the palm grey, each
        finger its own colour, the tips dark); the simulator loads the plain one.
        """
        return design_to_urdf(self, materials)

    def summary(self) -> str:
        """A one-screen, human-readable description."""
        lines = [
            f"fingers   {self.n_fingers}",
            f"segments  {list(self.segments)} (total {self.n_segments})",
            f"cost      {self.cost:.3f}  "
            f"(per-finger form {morphology_cost(self, 'per_finger'):.3f})",
            f"rejection {self.rejection or 'none'}",
            f"mounts    {[round(a, 1) for a in self.mount_angles]} deg",
            f"lengths   {[[round(x, 2) for x in f] for f in self.segment_lengths]} m",
            f"radii     {[[round(x, 2) for x in f] for f in self.segment_radii]} m",
            f"tips      {[round(x, 2) for x in self.tip_radii]} m",
            f"mass {self.segment_mass:.2f} kg/segment, "
            f"friction {self.lateral_friction:.2f} lateral "
            f"{self.spinning_friction:.2f} spinning",
            f"joints    velocity <= {self.max_velocity:.2f} rad/s, "
            f"effort <= {self.max_effort:.0f} N m, "
            f"damping {self.damping:.3f}",
            f"height    {self.hand_height:+.2f} m",
        ]
        return "\n".join(lines)

    def __eq__(self, other: object) -> bool:
        """Equal structure, and physical values equal up to float rounding."""
        if not isinstance(other, Design):
            return NotImplemented
        return all(_close(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    __hash__ = None  # type: ignore[assignment]


def _close(a: object, b: object) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int) and isinstance(b, int):
        return a == b
    if isinstance(a, float | int) and isinstance(b, float | int):
        return math.isclose(a, b, rel_tol=_FLOAT_RTOL, abs_tol=_FLOAT_RTOL)
    return False


def morphology_cost(design: Design, form: CostForm = "total") -> float:
    """Morphology cost C of a design.

    ``"total"`` (supplementary): C = (n_f - 2) / 4 + (n_s - 3) / 3, n_s the total
    segment count. ``"per_finger"`` (main text): C = (n_f - 2) / 4 + sum_i (n_s,i - 3) / 3.
    """
    finger_term = (design.n_fingers - 2) / 4
    if form == "total":
        return finger_term + (design.n_segments - 3) / 3
    if form == "per_finger":
        return finger_term + sum((s - 3) / 3 for s in design.segments)
    raise ValueError(f"cost form must be 'total' or 'per_finger', got {form!r}")


def finger_spacing_rejection(mount_angles: tuple[float, ...]) -> str | None:
    """Reason to reject fingers mounted closer than 12 degrees apart, else None."""
    n = len(mount_angles)
    for i in range(n):
        for j in range(i + 1, n):
            gap = abs(mount_angles[i] - mount_angles[j]) % 360.0
            gap = min(gap, 360.0 - gap)
            if gap < MIN_FINGER_SEPARATION_DEG:
                return (
                    f"fingers {i + 1} and {j + 1} are mounted {gap:.1f} deg apart "
                    f"(minimum {MIN_FINGER_SEPARATION_DEG:g} deg)"
                )
    return None


def mount_angles(offsets: np.ndarray) -> tuple[float, ...]:
    """Mount angles (deg) of fingers whose sector offsets in [0, 1] are ``offsets`` (n,)."""
    n = len(offsets)
    return tuple(float(360.0 * (i + u) / n) for i, u in enumerate(offsets))


def mount_offsets(angles: tuple[float, ...]) -> np.ndarray:
    """Inverse of ``mount_angles``; each angle must lie in its finger's sector.

    Raises:
        ValueError: an angle outside ``[360 i / n, 360 (i + 1) / n]`` deg.
    """
    n = len(angles)
    offsets = np.array([a * n / 360.0 - i for i, a in enumerate(angles)])
    bad = np.flatnonzero((offsets < -1e-9) | (offsets > 1 + 1e-9))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"finger {i + 1} is mounted at {angles[i]:g} deg; with {n} fingers it must lie in "
            f"its sector [{360 * i / n:g}, {360 * (i + 1) / n:g}] deg"
        )
    return np.clip(offsets, 0.0, 1.0)


def check_theta(theta: np.ndarray) -> np.ndarray:
    """Validate theta and return it as a float array of shape (DIM,)."""
    arr = np.asarray(theta, dtype=float)
    if arr.shape != (DIM,):
        raise ValueError(f"theta must have shape ({DIM},), got {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"theta has NaN at indices {np.flatnonzero(np.isnan(arr)).tolist()[:10]}")
    bad = np.flatnonzero((arr < 0.0) | (arr > 1.0))
    if bad.size:
        raise ValueError(
            f"theta must lie in [0, 1]; index {bad[0]} is {arr[bad[0]]:g} ({bad.size} out of range)"
        )
    return arr


def check_fingers(fingers: int | None) -> None:
    if fingers is not None and (
        isinstance(fingers, bool)
        or not isinstance(fingers, int | np.integer)
        or not 2 <= fingers <= MAX_FINGERS
    ):
        raise ValueError(
            f"fingers must be None (free) or an integer in 2..{MAX_FINGERS}, got {fingers!r}"
        )


def decode(theta: np.ndarray, fingers: int | None = None) -> Design:
    """Map theta in [0, 1]^185 to a Design.

    Args:
        theta: design vector, shape (185,).
        fingers: fix the finger count (2..6) whatever theta says (the paper's
            ablation); None reads it from theta.

    Raises:
        ValueError: theta of the wrong shape, with NaN or outside [0, 1]; fingers outside 2..6.
    """
    theta = check_theta(theta)
    check_fingers(fingers)
    n = int(fingers) if fingers is not None else int(LAYOUT.values(theta, "n_fingers")[0])
    segments = tuple(int(s) for s in LAYOUT.values(theta, "n_segments")[:n])
    lengths = LAYOUT.values(theta, "segment_length").reshape(MAX_FINGERS, SEGMENT_SLOTS)
    radii = LAYOUT.values(theta, "segment_radius").reshape(MAX_FINGERS, SEGMENT_SLOTS)

    def scalar(name: str) -> float:
        return float(LAYOUT.values(theta, name)[0])

    controls = []
    for grasp in GRASP_TYPES:
        c = LAYOUT.values(theta, f"control_{grasp}")[: MAX_FINGERS * len(CONTROL_GROUPS)]
        c = c.reshape(MAX_FINGERS, len(CONTROL_GROUPS))
        c[: n][np.array(segments) == 2, CONTROL_GROUPS.index("self")] = 0.0  # no self joint
        controls.append(tuple(tuple(float(v) for v in c[i]) for i in range(n)))
    return Design(
        segments=segments,
        hand_height=scalar("hand_height"),
        segment_mass=scalar("segment_mass"),
        segment_lengths=tuple(tuple(float(x) for x in lengths[i, : segments[i]]) for i in range(n)),
        segment_radii=tuple(tuple(float(x) for x in radii[i, : segments[i]]) for i in range(n)),
        tip_radii=tuple(float(x) for x in LAYOUT.values(theta, "tip_radius")[:n]),
        lateral_friction=scalar("lateral_friction"),
        spinning_friction=scalar("spinning_friction"),
        max_velocity=scalar("max_velocity"),
        damping=scalar("damping"),
        max_effort=scalar("max_effort"),
        mount_angles=mount_angles(LAYOUT.values(theta, "mount_offset")[:n]),
        controls=tuple(controls),
    )


def encode(design: Design) -> np.ndarray:
    """Map a Design back to theta (shape (185,)); unused dimensions get 0.5.

    ``decode(encode(d), fingers=d.n_fingers) == d`` for every valid design.

    Raises:
        ValueError: a mount angle outside its finger's sector (see ``mount_offsets``).
    """
    theta = np.full(DIM, 0.5)

    def put(name: str, values: object, offset: int = 0) -> None:
        block = LAYOUT.block(name)
        units = block.to_unit(np.atleast_1d(np.asarray(values, dtype=float)))
        start = LAYOUT.slice(name).start + offset
        theta[start : start + units.size] = units

    put("hand_height", design.hand_height)
    put("segment_mass", design.segment_mass)
    put("n_fingers", design.n_fingers)
    put("n_segments", design.segments)
    for i in range(design.n_fingers):
        put("segment_length", design.segment_lengths[i], offset=i * SEGMENT_SLOTS)
        put("segment_radius", design.segment_radii[i], offset=i * SEGMENT_SLOTS)
    put("tip_radius", design.tip_radii)
    for name in ("lateral_friction", "spinning_friction", "max_velocity", "damping", "max_effort"):
        put(name, getattr(design, name))
    put("mount_offset", mount_offsets(design.mount_angles))
    for grasp, control in zip(GRASP_TYPES, design.controls, strict=True):
        put(f"control_{grasp}", np.asarray(control).ravel())
    return theta


def random_feasible(n: int, rng: np.random.Generator | int) -> np.ndarray:
    """``n`` uniform random designs that pass the rejection rule, shape (n, DIM): uniform
    draws from ``rng`` (a generator, or the seed of one), the rejected ones skipped."""
    rng = np.random.default_rng(rng)
    out: list[np.ndarray] = []
    while len(out) < n:
        theta = rng.random(DIM)
        if decode(theta).rejection is None:
            out.append(theta)
    return np.stack(out) if out else np.zeros((0, DIM))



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


def rgba_text(rgba: tuple[float, ...]) -> str:
    """``"r g b a"`` as URDF and MJCF write a colour."""
    return " ".join(_f(c) for c in rgba)


def link_rgba(link: str) -> tuple[float, ...]:
    """The colour of link ``palm``, ``finger<i>_seg<k>`` or ``finger<i>_tip`` (RGBA in [0, 1])."""
    if link == "palm":
        return PALM_RGBA
    if link.endswith("_tip"):
        return TIP_RGBA
    return FINGER_RGBA[int(link.removeprefix("finger").split("_")[0]) - 1]


def _link(name: str, shape: str, origin_z: float, mass: float, inertia: str, design: Design,
          materials: bool) -> str:
    origin = f'<origin xyz="0 0 {_f(origin_z)}" rpy="0 0 0"/>'
    material = (f'<material name="{name}"><color rgba="{rgba_text(link_rgba(name))}"/></material>'
                if materials else "")
    return (
        f'  <link name="{name}">\n'
        f"    <contact><lateral_friction value=\"{_f(design.lateral_friction)}\"/>"
        f"<spinning_friction value=\"{_f(design.spinning_friction)}\"/></contact>\n"
        f"    <inertial>{origin}<mass value=\"{_f(mass)}\"/>{inertia}</inertial>\n"
        f"    <visual>{origin}<geometry>{shape}</geometry>{material}</visual>\n"
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        f"  </link>\n"
    )


def design_to_urdf(design: Design, materials: bool = False) -> str:
    """The URDF text of ``design`` (see the module docstring for conventions), with
    ``<material>`` colours when ``materials``."""
    parts = ['<?xml version="1.0"?>\n<robot name="codesign_hand">\n']
    palm_shape = f'<cylinder radius="{_f(PALM_RADIUS)}" length="{_f(PALM_THICKNESS)}"/>'
    parts.append(
        _link("palm", palm_shape, -PALM_THICKNESS / 2, PALM_MASS,
              _cylinder_inertia(PALM_MASS, PALM_RADIUS, PALM_THICKNESS), design, materials)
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
                               _cylinder_inertia(design.segment_mass, radius, length), design,
                               materials))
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
                  f'iyz="0" izz="{_f(tip_inertia)}"/>', design, materials)
        )
        parts.append(
            f'  <joint name="{finger}_tip_joint" type="fixed">\n'
            f'    <parent link="{parent}"/><child link="{finger}_tip"/>{origin}\n'
            f"  </joint>\n"
        )
    parts.append("</robot>\n")
    return "".join(parts)
