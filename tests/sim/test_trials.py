"""Grasp trials on scripted scenes with known outcomes, determinism, the termination rule,
failures, pictures."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

from codesign.design import (
    GRASP_TYPES,
    Design,
    random_feasible,
    reference_design,
    reference_theta,
)
from codesign.sim import evaluate, get_protocol, record_grasp, render_hand
from codesign.sim.executors import SerialExecutor, TrialJob
from codesign.sim.rewards import OUT_OF_VICINITY_PENALTY
from codesign.sim.rollout import OUT_WHEN_PERTURBED, SHAKEN_OUT, Rollout
from codesign.sim.scene import build_scene
from codesign.sim.termination import EarlyStopping, FullSchedule, Termination, certain_failure
from codesign.sim.trial import Simulator

FAST = get_protocol("fast")
PAPER = get_protocol("paper")
RAPID = get_protocol("rapid")


def test_reference_grasp_holds(smoke) -> None:
    """The reference hand holds the smoke objects through every perturbation."""
    [ev] = evaluate([reference_theta()], smoke.train, "fast")
    assert [t.success for t in ev.trials] == [True] * len(smoke.train), ev.trials
    assert ev.score is not None and ev.score > 0


@pytest.mark.parametrize("grasp", ["power", "pinch", "lateral"])
def test_object_without_hand_fails(smoke, grasp: str) -> None:
    """Remove the hand: the object falls (or is never lifted) and leaves the vicinity."""
    task = next(t for t in smoke.train if t.grasp_type == grasp)
    design = reference_design()
    with Simulator() as sim:
        scene = build_scene(sim.client, design, task, FAST)
        if scene.constraint is not None:
            pb.removeConstraint(scene.constraint, physicsClientId=sim.client)
        pb.removeBody(scene.hand, physicsClientId=sim.client)
        for _ in range(FAST.grasp_steps):
            pb.stepSimulation(physicsClientId=sim.client)
        pos, orn = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=sim.client)
        euler = pb.getEulerFromQuaternion(orn)
        assert not task.grasp.in_vicinity(scene.start_position, pos, scene.start_euler, euler)


def _palm_face(client: int, hand: int) -> np.ndarray:
    """World position (m) of the hand's base link frame: the palm face's centre."""
    pos, orn = pb.getBasePositionAndOrientation(hand, physicsClientId=client)  # inertial frame
    info = pb.getDynamicsInfo(hand, -1, physicsClientId=client)
    face, _ = pb.multiplyTransforms(pos, orn, *pb.invertTransform(info[3], info[4]))
    return np.asarray(face)


def test_pinch_palm_hangs_where_it_was_placed(smoke) -> None:
    """The pinch hand's constraint holds the palm face at its start pose: no drop onto
    the palm's centre of mass (0.1 m lower), through the closing phase."""
    task = next(t for t in smoke.train if t.grasp_type == "pinch")
    design = reference_design()
    with Simulator() as sim:
        scene = build_scene(sim.client, design, task, PAPER)
        assert np.allclose(_palm_face(sim.client, scene.hand), scene.hand_position, atol=1e-6)
        for _ in range(240):
            pb.stepSimulation(physicsClientId=sim.client)
        drift = _palm_face(sim.client, scene.hand) - scene.hand_position
        assert np.abs(drift).max() < 2e-3, drift


def test_contact_terms_on_built_state(smoke) -> None:
    """Fingers mounted 12.5 degrees apart with thick segments touch: I_sc = 1;
    an object moved onto a fingertip gives r_to = 1/n_fingers."""
    task = next(t for t in smoke.train if t.grasp_type == "power")
    ref = reference_design()
    crowded = replace(ref, mount_angles=(0.0, 12.5, 180.0), segment_radii=((0.4, 0.4),) * 3)
    with Simulator() as sim:
        for design, collides in ((crowded, True), (ref, False)):
            scene = build_scene(sim.client, design, task, FAST)
            rollout = Rollout(sim.client, scene, task.grasp, FAST)
            pb.stepSimulation(physicsClientId=sim.client)
            assert rollout.contact_terms()[0] is collides
        tip = min(rollout.scene.tips)
        tip_pos = pb.getLinkState(rollout.scene.hand, tip, physicsClientId=sim.client)[0]
        pb.resetBasePositionAndOrientation(rollout.scene.obj, tip_pos, (0, 0, 0, 1),
                                           physicsClientId=sim.client)
        pb.stepSimulation(physicsClientId=sim.client)
        assert rollout.contact_terms()[1] == pytest.approx(1 / 3)


def test_fast_decides_as_paper(smoke) -> None:
    """The fast protocol keeps the paper's physics: the same outcomes, in fewer steps."""
    jobs = [TrialJob(theta, None, task, proto, 0) for proto in (PAPER, FAST)
            for theta in (reference_theta(), random_feasible(1, 1)[0]) for task in smoke.train]
    with SerialExecutor() as executor:
        records = executor.run(jobs)
    paper, fast = records[:len(jobs) // 2], records[len(jobs) // 2:]
    assert [r.success for r in fast] == [r.success for r in paper]
    assert all(f.steps <= p.steps == PAPER.total_steps for f, p in zip(fast, paper, strict=True))
    assert sum(f.steps for f in fast) < sum(p.steps for p in paper)


def _still(design: Design) -> Design:
    """The design with every joint's target velocity zero, for every grasp type."""
    return replace(design, controls=tuple(((0.0, 0.0, 0.0),) * design.n_fingers
                                          for _ in GRASP_TYPES))


def test_rapid_keeps_the_papers_schedule_and_reward_scale(smoke) -> None:
    """Half the steps of twice the length: the same seconds and impulses, rewards counted
    in paper steps; the reference hand still holds the smoke objects."""
    assert RAPID.time_step * RAPID.total_steps == pytest.approx(PAPER.time_step * PAPER.total_steps)
    assert RAPID.step_weight == 2 and RAPID.worst_reward == PAPER.worst_reward
    task = next(t for t in smoke.train if t.grasp_type == "pinch")
    still = _still(reference_design())
    with Simulator() as sim:
        record = sim.run(still, task, RAPID, 0)
    assert not record.success and record.steps < RAPID.close_steps
    # no contact ever: every perturbation step of the paper's schedule out of the vicinity
    assert record.reward == pytest.approx(-OUT_OF_VICINITY_PENALTY * PAPER.perturb_total_steps)
    [ev] = evaluate([reference_theta()], smoke.train, RAPID)
    assert all(t.success and t.steps <= RAPID.total_steps for t in ev.trials), ev.trials


def test_fast_ends_still_phase_and_certain_failure_early(smoke) -> None:
    """A hand that never moves, over an object on the ground: everything rests, so the
    closing phase ends early; the hand rises without the object, so the trial has
    failed before the perturbations. The paper protocol agrees. The object is 2 m wide
    at most, so the straight fingers at the palm's rim (2 m) stay outside its footprint
    (at the calibrated 3.2 m they may not, and the rule rightly waits)."""
    task = next(t for t in smoke.train if t.grasp_type == "pinch").retuned(object_scale=2.0)
    design = _still(reference_design())
    with Simulator() as sim:
        fast = sim.run(design, task, FAST, 0)
        paper = sim.run(design, task, PAPER, 0)
    assert not paper.success and not fast.success
    assert fast.steps < FAST.close_steps and "grasp phase" in fast.failure
    assert paper.failure.startswith(OUT_WHEN_PERTURBED), paper.failure  # still on the ground
    # no contact ever; the steps not run count as out of the vicinity (the paper's
    # run may see the blasted object fly through the vicinity after failing)
    assert fast.reward == pytest.approx(-OUT_OF_VICINITY_PENALTY * FAST.perturb_total_steps)
    assert paper.reward == pytest.approx(fast.reward, rel=0.05)


def test_force_beyond_any_grasp_shakes_the_object_out(smoke) -> None:
    """The reference power grasp holds until the perturbations; 20 kN on the 1 kg
    object takes it out of the vicinity within the first direction."""
    task = next(t for t in smoke.train if t.grasp_type == "power")
    design = reference_design()
    brutal = replace(FAST, force_range=(2e4, 2e4))
    with Simulator() as sim:
        record = sim.run(design, task, brutal, 0)
    assert not record.success
    assert record.failure.startswith(f"{SHAKEN_OUT} 1/8 (20000 N"), record.failure
    assert record.steps < FAST.grasp_steps + FAST.perturb_steps


def test_certain_failure_needs_object_out_of_reach(smoke) -> None:
    """Failure is certain only for an untouched object that cannot rise back to the
    hand or into the vicinity: its energy bounds how high it can still go."""
    task = next(t for t in smoke.train if t.grasp_type == "power")
    design = reference_design()
    with Simulator() as sim:
        s = build_scene(sim.client, design, task, FAST)
        rollout = Rollout(sim.client, s, task.grasp, FAST)
        assert certain_failure(rollout, False, 0.0, 0.0, False, False) is None  # on the palm
        drop = s.hand_reach + s.object_radius + 5.0
        pb.resetBasePositionAndOrientation(s.obj, s.start_position - [0, 0, drop], (0, 0, 0, 1),
                                           physicsClientId=sim.client)
        assert "grasp phase" in certain_failure(rollout, False, 0.0, 0.0, False, False)
        assert certain_failure(rollout, True, 0.0, 0.0, False, False) is None  # touching
        throw = math.sqrt(2 * 9.81 * drop)  # fast enough to come back up to the palm
        assert certain_failure(rollout, False, throw, 0.0, False, False) is None


def test_same_seed_same_outcome(smoke) -> None:
    thetas = [reference_theta(), random_feasible(1, 1)[0]]
    a = evaluate(thetas, smoke.train, "fast", seed=3)
    b = evaluate(thetas, smoke.train, "fast", seed=3)
    assert [e.trials for e in a] == [e.trials for e in b]
    assert [e.score for e in a] == [e.score for e in b]


def test_rejected_design_is_not_simulated(smoke) -> None:
    theta = reference_theta().copy()
    from codesign.design import LAYOUT

    mounts = LAYOUT.slice("mount_offset")
    theta[mounts.start], theta[mounts.start + 1] = 1.0, 0.0  # finger 1 on top of finger 2
    [ev] = evaluate([theta], smoke.train, "fast")
    assert ev.score is None and ev.trials == () and "deg apart" in ev.rejection
    assert ev.successes.shape == (0,)


def test_blow_up_is_a_failed_trial(smoke) -> None:
    touchy = replace(FAST, max_speed=1e-9)
    [ev] = evaluate([reference_theta()], smoke.train, touchy)
    assert all(not t.success and t.failure.startswith("simulation blew up") for t in ev.trials)
    assert ev.score == pytest.approx(touchy.worst_reward - 0.1 * ev.cost)


def test_bad_arguments(smoke) -> None:
    with pytest.raises(ValueError, match="unknown executor 'gpu'"):
        evaluate([reference_theta()], smoke.train, executor="gpu")
    with pytest.raises(ValueError, match="unknown protocol 'slow'"):
        evaluate([reference_theta()], smoke.train, "slow")
    with pytest.raises(ValueError, match=r"shape \(185,\)"):
        evaluate([np.zeros(3)], smoke.train)
    with pytest.raises(ValueError, match="fingers must be"):
        evaluate([reference_theta()], smoke.train, fingers=9)
    with pytest.raises(ValueError, match="protocol.close_steps must be >= 1"):
        get_protocol("fast", close_steps=0)


def test_pictures(smoke) -> None:
    still = render_hand(reference_theta())
    assert still.shape == (240, 320, 3) and still.dtype == np.uint8
    assert still.std() > 5  # not a blank image
    frames = record_grasp(reference_theta(), smoke.train[0], "fast", every=400)
    assert len(frames) >= 3 and all(f.shape == (240, 320, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])  # something moved


def test_protocols_pick_their_termination_rule() -> None:
    assert type(PAPER.termination) is FullSchedule and not PAPER.termination.stops_at_failure
    fast = FAST.termination
    assert isinstance(fast, EarlyStopping) and fast.stops_at_failure
    assert (fast.rest_speed, fast.rest_steps) == (FAST.rest_speed, FAST.rest_steps)
    assert FAST.termination is not FAST.termination  # one per trial: it counts steps


class _StopAtFirstSample(Termination):
    """A rule of one's own: every trial has failed at its first sample."""

    def after_sample(self, rollout, chunk, touching, speed, spin, scheduled):
        return "stopped by the rule", False


def test_termination_is_pluggable_and_early_stopping_agrees_with_the_full_schedule(smoke):
    """On the paper's physics the early-stopping rule decides a still pinch hand's trial as
    the full schedule does, in fewer steps; a rule of one's own ends a trial where it says."""
    task = next(t for t in smoke.train if t.grasp_type == "pinch")
    still = _still(reference_design())
    with Simulator() as sim:
        full = sim.run(still, task, PAPER, 0, termination=FullSchedule())
        paper = sim.run(still, task, PAPER, 0)
        early = sim.run(still, task, PAPER, 0,
                        termination=EarlyStopping(FAST.rest_speed, FAST.rest_steps, True, True))
        stopped = sim.run(reference_design(), task, PAPER, 0, termination=_StopAtFirstSample())
    assert full == paper and full.steps == PAPER.total_steps
    assert early.success is full.success is False and early.steps < full.steps
    assert stopped.failure == "stopped by the rule" and stopped.steps == PAPER.reward_stride
