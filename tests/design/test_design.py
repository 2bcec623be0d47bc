"""The design space: decode/encode, cost, rejection, URDF, bad input."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codesign.design import (
    DIM,
    GRASP_TYPES,
    LAYOUT,
    N_CONTROL,
    N_MORPHOLOGY,
    decode,
    encode,
    morphology_cost,
    random_feasible,
    reference_design,
    reference_theta,
)

thetas = st.integers(0, 2**32 - 1).map(lambda s: np.random.default_rng(s).random(DIM))
finger_choice = st.one_of(st.none(), st.integers(2, 6))


def test_layout_sizes() -> None:
    assert (DIM, N_MORPHOLOGY, N_CONTROL) == (185, 122, 63)
    sizes = {b.name: b.size for b in LAYOUT.blocks}
    assert sizes["segment_length"] + sizes["segment_radius"] == 96
    assert sum(sizes[f"control_{g}"] for g in GRASP_TYPES) == 63


@settings(max_examples=200, deadline=None)
@given(thetas, finger_choice)
def test_decode_valid_input(theta: np.ndarray, fingers: int | None) -> None:
    d = decode(theta, fingers=fingers)
    assert 2 <= d.n_fingers <= 6
    if fingers is not None:
        assert d.n_fingers == fingers
    assert all(2 <= s <= 6 for s in d.segments)
    assert all(1.0 <= x <= 1.5 for f in d.segment_lengths for x in f)
    assert all(0.2 <= x <= 0.4 for f in d.segment_radii for x in f)
    assert len(d.joint_velocities("power")) == d.n_segments
    assert all(abs(v) <= d.max_velocity + 1e-12 for v in d.joint_velocities("lateral"))


@settings(max_examples=200, deadline=None)
@given(thetas, finger_choice)
def test_cost_formula(theta: np.ndarray, fingers: int | None) -> None:
    d = decode(theta, fingers=fingers)
    n_f, n_s = d.n_fingers, sum(d.segments)
    assert d.cost == pytest.approx((n_f - 2) / 4 + (n_s - 3) / 3)
    assert morphology_cost(d, "per_finger") == pytest.approx(
        (n_f - 2) / 4 + sum((s - 3) / 3 for s in d.segments)
    )


@settings(max_examples=200, deadline=None)
@given(thetas, finger_choice)
def test_encode_decode_round_trip(theta: np.ndarray, fingers: int | None) -> None:
    d = decode(theta, fingers=fingers)
    again = decode(encode(d), fingers=fingers)
    assert again == d
    assert decode(encode(d)) == d  # the finger count is encoded too


def test_unused_dimensions_are_ignored() -> None:
    theta = np.random.default_rng(3).random(DIM)
    d = decode(theta, fingers=2)
    other = theta.copy()
    # finger 3..6 slots, segment slots 7-8 and the reserved control dims do not matter
    other[LAYOUT.slice("tip_radius")][2:] = 0.0
    other[LAYOUT.slice("mount_offset")][2:] = 0.0
    lengths = other[LAYOUT.slice("segment_length")].reshape(6, 8)
    lengths[:, 6:] = 1.0
    lengths[2:, :] = 1.0
    other[LAYOUT.slice("segment_length")] = lengths.ravel()
    for g in GRASP_TYPES:
        other[LAYOUT.slice(f"control_{g}")][18:] = 0.0
    assert decode(other, fingers=2) == d


def test_equality_notices_a_change() -> None:
    d = decode(np.random.default_rng(4).random(DIM))
    theta = encode(d)
    theta[LAYOUT.slice("segment_mass")] = (theta[LAYOUT.slice("segment_mass")] + 0.3) % 1.0
    assert decode(theta) != d


@pytest.mark.parametrize("k", [2, 3, 4, 5, 6])
def test_finger_ablation(k: int) -> None:
    rng = np.random.default_rng(k)
    for _ in range(20):
        d = decode(rng.random(DIM), fingers=k)
        assert d.n_fingers == k and len(d.segments) == k and len(d.mount_angles) == k


def _with_offsets(offsets: list[float]) -> np.ndarray:
    """A random theta with len(offsets) fingers at these sector offsets."""
    theta = np.random.default_rng(0).random(DIM)
    theta[LAYOUT.slice("n_fingers")] = LAYOUT.block("n_fingers").to_unit(np.array([len(offsets)]))
    theta[LAYOUT.slice("mount_offset")][: len(offsets)] = offsets
    return theta


def _with_mounts(angles: list[float]) -> np.ndarray:
    n = len(angles)
    return _with_offsets([a * n / 360 - i for i, a in enumerate(angles)])


@pytest.mark.parametrize(
    ("angles", "rejected"),
    [
        ([110.0, 121.9, 250.0], True),
        ([110.0, 122.1, 250.0], False),
        ([6.9, 200.0, 355.0], True),  # across 0 degrees: 11.9 apart
        ([7.1, 200.0, 355.0], False),
    ],
)
def test_twelve_degree_rule(angles: list[float], rejected: bool) -> None:
    d = decode(_with_mounts(angles))
    np.testing.assert_allclose(d.mount_angles, angles)
    assert (d.rejection is not None) == rejected
    if rejected:
        assert "11.9 deg" in d.rejection and "12" in d.rejection


def test_centre_of_the_cube_is_feasible() -> None:
    """theta = 0.5 spreads the fingers evenly, whatever their number."""
    for k in range(2, 7):
        d = decode(np.full(DIM, 0.5), fingers=k)
        assert d.rejection is None
        np.testing.assert_allclose(np.diff(d.mount_angles), 360 / k)


def test_unused_fingers_do_not_reject() -> None:
    theta = _with_offsets([0.05, 0.5, 0.5, 0.97])  # finger 4 would sit 7.2 deg from finger 1
    assert decode(theta, fingers=3).rejection is None
    assert "7.2 deg" in decode(theta, fingers=4).rejection


def test_encode_rejects_angle_outside_its_sector() -> None:
    d = replace(reference_design(), mount_angles=(0.0, 12.5, 240.0))
    with pytest.raises(ValueError, match=re.escape("finger 2 is mounted at 12.5 deg; "
                                                   "with 3 fingers "
                                                   "it must lie in its sector [120, 240] deg")):
        encode(d)


@pytest.mark.parametrize(
    ("theta", "message"),
    [
        (np.full(184, 0.5), "shape (185,)"),
        (np.full((2, 185), 0.5), "shape (185,)"),
        (np.r_[np.full(184, 0.5), np.nan], "NaN"),
        (np.r_[np.full(184, 0.5), 1.01], "[0, 1]"),
        (np.r_[-0.1, np.full(184, 0.5)], "[0, 1]"),
    ],
)
def test_bad_theta(theta: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        decode(theta)


@pytest.mark.parametrize("fingers", [1, 7, 0, -3, 2.5, True, "3"])
def test_bad_fingers(fingers: object) -> None:
    with pytest.raises(ValueError, match=r"fingers must be None \(free\) or an integer in 2\.\.6"):
        decode(np.full(DIM, 0.5), fingers=fingers)  # type: ignore[arg-type]


def _load(urdf: str, tmp_path, name: str) -> tuple[int, int]:
    path = tmp_path / f"{name}.urdf"
    path.write_text(urdf)
    client = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
    return client, body


@settings(max_examples=40, deadline=None)
@given(thetas, finger_choice)
def test_urdf_loads_with_expected_joints(
    tmp_path_factory, theta: np.ndarray, fingers: int | None
) -> None:
    d = decode(theta, fingers=fingers)
    if d.rejection is not None:
        return
    urdf = d.to_urdf()
    root = ET.fromstring(urdf)  # well-formed XML
    for inertial in root.iter("inertial"):
        assert float(inertial.find("mass").get("value")) > 0
        inertia = inertial.find("inertia")
        assert all(float(inertia.get(k)) > 0 for k in ("ixx", "iyy", "izz"))
    client, body = _load(urdf, tmp_path_factory.mktemp("urdf"), "hand")
    try:
        n = pb.getNumJoints(body, physicsClientId=client)
        info = [pb.getJointInfo(body, j, physicsClientId=client) for j in range(n)]
        names = [i[1].decode() for i in info]
        assert len(set(names)) == n
        movable = [i for i in info if i[2] == pb.JOINT_REVOLUTE]
        assert len(movable) == d.n_segments
        palm_attached = [i for i in info if i[16] == -1]
        assert len(palm_attached) == d.n_fingers
        assert all(i[2] == pb.JOINT_REVOLUTE for i in palm_attached)
        for i in movable:
            assert i[10] == pytest.approx(d.max_effort) and i[11] == pytest.approx(d.max_velocity)
            assert i[6] == pytest.approx(d.damping)
        for j in range(n):  # the fixed base reports mass 0 in PyBullet
            dyn = pb.getDynamicsInfo(body, j, physicsClientId=client)
            assert dyn[0] > 0
            assert all(x > 0 for x in dyn[2])
            assert dyn[1] == pytest.approx(d.lateral_friction)
    finally:
        pb.disconnect(client)


def test_urdf_names_readable() -> None:
    urdf = reference_design().to_urdf()
    for name in ("palm", "finger1_seg1", "finger2_seg2", "finger3_tip", "finger3_joint1"):
        assert f'name="{name}"' in urdf


def test_urdf_deterministic() -> None:
    theta = np.random.default_rng(9).random(DIM)
    assert decode(theta).to_urdf().encode() == decode(theta.copy()).to_urdf().encode()


def test_reference_design_is_feasible_and_cheap() -> None:
    d = decode(reference_theta())
    assert d == reference_design()
    assert d.rejection is None
    assert d.cost < 2.0


def test_fingers_curl_towards_palm_centre(tmp_path) -> None:
    """A positive joint angle moves the fingertip towards the palm axis."""
    d = reference_design()
    client, body = _load(d.to_urdf(), tmp_path, "ref")
    try:
        tip = next(j for j in range(pb.getNumJoints(body, physicsClientId=client))
                   if pb.getJointInfo(body, j, physicsClientId=client)[12] == b"finger1_tip")
        def radial() -> float:
            x, y, _ = pb.getLinkState(body, tip, physicsClientId=client)[0]
            return math.hypot(x, y)
        straight = radial()
        pb.resetJointState(body, 0, 0.5, physicsClientId=client)
        assert radial() < straight - 0.3
    finally:
        pb.disconnect(client)


def test_export_command(tmp_path) -> None:
    out = tmp_path / "hand.urdf"
    run = subprocess.run(
        [sys.executable, "-m", "codesign.design", "--seed", "0", "--fingers", "3", "-o", str(out)],
        capture_output=True, text=True, check=True,
    )
    assert "fingers   3" in run.stdout and "cost" in run.stdout and "rejection" in run.stdout
    assert out.read_text() == decode(np.random.default_rng(0).random(DIM),
                                     fingers=3).to_urdf(materials=True)
    theta_file = tmp_path / "theta.json"
    theta_file.write_text("[0.5, 0.5]")
    bad = subprocess.run([sys.executable, "-m", "codesign.design", str(theta_file)],
                         capture_output=True, text=True)
    assert (
        bad.returncode == 2
        and "theta has 2 values" in bad.stderr
        and len(bad.stderr.strip().splitlines()) == 1
    )


def test_random_feasible_designs_are_uniform_draws_that_pass_the_rejection_rule() -> None:
    thetas = random_feasible(40, 3)  # about 1 in 20 uniform draws is rejected
    assert thetas.shape == (40, DIM) and ((thetas >= 0) & (thetas < 1)).all()
    assert all(decode(t).rejection is None for t in thetas)
    rng = np.random.default_rng(3)
    draws = rng.random((200, DIM))
    kept = [t for t in draws if decode(t).rejection is None][:40]
    assert len(kept) == 40 and np.array_equal(np.stack(kept), thetas), "the rejected skipped"
    assert any(decode(t).rejection is not None for t in draws[:40]), "some were rejected"
    assert np.array_equal(random_feasible(40, np.random.default_rng(3)), thetas)
    assert random_feasible(0, 3).shape == (0, DIM)
