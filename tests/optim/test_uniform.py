from __future__ import annotations

import numpy as np

from codesign.optim import make_optimizer


def test_uniform_draws_iid_from_its_seeded_generator_and_ignores_tells() -> None:
    opt = make_optimizer("uniform", 5, 3)
    first = opt.ask(4)
    opt.tell(first, [None, 1.0, 2.0, None])
    np.testing.assert_array_equal(
        np.vstack([first, opt.ask(2)]), np.random.default_rng(3).random((6, 5))
    )


def test_uniform_covers_the_cube() -> None:
    X = make_optimizer("uniform", 3, 0).ask(5000)
    np.testing.assert_allclose(X.mean(axis=0), 0.5, atol=0.02)
    np.testing.assert_allclose(X.std(axis=0), np.sqrt(1 / 12), atol=0.01)
