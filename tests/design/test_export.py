"""Exported hands: URDF with colours, MJCF that MuJoCo compiles and drives, and
watertight fabrication meshes at the scale asked for."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from codesign.design import (
    JOINT_RANGE,
    PALM_RADIUS,
    PALM_THICKNESS,
    Design,
    decode,
    encode,
    random_feasible,
    reference_design,
)
from codesign.design.__main__ import main
from codesign.design.mjcf import VELOCITY_SLIP, design_to_mjcf


def _designs() -> list[Design]:
    """The reference hand and one feasible random hand of each finger count."""
    theta = random_feasible(1, 7)[0]
    return [reference_design(), *(decode(theta, fingers=n) for n in range(2, 7))]


DESIGNS = _designs()


def test_urdf_materials_colour_every_visual_and_change_nothing_else() -> None:
    design = DESIGNS[3]
    coloured = design.to_urdf(materials=True)
    visuals = list(ET.fromstring(coloured).iter("visual"))
    assert len(visuals) == 1 + design.n_segments + design.n_fingers
    colours = [tuple(map(float, v.find("material/color").get("rgba").split())) for v in visuals]
    assert all(len(c) == 4 and all(0 <= x <= 1 for x in c) for c in colours)
    assert len(set(colours)) == 1 + design.n_fingers + 1, "palm, one per finger, the tips"
    assert "<material" not in design.to_urdf()
    assert re.sub(r"<material .*?</material>", "", coloured) == design.to_urdf()


def _joint_names(design: Design) -> list[str]:
    return [f"finger{i + 1}_joint{k}" for i, n in enumerate(design.segments)
            for k in range(1, n + 1)]


@pytest.mark.parametrize("design", DESIGNS, ids=[f"{d.n_fingers}f" for d in DESIGNS])
def test_mjcf_compiles_with_the_urdf_joints_limits_friction_and_masses(design: Design) -> None:
    model = mujoco.MjModel.from_xml_string(design_to_mjcf(design))
    names = [model.joint(j).name for j in range(model.njnt)]
    assert names == _joint_names(design)
    assert (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE).all()
    assert model.jnt_range == pytest.approx(np.tile(JOINT_RANGE, (model.njnt, 1)))
    assert model.dof_damping == pytest.approx(np.full(model.njnt, design.damping))
    assert model.geom_friction == pytest.approx(
        np.tile([design.lateral_friction, design.spinning_friction, 0.0], (model.ngeom, 1)))
    assert model.ngeom == 1 + design.n_segments + design.n_fingers
    urdf = ET.fromstring(design.to_urdf())
    urdf_mass = sum(float(m.get("value")) for m in urdf.iter("mass"))
    assert model.body_mass.sum() == pytest.approx(urdf_mass)
    assert [model.actuator(a).name for a in range(model.nu)] == names
    assert model.actuator_trntype.tolist() == [mujoco.mjtTrn.mjTRN_JOINT] * model.nu
    assert model.actuator_gainprm[:, 0] == pytest.approx(
        design.max_effort / (VELOCITY_SLIP * design.max_velocity))
    assert model.actuator_forcerange == pytest.approx(
        np.tile([-design.max_effort, design.max_effort], (model.nu, 1)))
    assert model.actuator_ctrlrange == pytest.approx(
        np.tile([-design.max_velocity, design.max_velocity], (model.nu, 1)))


@pytest.mark.parametrize("design", DESIGNS[:3], ids=[f"{d.n_fingers}f" for d in DESIGNS[:3]])
def test_mjcf_velocity_targets_move_the_joints_they_command(design: Design) -> None:
    """Finger 1's palm joint told to curl and finger 2's to open, the others to hold: each
    moves its way at about the target speed."""
    model = mujoco.MjModel.from_xml_string(design_to_mjcf(design))
    data = mujoco.MjData(model)
    curl, opens = 0, design.segments[0]  # finger1_joint1, finger2_joint1
    speed = 0.5 * design.max_velocity
    data.ctrl[curl], data.ctrl[opens] = speed, -speed
    steps, speeds = 300, []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        speeds.append(data.qvel[curl])
    seconds = steps * model.opt.timestep
    assert np.std(speeds[steps // 2:]) < 0.02 * speed, "a steady servo, no chatter"
    assert data.qpos[curl] == pytest.approx(speed * seconds, rel=0.05)
    assert data.qpos[opens] == pytest.approx(-speed * seconds, rel=0.05)
    held = np.delete(data.qpos, [curl, opens])
    assert np.abs(held).max() < 0.1 * speed * seconds


def _extent(design: Design) -> np.ndarray:
    """The straight hand's bounding box size (m), from its parts' sizes."""
    lo, hi = np.array([-PALM_RADIUS] * 2 + [-PALM_THICKNESS]), np.array([PALM_RADIUS] * 2 + [0.0])
    for i, angle in enumerate(design.mount_angles):
        centre = PALM_RADIUS * np.array([math.cos(math.radians(angle)),
                                         math.sin(math.radians(angle))])
        height = sum(design.segment_lengths[i])
        for radius, top in [*((r, height) for r in design.segment_radii[i]),
                            (design.tip_radii[i], height + design.tip_radii[i])]:
            lo[:2] = np.minimum(lo[:2], centre - radius)
            hi[:2] = np.maximum(hi[:2], centre + radius)
            hi[2] = max(hi[2], top)
    return hi - lo


@pytest.mark.parametrize("kind", ["stl", "obj", "3mf", "glb"])
def test_meshes_are_watertight_and_at_the_scale_asked_for(tmp_path: Path, kind: str,
                                                          capsys: pytest.CaptureFixture) -> None:
    design, scale = DESIGNS[2], 25.0
    path = tmp_path / f"hand.{kind}"
    theta = tmp_path / "theta.json"
    theta.write_text(str(encode(design).tolist()))
    assert main([str(theta), "--fingers", str(design.n_fingers), "--scale", str(scale),
                 "-o", str(path)]) == 0, capsys.readouterr().err
    hand = trimesh.load(path, force="mesh")
    assert hand.is_watertight and hand.is_volume
    assert hand.extents == pytest.approx(_extent(design) * scale, rel=2e-3)
    links = sorted((tmp_path / "hand_links").iterdir())
    assert len(links) == 1 + design.n_segments + design.n_fingers
    for link in links:
        mesh = trimesh.load(link, force="mesh")
        assert mesh.is_watertight, link.name
    palm = trimesh.load(tmp_path / "hand_links" / f"palm.{kind}", force="mesh")
    assert palm.extents == pytest.approx(
        scale * np.array([2 * PALM_RADIUS, 2 * PALM_RADIUS, PALM_THICKNESS]), rel=2e-3)


def test_mjcf_from_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "hand.xml"
    assert main(["--seed", "3", "--fingers", "4", "-o", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == model.njnt == decode(np.random.default_rng(3).random(185), 4).n_segments
