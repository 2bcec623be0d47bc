from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from codesign.optim.base import Config, History, check_tell, require_positive


@dataclass(frozen=True)
class _Demo(Config):
    count: int = 1
    rate: float = 0.5
    mode: str = "a"
    flag: bool = False
    limit: int | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        require_positive(self, "count")


def test_config_checks_types_and_coerces_int_to_float() -> None:
    assert _Demo(rate=2).rate == 2.0 and isinstance(_Demo(rate=2).rate, float)
    assert _Demo(limit=None).limit is None and _Demo(limit=3).limit == 3
    with pytest.raises(ValueError, match=r"_Demo.count must be int, got True"):
        _Demo(count=True)
    with pytest.raises(ValueError, match=r"_Demo.rate must be float"):
        _Demo(rate="fast")
    with pytest.raises(ValueError, match=r"_Demo.limit must be int \| None"):
        _Demo(limit=1.5)
    with pytest.raises(ValueError, match=r"_Demo.count must be > 0"):
        _Demo(count=0)


def test_config_from_options_names_unknown_and_allowed_options() -> None:
    assert _Demo.from_options({"count": 3}).count == 3
    with pytest.raises(ValueError, match=r"unknown option\(s\) colour.*allowed: count, rate"):
        _Demo.from_options({"colour": 1})


def test_check_tell_converts_none_to_nan_and_validates() -> None:
    X = np.full((3, 4), 0.5)
    told = check_tell(4, X, [1.0, None, 2.0], np.eye(3))
    assert np.isnan(told.scores[1]) and told.feasible.tolist() == [True, False, True]
    assert check_tell(4, X, np.array([1.0, 2.0, 3.0]), None).labels is None
    bad = [
        (np.zeros((3, 5)), [1, 2, 3], None, r"X must have shape \(n, 4\)"),
        (np.zeros(4), [1], None, r"X must have shape"),
        (X + 1.0, [1, 2, 3], None, r"lie in \[0, 1\]"),
        (X, [1, 2], None, r"scores must have shape \(3,\)"),
        (X, [1, float("nan"), 3], None, "NaN"),
        (X, np.array([1, np.nan, 3]), None, "NaN"),
        (X, [1, float("inf"), 3], None, "finite"),
        (X, [[1], [2], [3]], None, "flat sequence"),
        (X, [1, 2, 3], np.ones((2, 3)), r"labels must have shape \(3, n_tasks\)"),
        (X, [1, 2, 3], np.full((3, 2), 0.5), "0 or 1"),
    ]
    for args in bad:
        with pytest.raises(ValueError, match=args[3]):
            check_tell(4, *args[:3])
    with pytest.raises(ValueError, match="labels must have 2 tasks as before, got 3"):
        check_tell(4, X, [1, 2, 3], np.ones((3, 3)), n_tasks=2)


def test_history_pads_missing_labels_with_nan_and_round_trips() -> None:
    history = History(2)
    history.add(check_tell(2, np.zeros((2, 2)), [1.0, None], None))
    assert history.labels is None and history.n_feasible == 1
    history.add(check_tell(2, np.ones((1, 2)), [3.0], np.array([[1.0, 0.0, 1.0]])))
    assert history.n_tasks == 3 and len(history) == 3
    assert np.isnan(history.labels[:2]).all() and history.labels[2].tolist() == [1, 0, 1]
    history.add(check_tell(2, np.ones((1, 2)), [4.0], None))
    assert np.isnan(history.labels[3]).all()
    copy = History(2)
    copy.load_state_dict(history.state_dict())
    np.testing.assert_array_equal(copy.X, history.X)
    np.testing.assert_array_equal(copy.scores, history.scores)
    np.testing.assert_array_equal(copy.labels, history.labels)
