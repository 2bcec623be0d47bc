"""codesign.design.structure: live coordinates, the canonical form, the grasp-type blocks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codesign.design import DIM, GRASP_TYPES, LAYOUT, Design, decode, encode, reference_design
from codesign.design.structure import (
    ALWAYS_INERT,
    CONTROL,
    INERT_VALUE,
    MAYBE_LIVE,
    MORPHOLOGY,
    canonical,
    grasp_inputs,
    live_mask,
)

seeds = st.integers(0, 2**32 - 1)
finger_choice = st.one_of(st.none(), st.integers(2, 6))


def _hand(theta: np.ndarray, fingers: int | None) -> tuple[Design, str, tuple]:
    """The decoded design, its URDF and its joint velocities per grasp type."""
    d = decode(theta, fingers=fingers)
    return d, d.to_urdf(), tuple(d.joint_velocities(g) for g in GRASP_TYPES)


def _moved(value: float, rng: np.random.Generator) -> float:
    """A value in [0, 1] at least 0.3 away from ``value`` (out of any integer bin)."""
    far = [x for x in rng.random(20) if abs(x - value) >= 0.3]
    return far[0] if far else (0.0 if value > 0.5 else 1.0)


@settings(max_examples=100, deadline=None)
@given(seeds, finger_choice)
def test_inert_coordinates_do_not_change_the_hand(seed: int, fingers: int | None) -> None:
    rng = np.random.default_rng(seed)
    theta = rng.random(DIM)
    mask = live_mask(theta, fingers)
    other = np.where(mask, theta, rng.random(DIM))
    assert (live_mask(other, fingers) == mask).all()
    d, urdf, velocities = _hand(theta, fingers)
    d2, urdf2, velocities2 = _hand(other, fingers)
    assert d2 == d and urdf2 == urdf and velocities2 == velocities


@settings(max_examples=25, deadline=None)
@given(seeds, finger_choice)
def test_every_live_coordinate_changes_the_hand(seed: int, fingers: int | None) -> None:
    rng = np.random.default_rng(seed)
    theta = rng.random(DIM)
    d, urdf, velocities = _hand(theta, fingers)
    control = set(np.concatenate(list(CONTROL.values())).tolist())
    for i in np.flatnonzero(live_mask(theta, fingers)):
        other = theta.copy()
        other[i] = _moved(theta[i], rng)
        d2, urdf2, velocities2 = _hand(other, fingers)
        assert d2 != d, i
        if i in control:
            assert velocities2 != velocities, i
        elif i != LAYOUT.slice("hand_height").start:  # the height is the task's, not the URDF's
            assert urdf2 != urdf, i


@settings(max_examples=100, deadline=None)
@given(seeds, finger_choice)
def test_canonical_is_the_same_hand_and_idempotent(seed: int, fingers: int | None) -> None:
    theta = np.random.default_rng(seed).random(DIM)
    c = canonical(theta, fingers)
    assert _hand(c, fingers) == _hand(theta, fingers)
    np.testing.assert_array_equal(canonical(c, fingers), c)
    assert (c[~live_mask(theta, fingers)] == INERT_VALUE).all()


def test_two_thetas_of_one_hand_are_one_canonical_point() -> None:
    rng = np.random.default_rng(0)
    theta = rng.random(DIM)
    d = decode(theta)
    again = encode(d)  # another theta of the same hand: integer bins at their centre
    other = np.where(live_mask(theta), theta, rng.random(DIM))
    assert decode(again) == d and not np.allclose(again, theta)
    np.testing.assert_allclose(canonical(again), canonical(theta), rtol=0, atol=1e-12)  # encode
    np.testing.assert_array_equal(canonical(other), canonical(theta))
    batch = canonical(np.stack([theta, other, again]))
    assert batch.shape == (3, DIM) and np.allclose(batch, canonical(theta), rtol=0, atol=1e-12)


def test_counts_and_blocks() -> None:
    assert ALWAYS_INERT.size == 33 and MAYBE_LIVE.size == DIM - 33
    assert MORPHOLOGY.size == 122 and all(CONTROL[g].size == 21 for g in GRASP_TYPES)
    assert np.array_equal(np.sort(np.concatenate([MORPHOLOGY, *CONTROL.values()])),
                          np.arange(DIM))
    assert all(grasp_inputs(g).size == 122 - 24 + 18 for g in GRASP_TYPES)
    assert not np.isin(ALWAYS_INERT, grasp_inputs("pinch")).any()
    with pytest.raises(ValueError, match="grasp type"):
        grasp_inputs("hook")
    with pytest.raises(ValueError):
        ALWAYS_INERT[0] = 1  # read-only


def test_the_largest_hand_reads_every_coordinate_but_the_always_inert() -> None:
    full = live_mask(np.ones(DIM))  # 6 fingers of 6 segments
    assert np.array_equal(np.flatnonzero(~full), ALWAYS_INERT)
    fixed = live_mask(np.ones(DIM), fingers=6)
    assert np.array_equal(np.flatnonzero(~fixed),
                          np.sort(np.r_[ALWAYS_INERT, LAYOUT.slice("n_fingers").start]))
    never = np.zeros(DIM, bool)
    for seed in range(200):
        never |= live_mask(np.random.default_rng(seed).random(DIM))
    assert np.array_equal(np.flatnonzero(~never), ALWAYS_INERT)


def test_the_smallest_hand() -> None:
    theta = np.zeros(DIM)  # 2 fingers of 2 segments
    mask = live_mask(theta)
    # 7 scalars, the finger count; per finger: count, tip, mount, 2 x 2 sizes; palm + tip x 3
    assert mask.sum() == 7 + 1 + 2 * (3 + 4) + 2 * 2 * 3
    assert not mask[LAYOUT.slice("control_power")][1]  # finger 1's self velocity


def test_a_two_segment_finger_has_no_self_velocity() -> None:
    d = reference_design()
    assert all(c[1] == 0.0 for g in d.controls for c in g)
    controls = tuple(((1.0, 0.5, 1.0),) * 3 for _ in GRASP_TYPES)
    with pytest.raises(ValueError, match="no finger-self joint"):
        Design(**{**{f: getattr(d, f) for f in d.__dataclass_fields__}, "controls": controls})


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="shape"):
        live_mask(np.zeros(DIM - 1))
    with pytest.raises(ValueError, match="shape"):
        canonical(np.zeros((2, 2, DIM)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        canonical(np.full(DIM, 1.5))
    with pytest.raises(ValueError, match="fingers"):
        live_mask(np.zeros(DIM), fingers=7)
