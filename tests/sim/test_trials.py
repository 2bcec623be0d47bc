"""Grasp trials on scripted scenes with known outcomes, determinism, executors, failures."""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

import codesign.sim.evaluator as evaluate_module
from codesign.design import DIM, GRASP_TYPES, Design, decode, reference_design, reference_theta
from codesign.sim import evaluate, get_protocol, load_taskset, record_grasp, render_hand
from codesign.sim.evaluator import HandFiles, TrialJob, WorkerPool, run_jobs
from codesign.sim.rewards import OUT_OF_VICINITY_PENALTY, in_vicinity
from codesign.sim.scene import build_scene
from codesign.sim.trial import OUT_WHEN_PERTURBED, SHAKEN_OUT, Simulator, _Rollout

FAST = get_protocol("fast")
PAPER = get_protocol("paper")
RAPID = get_protocol("rapid")


@pytest.fixture(scope="module")
def smoke():
    return load_taskset("smoke")


def _random_feasible(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    while True:
        theta = rng.random(DIM)
        if decode(theta).rejection is None:
            return theta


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
        scene = build_scene(sim.client, design, HandFiles().path(design.to_urdf()), task, FAST)
        pb.removeBody(scene.hand, physicsClientId=sim.client)
        if scene.hold_constraint is not None:
            pb.removeConstraint(scene.hold_constraint, physicsClientId=sim.client)
        for _ in range(FAST.grasp_steps):
            pb.stepSimulation(physicsClientId=sim.client)
        pos, orn = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=sim.client)
        euler = pb.getEulerFromQuaternion(orn)
        assert not in_vicinity(grasp, scene.start_position, pos, scene.start_euler, euler)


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
        scene = build_scene(sim.client, design, HandFiles().path(design.to_urdf()), task, PAPER)
        assert np.allclose(_palm_face(sim.client, scene.hand), scene.hand_position, atol=1e-6)
        for _ in range(240):
            pb.stepSimulation(physicsClientId=sim.client)
        drift = _palm_face(sim.client, scene.hand) - scene.hand_position
        assert np.abs(drift).max() < 2e-3, drift


def test_world_constants_per_grasp_type_take_overrides(smoke) -> None:
    """Mass, friction and lift are per grasp type; a partial dict keeps the other types,
    a number sets all; each reaches the simulated world."""
    p = get_protocol("paper", object_mass={"power": 2.0}, object_friction=0.5,
                     lift_height={"pinch": 0.3})
    assert p.object_mass == {"power": 2.0, "pinch": PAPER.object_mass["pinch"],
                             "lateral": PAPER.object_mass["lateral"]}
    assert p.object_friction == {"power": 0.5, "pinch": 0.5, "lateral": 0.5}
    assert p.lift_height["pinch"] == 0.3 and p.lift_height["power"] == PAPER.lift_height["power"]
    design = reference_design()
    with Simulator() as sim:
        for task in smoke.train:
            scene = build_scene(sim.client, design, HandFiles().path(design.to_urdf()), task, p)
            info = pb.getDynamicsInfo(scene.obj, -1, physicsClientId=sim.client)
            assert info[0] == pytest.approx(p.object_mass[task.grasp_type])
            assert info[1] == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"protocol.object_mass\['pinch'\] must be > 0 kg"):
        get_protocol("paper", object_mass={"pinch": 0.0})
    with pytest.raises(ValueError, match="unknown grasp types \\['grip'\\]"):
        get_protocol("paper", lift_height={"grip": 1.0})


def test_contact_terms_on_built_state(smoke) -> None:
    """Fingers mounted 12.5 degrees apart with thick segments touch: I_sc = 1;
    an object moved onto a fingertip gives r_to = 1/n_fingers."""
    task = next(t for t in smoke.train if t.grasp_type == "power")
    ref = reference_design()
    crowded = replace(ref, mount_angles=(0.0, 12.5, 180.0), segment_radii=((0.4, 0.4),) * 3)
    with Simulator() as sim:
        for design, collides in ((crowded, True), (ref, False)):
            rollout = _Rollout(sim.client, design, "power", FAST, None, 0)
            rollout.scene = build_scene(sim.client, design, HandFiles().path(design.to_urdf()),
                                        task, FAST)
            pb.stepSimulation(physicsClientId=sim.client)
            assert rollout._contact_terms()[0] is collides
        tip = min(rollout.scene.tips)
        tip_pos = pb.getLinkState(rollout.scene.hand, tip, physicsClientId=sim.client)[0]
        pb.resetBasePositionAndOrientation(rollout.scene.obj, tip_pos, (0, 0, 0, 1),
                                           physicsClientId=sim.client)
        pb.stepSimulation(physicsClientId=sim.client)
        assert rollout._contact_terms()[1] == pytest.approx(1 / 3)


def test_fast_decides_as_paper(smoke) -> None:
    """The fast protocol keeps the paper's physics: the same outcomes, in fewer steps."""
    jobs = [TrialJob(theta, None, task, proto, 0) for proto in (PAPER, FAST)
            for theta in (reference_theta(), _random_feasible(1)) for task in smoke.train]
    records = run_jobs(jobs, "serial")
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
        record = sim.run(still, HandFiles().path(still.to_urdf()), task, RAPID, 0)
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
    task = next(t for t in smoke.train if t.grasp_type == "pinch")
    design = _still(reference_design())
    urdf = HandFiles().path(design.to_urdf())
    small = {"object_scale": {"pinch": 2.0}}
    with Simulator() as sim:
        fast = sim.run(design, urdf, task, get_protocol(FAST, **small), 0)
        paper = sim.run(design, urdf, task, get_protocol(PAPER, **small), 0)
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
        record = sim.run(design, HandFiles().path(design.to_urdf()), task, brutal, 0)
    assert not record.success
    assert record.failure.startswith(f"{SHAKEN_OUT} 1/8 (20000 N"), record.failure
    assert record.steps < FAST.grasp_steps + FAST.perturb_steps


def test_certain_failure_needs_object_out_of_reach(smoke) -> None:
    """Failure is certain only for an untouched object that cannot rise back to the
    hand or into the vicinity: its energy bounds how high it can still go."""
    task = next(t for t in smoke.train if t.grasp_type == "power")
    design = reference_design()
    with Simulator() as sim:
        rollout = _Rollout(sim.client, design, "power", FAST, None, 0)
        s = rollout.scene = build_scene(sim.client, design, HandFiles().path(design.to_urdf()),
                                        task, FAST)
        assert rollout._certain_failure(False, 0.0, 0.0, False, False) is None  # on the palm
        drop = s.hand_reach + s.object_radius + 5.0
        pb.resetBasePositionAndOrientation(s.obj, s.start_position - [0, 0, drop], (0, 0, 0, 1),
                                           physicsClientId=sim.client)
        assert "grasp phase" in rollout._certain_failure(False, 0.0, 0.0, False, False)
        assert rollout._certain_failure(True, 0.0, 0.0, False, False) is None  # touching
        throw = math.sqrt(2 * 9.81 * drop)  # fast enough to come back up to the palm
        assert rollout._certain_failure(False, throw, 0.0, False, False) is None


def test_same_seed_same_outcome(smoke) -> None:
    thetas = [reference_theta(), _random_feasible(1)]
    a = evaluate(thetas, smoke.train, "fast", seed=3)
    b = evaluate(thetas, smoke.train, "fast", seed=3)
    assert [e.trials for e in a] == [e.trials for e in b]
    assert [e.score for e in a] == [e.score for e in b]


def test_executors_agree(smoke) -> None:
    thetas = [reference_theta(), _random_feasible(2), _random_feasible(3)]
    serial = evaluate(thetas, smoke.train, "fast", executor="serial")
    process = evaluate(thetas, smoke.train, "fast", executor="process", workers=2)
    assert [e.trials for e in serial] == [e.trials for e in process]


def test_ray_executor_agrees(smoke) -> None:
    ray = pytest.importorskip("ray")
    thetas = [reference_theta(), _random_feasible(4)]
    serial = evaluate(thetas, smoke.train, "fast")
    try:
        remote = evaluate(thetas, smoke.train, "fast", executor="ray", workers=2)
    finally:
        ray.shutdown()
    assert [e.trials for e in serial] == [e.trials for e in remote]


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


def test_worker_killed_mid_trial_is_recovered(smoke) -> None:
    """SIGKILL a pool worker while it runs: the trial is re-run and nothing is lost."""
    thetas = [reference_theta()] * 2
    expected = evaluate(thetas, smoke.train, "paper")
    results = {}

    def run() -> None:
        results["evals"] = evaluate(thetas, smoke.train, "paper", executor="process", workers=2,
                                    start_method="fork")

    thread = threading.Thread(target=run)
    thread.start()
    import multiprocessing

    deadline = time.time() + 30
    while not multiprocessing.active_children() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let the workers get into their first trials
    victim = multiprocessing.active_children()[0]
    os.kill(victim.pid, signal.SIGKILL)
    thread.join(timeout=120)
    assert [e.trials for e in results["evals"]] == [e.trials for e in expected]


def _crash_on_lateral(self, job):  # runs inside a forked worker
    if job.task.grasp_type == "lateral":
        os._exit(3)
    return _ORIGINAL_RUN(self, job)


_ORIGINAL_RUN = evaluate_module._Worker.run


def test_trial_that_always_kills_its_worker_is_recorded(smoke, monkeypatch) -> None:
    monkeypatch.setattr(evaluate_module._Worker, "run", _crash_on_lateral)
    jobs = [TrialJob(reference_theta(), None, task, FAST, 0) for task in smoke.train]
    records = run_jobs(jobs, "process", workers=2, start_method="fork")
    assert len(records) == len(jobs)
    for job, rec in zip(jobs, records, strict=True):
        if job.task.grasp_type == "lateral":
            assert not rec.success and rec.failure.startswith("worker process died")
            assert rec.reward == FAST.worst_reward
        else:
            assert rec.failure is None and rec.success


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


def test_worker_pool_is_kept_across_calls(smoke) -> None:
    """A WorkerPool's processes run every call; the results match the serial executor."""
    import multiprocessing

    thetas = [reference_theta(), _random_feasible(5)]
    serial = evaluate(thetas, smoke.train, "fast")
    with WorkerPool(2) as pool:
        first = evaluate(thetas[:1], smoke.train, "fast", executor="process", pool=pool)
        workers = {p.pid for p in multiprocessing.active_children()}
        second = evaluate(thetas[1:], smoke.train, "fast", executor="process", pool=pool)
        assert workers and workers <= {p.pid for p in multiprocessing.active_children()}
    assert [e.trials for e in first + second] == [e.trials for e in serial]
