"""The layout of the 185-dimensional design vector theta in [0, 1]^185.

This table is the only place the layout is defined. Every block maps a slice of
theta to a physical parameter, either linearly onto ``[low, high]`` or onto the
integer choices ``low..high`` (equal-width bins). ``docs/design.md`` lists it.

Choices where the paper (supplementary, "Morphology and Controller Design
Parameter Specifics") does not add up:

* Segment sizes have 96 dimensions but a hand has at most 6 x 6 = 36 segments
  (72 numbers). We read the 96 as 6 fingers x 8 segment slots x (length,
  radius); slots 7 and 8 of every finger are never used, so 24 dimensions are
  inert. This keeps the paper's total of 185 and its premise that many
  dimensions do not matter.
* Finger mounts (6 dims) are offsets within equal sectors of the palm rim,
  one sector per used finger, so theta = 0.5 everywhere spreads the fingers
  evenly. A raw angle in [0, 360) per finger would make every design near the
  centre of the cube (where a VAE's decoder lands) put all fingers at 180 deg,
  i.e. infeasible. The 12-degree rule still applies across sector borders.
* Each grasp type has 21 control dimensions: we use 18 of them, one target
  velocity per finger for each of the three joint groups the paper names
  (palm-finger joint, finger-self joints, fingertip joint), and keep 3 inert
  ("reserved") so the total stays 63.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_FINGERS = 6
MAX_SEGMENTS = 6
SEGMENT_SLOTS = 8  # slots per finger in the 96 segment-size dimensions; 7 and 8 are inert
GRASP_TYPES: tuple[str, ...] = ("power", "pinch", "lateral")
CONTROL_GROUPS: tuple[str, ...] = ("palm", "self", "tip")  # joint groups of one finger
CONTROL_RESERVED = 3  # inert control dimensions per grasp type


@dataclass(frozen=True)
class Block:
    """One named block of theta.

    Attributes:
        name: identifier, used by ``Layout.slice``.
        size: number of dimensions.
        low: lower end of the physical range, or the smallest integer choice.
        high: upper end of the physical range, or the largest integer choice.
        integer: True for a discrete choice in ``low..high``.
        unit: physical unit of the mapped value.
        meaning: one line for the docs.
    """

    name: str
    size: int
    low: float
    high: float
    integer: bool
    unit: str
    meaning: str

    def to_value(self, u: np.ndarray) -> np.ndarray:
        """Map unit-cube values ``u`` (any shape) to physical values."""
        if self.integer:
            n_choices = int(self.high - self.low) + 1
            index = np.minimum(np.floor(u * n_choices), n_choices - 1)
            return (self.low + index).astype(int)
        return self.low + u * (self.high - self.low)

    def to_unit(self, value: np.ndarray) -> np.ndarray:
        """Inverse of ``to_value``; integers map to the centre of their bin."""
        value = np.asarray(value, dtype=float)
        if self.integer:
            n_choices = int(self.high - self.low) + 1
            return (value - self.low + 0.5) / n_choices
        return np.clip((value - self.low) / (self.high - self.low), 0.0, 1.0)


def _control_block(grasp: str) -> Block:
    return Block(
        f"control_{grasp}", 3 * MAX_FINGERS + CONTROL_RESERVED, -1.0, 1.0, False,
        "x velocity limit",
        f"{grasp} grasp: target joint velocity per finger for the palm-finger, finger-self "
        f"and fingertip joints (18, finger-major), as a fraction of the velocity limit; "
        f"last {CONTROL_RESERVED} inert",
    )


BLOCKS: tuple[Block, ...] = (
    Block("hand_height", 1, -1.0, 1.0, False, "m",
          "offset of the palm along its normal from the task's nominal pose"),
    Block("segment_mass", 1, 1.0, 5.0, False, "kg", "mass of every finger segment"),
    Block("n_fingers", 1, 2, MAX_FINGERS, True, "", "number of fingers"),
    Block("n_segments", MAX_FINGERS, 2, MAX_SEGMENTS, True, "", "segments of finger 1..6"),
    Block("segment_length", MAX_FINGERS * SEGMENT_SLOTS, 1.0, 1.5, False, "m",
          "length (height) of segment slot j of finger i (finger-major, 8 slots; 7-8 inert)"),
    Block("segment_radius", MAX_FINGERS * SEGMENT_SLOTS, 0.2, 0.4, False, "m",
          "radius of segment slot j of finger i (finger-major, 8 slots; 7-8 inert)"),
    Block("tip_radius", MAX_FINGERS, 0.2, 0.4, False, "m", "radius of the sphere fingertip"),
    Block("lateral_friction", 1, 1.0, 5.0, False, "", "lateral friction of every hand link"),
    Block("spinning_friction", 1, 1.0, 5.0, False, "", "spinning friction of every hand link"),
    Block("max_velocity", 1, 0.1, 2.0, False, "rad/s", "joint velocity limit"),
    Block("damping", 1, 1.0, 1.1, False, "N m s/rad", "joint damping"),
    Block("max_effort", 1, 500.0, 4000.0, False, "N m", "joint effort (torque) limit"),
    Block("mount_offset", MAX_FINGERS, 0.0, 1.0, False, "sector",
          "where finger i sits in its sector of the rim: "
          "angle = 360 (i - 1 + offset) / n_fingers deg"),
    *(_control_block(g) for g in GRASP_TYPES),
)


class Layout:
    """Offsets of the blocks in theta, computed once from ``BLOCKS``."""

    def __init__(self, blocks: tuple[Block, ...]) -> None:
        self.blocks = blocks
        self._slices: dict[str, slice] = {}
        start = 0
        for block in blocks:
            self._slices[block.name] = slice(start, start + block.size)
            start += block.size
        self.dim = start
        self._by_name = {b.name: b for b in blocks}

    def slice(self, name: str) -> slice:
        """The slice of theta that block ``name`` occupies."""
        return self._slices[name]

    def block(self, name: str) -> Block:
        return self._by_name[name]

    def values(self, theta: np.ndarray, name: str) -> np.ndarray:
        """Physical values of block ``name`` read from ``theta`` (shape (size,))."""
        return self._by_name[name].to_value(theta[self._slices[name]])

    def markdown_table(self) -> str:
        """The layout as a markdown table (for the docs and ``--layout``)."""
        rows = [
            "| dims | block | size | range | unit | meaning |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for b in self.blocks:
            s = self._slices[b.name]
            rng = f"{{{int(b.low)}..{int(b.high)}}}" if b.integer else f"[{b.low:g}, {b.high:g}]"
            rows.append(
                f"| {s.start}-{s.stop - 1} | `{b.name}` | {b.size} | {rng} | {b.unit} "
                f"| {b.meaning} |"
            )
        return "\n".join(rows)


LAYOUT = Layout(BLOCKS)
DIM: int = LAYOUT.dim
N_CONTROL: int = sum(b.size for b in BLOCKS if b.name.startswith("control_"))
N_MORPHOLOGY: int = DIM - N_CONTROL

assert (N_MORPHOLOGY, N_CONTROL, DIM) == (122, 63, 185), (N_MORPHOLOGY, N_CONTROL, DIM)
