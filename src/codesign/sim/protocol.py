"""Trial protocols: how long and how finely a grasp trial is simulated, and the world it runs in.

``paper`` follows the supplementary exactly: 1/240 s steps, 200 solver
iterations, 2,000 grasp steps, then 8 perturbation directions x 100 steps with
magnitudes uniform in [500, 1000] N at the object's centre of mass.

``fast`` keeps the paper's physics and cuts only steps whose outcome is
already known (``docs/sim.md``; validated against ``paper`` in
``docs/fidelity.md``): a phase in which nothing is scheduled to change ends
once the hand and the object have come to rest; a trial stops once its failure is
certain (the object left the vicinity under perturbation, or it is out of the
hand's reach and can no longer be in the vicinity when the perturbations
start); reward terms are sampled every few steps. Skipped steps take the last
sampled reward; steps skipped after a failure count as out of the vicinity.

``rapid`` is ``fast`` at half the time resolution, for exploratory runs: 1/120 s
steps, the schedule halved in steps (the same in seconds and impulses). It
changes outcomes: on the fidelity sample it decides 89% of trials as ``paper``
does (its success rate unbiased), against 93-98% for ``paper`` under the smallest
change of its solver or its world (``docs/fidelity.md``); ``docs/throughput.md``
has its speed.

The world fields (object scale, mass, friction, standoffs) are shared by all
protocols; they are what calibration tuned (``docs/calibration.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from codesign.design import GRASP_TYPES
from codesign.sim.rewards import worst_reward

PAPER_TIME_STEP = 1.0 / 240.0  # s, the supplementary's step, which its rewards are counted in
PER_GRASP_FIELDS = ("object_scale", "object_mass", "object_friction", "nominal_gap",
                    "lift_height")
"""World fields with one value per grasp type (what calibration tunes)."""


@dataclass(frozen=True)
class Protocol:
    """How a grasp trial is run.

    Attributes:
        name: protocol name.
        time_step: simulation step (s).
        solver_iterations: PyBullet constraint-solver iterations per step.
        close_steps: steps of the closing phase (fingers move, the object is placed).
        transfer_steps: steps after closing: the pinch lift, the lateral release
            and settling; ``close_steps + transfer_steps`` is the paper's 2,000.
        perturb_directions: number of perturbation directions (the 8 cube corners).
        perturb_steps: steps each direction is applied.
        force_range: perturbation magnitude range (N), uniform.
        rest_speed: a phase with nothing scheduled (closing; the power and lateral
            transfer) ends early once every finger joint and the object have moved
            slower than this (rad/s and m/s) for ``rest_steps`` steps; 0 never ends early.
        rest_steps: consecutive steps at rest that end such a phase.
        rest_when_held: whether an object the hand touches counts as at rest (False:
            only a phase in which the hand does not touch the object ends early).
        reward_stride: reward terms (contacts) are computed every this many steps.
        stop_when_decided: end the trial once its failure is certain.
        object_scale: largest extent (m) of objects per grasp type.
        object_mass: object mass (kg) per grasp type.
        object_friction: object lateral friction per grasp type (the pinch ground's too).
        object_spinning_friction: object spinning friction.
        nominal_gap: palm-to-object gap (m) per grasp type before ``hand_height`` is added.
        lift_height: how far the hand rises during the transfer phase (m) per grasp
            type; only the pinch hand moves (power and lateral stay 0).
        max_speed: object or link speed (m/s) beyond which the trial has blown up.

    The per-grasp-type fields (``PER_GRASP_FIELDS``) take a dict with a value for every
    grasp type, or one number for all of them; ``get_protocol`` merges a partial dict
    into the base protocol's.
    """

    name: str
    time_step: float = PAPER_TIME_STEP
    solver_iterations: int = 200
    close_steps: int = 1200
    transfer_steps: int = 800
    perturb_directions: int = 8
    perturb_steps: int = 100
    force_range: tuple[float, float] = (500.0, 1000.0)
    rest_speed: float = 0.0
    rest_steps: int = 48
    rest_when_held: bool = True
    reward_stride: int = 1
    stop_when_decided: bool = False
    # The world, per grasp type: calibrated in docs/calibration.md (how: docs/sim.md).
    object_scale: dict[str, float] = field(
        default_factory=lambda: {"power": 2.5, "pinch": 3.2, "lateral": 3.0})
    object_mass: dict[str, float] = field(
        default_factory=lambda: {"power": 0.3, "pinch": 1.0, "lateral": 1.0})
    object_friction: dict[str, float] = field(
        default_factory=lambda: {"power": 0.25, "pinch": 3.0, "lateral": 0.35})
    object_spinning_friction: float = 0.1
    nominal_gap: dict[str, float] = field(
        default_factory=lambda: {"power": 0.95, "pinch": 0.9, "lateral": 1.0})
    lift_height: dict[str, float] = field(
        default_factory=lambda: {"power": 0.0, "pinch": 1.0, "lateral": 0.0})
    max_speed: float = 200.0

    def __post_init__(self) -> None:
        for name in ("solver_iterations", "close_steps", "perturb_steps", "reward_stride",
                     "rest_steps", "perturb_directions"):
            if getattr(self, name) < 1:
                raise ValueError(f"protocol.{name} must be >= 1, got {getattr(self, name)}")
        if self.transfer_steps < 0:
            raise ValueError(f"protocol.transfer_steps must be >= 0, got {self.transfer_steps}")
        if not 0 < self.time_step <= 0.05:
            raise ValueError(f"protocol.time_step must be in (0, 0.05] s, got {self.time_step}")
        lo, hi = self.force_range
        if not 0 <= lo <= hi:
            raise ValueError("protocol.force_range must satisfy 0 <= low <= high, "
                             f"got {self.force_range}")
        for name in PER_GRASP_FIELDS:
            value = getattr(self, name)
            if isinstance(value, int | float):
                object.__setattr__(self, name, dict.fromkeys(GRASP_TYPES, float(value)))
                continue
            missing = set(GRASP_TYPES) - set(value)
            if missing:
                raise ValueError(f"protocol.{name} needs a value for {sorted(missing)}")
            unknown = set(value) - set(GRASP_TYPES)
            if unknown:
                raise ValueError(f"protocol.{name} has unknown grasp types {sorted(unknown)}; "
                                 f"allowed: {list(GRASP_TYPES)}")
        if self.rest_speed < 0:
            raise ValueError(f"protocol.rest_speed must be >= 0, got {self.rest_speed}")
        for name, low, unit in (("object_mass", 0.0, "kg"), ("object_scale", 0.0, "m")):
            for g, v in getattr(self, name).items():
                if not v > low:
                    raise ValueError(f"protocol.{name}[{g!r}] must be > 0 {unit}, got {v}")
        for name in ("object_friction", "lift_height"):
            for g, v in getattr(self, name).items():
                if not v >= 0:
                    raise ValueError(f"protocol.{name}[{g!r}] must be >= 0, got {v}")

    @property
    def grasp_steps(self) -> int:
        return self.close_steps + self.transfer_steps

    @property
    def perturb_total_steps(self) -> int:
        return self.perturb_directions * self.perturb_steps

    @property
    def step_weight(self) -> float:
        """Paper steps (1/240 s) that one simulated step stands for.

        The supplementary's rewards are per step at 1/240 s; a trial's reward is
        their sum weighted by this, so it keeps the paper's scale (and its balance
        against 0.1 x cost) at any ``time_step``.
        """
        return self.time_step / PAPER_TIME_STEP

    @property
    def worst_reward(self) -> float:
        """Reward charged to a trial that produced none (see ``rewards.worst_reward``)."""
        return worst_reward(self.grasp_steps, self.perturb_total_steps) * self.step_weight

    @property
    def total_steps(self) -> int:
        """Steps of a full trial under the paper's schedule (2,800 for ``paper``)."""
        return self.grasp_steps + self.perturb_total_steps


PAPER = Protocol(name="paper")
FAST = Protocol(
    name="fast",
    rest_speed=0.005,
    reward_stride=4,
    stop_when_decided=True,
)
RAPID = replace(
    FAST,
    name="rapid",
    time_step=2 * PAPER_TIME_STEP,
    close_steps=PAPER.close_steps // 2,
    transfer_steps=PAPER.transfer_steps // 2,
    perturb_steps=PAPER.perturb_steps // 2,
    rest_steps=FAST.rest_steps // 2,
)
PROTOCOLS: dict[str, Protocol] = {p.name: p for p in (PAPER, FAST, RAPID)}


def get_protocol(name: str | Protocol, **overrides: object) -> Protocol:
    """A protocol by name (``paper``, ``fast`` or ``rapid``), with optional field overrides.

    A dict given for a per-grasp-type field (``PER_GRASP_FIELDS``) may name only some
    grasp types: the others keep the base protocol's values.
    """
    if isinstance(name, Protocol):
        base = name
    elif name in PROTOCOLS:
        base = PROTOCOLS[name]
    else:
        raise ValueError(f"unknown protocol {name!r}; allowed: {sorted(PROTOCOLS)}")
    merged = {k: {**getattr(base, k), **v} if k in PER_GRASP_FIELDS and isinstance(v, dict) else v
              for k, v in overrides.items()}
    return replace(base, **merged) if merged else base
