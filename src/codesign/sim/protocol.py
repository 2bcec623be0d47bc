"""Trial protocols: how long and how finely a grasp trial is simulated, and when it ends.

``paper`` follows the supplementary exactly: 1/240 s steps, 200 solver
iterations, 2,000 grasp steps, then 8 perturbation directions x 100 steps with
magnitudes uniform in [500, 1000] N at the object's centre of mass.

``fast`` keeps the paper's physics and cuts only steps whose outcome is
already known (``docs/world.md``; validated against ``paper`` in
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

A protocol says how long and how finely a trial runs, and when it may end early
(its termination rule, :mod:`codesign.sim.termination`); the world it runs in (object
scale, mass, friction, the hand's start gap, the pinch lift) belongs to the grasp tasks
(:mod:`codesign.sim.grasps`), what calibration tunes (``docs/world.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from codesign.sim.rewards import worst_reward
from codesign.sim.termination import EarlyStopping, FullSchedule, Termination

PAPER_TIME_STEP = 1.0 / 240.0  # s, the supplementary's step, which its rewards are counted in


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
        max_speed: object or link speed (m/s) beyond which the trial has blown up.
        trial_deadline: wall time (s) a trial may take, counted from its submission in a
            ``process`` or ``ray`` worker (a fresh worker's start included); past it the
            worker is killed and replaced (``serial``: the trial is interrupted by
            ``SIGALRM`` where the process can set one, and the PyBullet client replaced)
            and the trial is an infrastructure error (``TrialRecord.infra_error``). 0: no
            deadline.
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
    max_speed: float = 200.0
    trial_deadline: float = 900.0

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
        if self.rest_speed < 0:
            raise ValueError(f"protocol.rest_speed must be >= 0, got {self.rest_speed}")
        if not self.trial_deadline >= 0:
            raise ValueError(f"protocol.trial_deadline must be >= 0 s (0: none), "
                             f"got {self.trial_deadline}")

    @property
    def termination(self) -> Termination:
        """The rule that ends phases and trials early: ``EarlyStopping`` with the fields
        above when any of them is on, else ``FullSchedule`` (every step runs)."""
        if self.rest_speed == 0 and not self.stop_when_decided:
            return FullSchedule()
        return EarlyStopping(self.rest_speed, self.rest_steps, self.rest_when_held,
                             self.stop_when_decided)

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
    """A protocol by name (``paper``, ``fast`` or ``rapid``), with optional field overrides."""
    if isinstance(name, Protocol):
        base = name
    elif name in PROTOCOLS:
        base = PROTOCOLS[name]
    else:
        raise ValueError(f"unknown protocol {name!r}; allowed: {sorted(PROTOCOLS)}")
    return replace(base, **overrides) if overrides else base
