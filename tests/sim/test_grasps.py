"""Each grasp task on its own: the vicinity check on hand-built states, the placement it
builds, its transfer phase, and its known outcomes (the reference holds, a still hand drops)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

from codesign.design import GRASP_TYPES, Design, reference_design
from codesign.sim import GRASPS, get_grasp, get_protocol
from codesign.sim.bodies import Scene
from codesign.sim.grasps import (
    DEFAULT_WORLD,
    HAND_HEIGHT,
    LEGACY_WORLD,
    MIN_GAP,
    WORLDS,
    InHandPowerGrasp,
    LateralGrasp,
    PinchGrasp,
    PowerGrasp,
)
from codesign.sim.rollout import Rollout
from codesign.sim.scene import build_scene
from codesign.sim.tasksets import Task, in_world
from codesign.sim.termination import FullSchedule
from codesign.sim.trial import Simulator

FAST = get_protocol("fast")
ZERO = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def smoke_task(smoke):
    """The smoke set's training task of each grasp type."""
    return {t.grasp_type: t for t in smoke.train}


def _still(design: Design) -> Design:
    """The design with every joint's target velocity zero, for every grasp type."""
    return replace(design, controls=tuple(((0.0, 0.0, 0.0),) * design.n_fingers
                                          for _ in GRASP_TYPES))


@pytest.mark.parametrize(
    ("grasp", "moved", "inside"),
    [
        ("power", (2.9, 0.0, 0.0), True),
        ("power", (2.2, 2.2, 0.0), False),  # 3.11 m in the plane
        ("power", (0.0, 0.0, 1.01), False),
        ("power", (0.0, 0.0, -0.99), True),
        ("pinch", (0.0, 0.0, 0.04), False),  # not lifted enough
        ("pinch", (1.9, 0.0, 0.3), True),
        ("pinch", (2.1, 0.0, 0.3), False),
        ("lateral", (0.0, 2.9, 0.29), True),
        ("lateral", (0.0, 0.0, -0.31), False),
    ],
)
def test_vicinity_positions(grasp: str, moved: tuple[float, float, float], inside: bool) -> None:
    start = (1.0, -2.0, 5.0)
    pos = tuple(s + m for s, m in zip(start, moved, strict=True))
    assert get_grasp(grasp).in_vicinity(start, pos, ZERO, ZERO) is inside


def test_only_lateral_reads_the_orientation() -> None:
    start = (0.0, 0.0, 10.0)
    assert GRASPS["lateral"].in_vicinity(start, start, ZERO, (1.2, 1.2, 0.0))
    assert not GRASPS["lateral"].in_vicinity(start, start, ZERO, (1.3, 1.3, 0.0))
    assert GRASPS["power"].in_vicinity(start, start, ZERO, (3.0, 3.0, 3.0))
    assert [g.uses_orientation for g in GRASPS.values()] == [False, False, True]


@pytest.mark.parametrize("grasp", GRASP_TYPES)
def test_vicinity_floor_is_the_lowest_height_in_the_vicinity(grasp: str) -> None:
    task, start = get_grasp(grasp), (0.0, 0.0, 1.0)
    assert task.in_vicinity(start, (0.0, 0.0, 1.0 + task.vicinity_floor + 1e-6), ZERO, ZERO)
    assert not task.in_vicinity(start, (0.0, 0.0, 1.0 + task.vicinity_floor - 1e-6), ZERO, ZERO)


def test_registry_and_constants_are_checked() -> None:
    assert DEFAULT_WORLD == "v3" and LEGACY_WORLD == "v2" and GRASPS is WORLDS["v3"]
    assert all(tuple(world) == GRASP_TYPES for world in WORLDS.values())
    assert [type(g) for g in GRASPS.values()] == [InHandPowerGrasp, PinchGrasp, LateralGrasp]
    assert [type(g) for g in WORLDS["v2"].values()] == [PowerGrasp, PinchGrasp, LateralGrasp]
    assert get_grasp("power", "v2") == PowerGrasp() and get_grasp("power") == GRASPS["power"]
    with pytest.raises(ValueError, match="unknown grasp type 'hook'"):
        get_grasp("hook")
    with pytest.raises(ValueError, match="unknown world 'v9'; allowed: v3, v2"):
        get_grasp("power", "v9")
    with pytest.raises(ValueError, match="power.object_mass must be > 0, got 0"):
        PowerGrasp(object_mass=0.0)
    with pytest.raises(ValueError, match="pinch.lift_height must be >= 0 m"):
        PinchGrasp(lift_height=-1.0)


def test_a_retuned_task_builds_its_own_world(smoke_task) -> None:
    """The grasp task's constants are the world: a retuned task's object has its scale
    and mass; the calibrated task is left as it was."""
    task = smoke_task["power"]
    small = task.retuned(object_scale=1.0, object_mass=0.5)
    assert small.grasp.object_scale == 1.0 and task.grasp == GRASPS["power"]
    with Simulator() as sim:
        for t in (task, small):
            scene = build_scene(sim.client, reference_design(), t, FAST)
            lo, hi = pb.getAABB(scene.obj, -1, physicsClientId=sim.client)
            assert max(np.subtract(hi, lo)) == pytest.approx(t.grasp.object_scale, rel=0.02)
            mass = pb.getDynamicsInfo(scene.obj, -1, physicsClientId=sim.client)[0]
            assert mass == t.grasp.object_mass


def test_v2_power_drops_the_object_onto_the_fixed_palm(smoke_task) -> None:
    task, design = in_world(smoke_task["power"], "v2"), _still(reference_design())
    with Simulator() as sim:
        c = sim.client
        scene = build_scene(c, design, task, FAST)
        lo, _ = pb.getAABB(scene.obj, -1, physicsClientId=c)
        gap = max(MIN_GAP, task.grasp.nominal_gap + design.hand_height)
        assert lo[2] - HAND_HEIGHT == pytest.approx(gap, abs=1e-6)  # above the palm face
        assert scene.constraint is None and task.grasp.transfer(c, scene, FAST) is None
        hand_start = pb.getBasePositionAndOrientation(scene.hand, physicsClientId=c)[0]
        for _ in range(240):
            pb.stepSimulation(physicsClientId=c)
        hand = pb.getBasePositionAndOrientation(scene.hand, physicsClientId=c)[0]
        pos = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=c)[0]
        np.testing.assert_allclose(hand, hand_start, atol=1e-9)  # fixed
        assert pos[2] < scene.start_position[2] - 0.01  # it fell onto the palm ...
        assert task.grasp.in_vicinity(scene.start_position, pos, ZERO, ZERO)  # ... and stayed


def _held_then_released(client: int, scene: Scene, task: Task,
                        steps: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Step 240 times (the object must stay where it is held), release it by the transfer
    phase, step ``steps`` more times; the object's position and orientation then."""
    for _ in range(240):
        pb.stepSimulation(physicsClientId=client)
    held = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=client)[0]
    np.testing.assert_allclose(held, scene.start_position, atol=1e-3)
    assert task.grasp.transfer(client, scene, FAST) is None and scene.constraint is None
    for _ in range(steps):
        pb.stepSimulation(physicsClientId=client)
    return pb.getBasePositionAndOrientation(scene.obj, physicsClientId=client)


@pytest.mark.parametrize("hand_height", [-1.0, 1.0])
def test_v3_power_holds_the_object_in_the_hand_until_the_transfer(smoke_task,
                                                                  hand_height: float) -> None:
    """World v3: the object starts ``nominal_gap`` above the palm whatever the hand height,
    held there while the hand closes; released, it falls onto a still hand's palm, farther
    than the vicinity allows."""
    task = smoke_task["power"]
    design = replace(_still(reference_design()), hand_height=hand_height)
    with Simulator() as sim:
        c = sim.client
        scene = build_scene(c, design, task, FAST)
        lo, _ = pb.getAABB(scene.obj, -1, physicsClientId=c)
        assert lo[2] - HAND_HEIGHT == pytest.approx(task.grasp.nominal_gap, abs=1e-6)
        assert task.grasp.nominal_gap > PowerGrasp.max_dz and scene.constraint is not None
        pos, _ = _held_then_released(c, scene, task, 480)
        assert not task.grasp.in_vicinity(scene.start_position, pos, ZERO, ZERO)


def test_pinch_lifts_the_hand_off_an_object_on_the_ground(smoke_task) -> None:
    task, design = smoke_task["pinch"], _still(reference_design())
    grasp = task.grasp
    with Simulator() as sim:
        c = sim.client
        scene = build_scene(c, design, task, FAST)
        lo, hi = pb.getAABB(scene.obj, -1, physicsClientId=c)
        assert lo[2] == pytest.approx(1e-3, abs=1e-6)  # on the ground
        assert scene.hand_position[2] > hi[2] and scene.constraint is not None
        rollout = Rollout(c, scene, grasp, FAST, FullSchedule())  # no early end
        rollout.grasp_phase(FAST.close_steps, None, 0)
        start_z = pb.getBasePositionAndOrientation(scene.hand, physicsClientId=c)[0][2]
        rollout.grasp_phase(FAST.transfer_steps, grasp.transfer(c, scene, FAST), 0)
        end_z = pb.getBasePositionAndOrientation(scene.hand, physicsClientId=c)[0][2]
        pos = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=c)[0]
    assert end_z - start_z == pytest.approx(grasp.lift_height, abs=0.01)
    assert not grasp.in_vicinity(scene.start_position, pos, ZERO, ZERO)  # left on the ground


def test_lateral_holds_the_plate_upright_until_the_transfer_releases_it(smoke_task) -> None:
    task, design = smoke_task["lateral"], _still(reference_design())
    with Simulator() as sim:
        c = sim.client
        scene = build_scene(c, design, task, FAST)
        lo, hi = pb.getAABB(scene.obj, -1, physicsClientId=c)
        assert int(np.argmin(np.subtract(hi, lo))) == 1  # thin axis along y
        hand = pb.getAABB(scene.hand, -1, physicsClientId=c)
        assert hand[1][0] < lo[0]  # the palm faces the plate from -x
        pos, orn = _held_then_released(c, scene, task, 240)
        assert pos[2] < scene.start_position[2] - 0.3  # released: it fell out of the vicinity
        assert not task.grasp.in_vicinity(scene.start_position, pos, scene.start_euler,
                                          pb.getEulerFromQuaternion(orn))


@pytest.mark.parametrize("grasp", GRASP_TYPES)
def test_reference_holds_and_a_still_hand_drops(smoke_task, grasp: str) -> None:
    task = smoke_task[grasp]
    with Simulator() as sim:
        held = sim.run(reference_design(), task, FAST, 0)
        dropped = sim.run(_still(reference_design()), task, FAST, 0)
    assert held.success and held.failure is None, held
    assert not dropped.success and dropped.failure, dropped
