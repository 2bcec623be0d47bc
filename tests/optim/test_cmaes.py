from __future__ import annotations

import json

import numpy as np
import pytest

from codesign.optim import make_optimizer
from codesign.optim.cmaes import population_fitness
from codesign.optim.synthetic import make_problem, run


def test_asks_of_any_size_are_buffered_into_populations() -> None:
    opt = make_optimizer("cmaes", 6, 0, popsize=5)
    X = np.vstack([opt.ask(3), opt.ask(4)])  # 7 > popsize: a second population is sampled
    assert opt._es.countiter == 0
    opt.tell(X[:3], [1.0, 2.0, 3.0])
    assert opt._es.countiter == 0
    opt.tell(X[3:], [4.0, 5.0, 6.0, 7.0])  # the first 5 told form one population
    assert opt._es.countiter == 1
    mean_after_one = opt.mean.copy()
    opt.tell(opt.ask(3), [0.0, 0.0, 0.0])  # 2 left over + 3 = the next population
    assert opt._es.countiter == 2
    assert not np.array_equal(opt.mean, mean_after_one)


def test_rejected_designs_rank_below_every_simulated_one() -> None:
    fitness = population_fitness(np.array([1.0, np.nan, 3.0, np.nan]))
    assert fitness.tolist() == [-1.0, 0.0, -3.0, 0.0]
    assert np.argsort(fitness, kind="stable").tolist() == [2, 0, 1, 3]
    np.testing.assert_array_equal(population_fitness(np.full(3, np.nan)), np.zeros(3))


def test_rejection_pushes_the_mean_away() -> None:
    # Designs whose first coordinate exceeds 0.5 are rejected; the rest score 0: CMA-ES
    # must move towards small first coordinates.
    opt = make_optimizer("cmaes", 10, 0, popsize=8)
    for _ in range(15):
        X = opt.ask(8)
        opt.tell(X, [None if x[0] > 0.5 else 0.0 for x in X])
    assert opt.mean[0] < 0.3


def test_state_is_plain_data() -> None:
    opt = make_optimizer("cmaes", 6, 0, popsize=4)
    run(opt, make_problem("hartmann6", dim=6), budget=10, batch=3)
    state = opt.state_dict()
    plain = json.loads(json.dumps(state, default=lambda t: t.tolist()))
    assert plain["method"] == "cmaes" and len(plain["log"]) == 2


def test_cmaes_beats_uniform_at_a_larger_budget() -> None:
    problem = make_problem("hartmann6")
    seeds = range(3)
    uniform = [run(make_optimizer("uniform", 185, s), problem, 400, 19).max() for s in seeds]
    cmaes = [run(make_optimizer("cmaes", 185, s), problem, 400, 19).max() for s in seeds]
    assert np.median(cmaes) > np.median(uniform) + 0.1


def test_separable_is_the_default_and_the_paper_learns_a_full_covariance() -> None:
    problem = make_problem("hartmann6", dim=6)
    diagonal = make_optimizer("cmaes", 6, 0, popsize=4)
    full = make_optimizer("cmaes", 6, 0, popsize=4, separable=False)
    assert diagonal.config.separable and diagonal._es.opts["CMA_diagonal"] is True
    for opt in (diagonal, full):
        run(opt, problem, budget=40, batch=4)
    off_diagonal = full._es.sm.covariance_matrix - np.diag(np.diag(full._es.sm.covariance_matrix))
    assert np.abs(off_diagonal).max() > 1e-6
    assert not np.array_equal(diagonal.ask(4), full.ask(4))


def _other_kernels(monkeypatch) -> None:
    """From now on, pycma's samples differ from this machine's in the last digits, as they
    do under another BLAS or thread count (its matrix products round differently)."""
    import cma

    ask_geno = cma.CMAEvolutionStrategy.ask_geno

    def nudged(self, *args, **kwargs):
        return [g * (1 + 1e-15) for g in ask_geno(self, *args, **kwargs)]

    monkeypatch.setattr(cma.CMAEvolutionStrategy, "ask_geno", nudged)


def _made(budget: int) -> tuple[dict, np.ndarray]:
    """The paper's CMA-ES after ``budget`` evaluations in batches of 2 (a state saved
    mid-population), and what it asks next."""
    opt = make_optimizer("cmaes", 40, 0, popsize=7)
    run(opt, make_problem("hartmann6", dim=40), budget=budget, batch=2)
    return opt.state_dict(), opt.ask(2)


def test_a_state_resumes_under_other_float_kernels(monkeypatch) -> None:
    """Loaded where eigendecompositions differ in the last digit, a state continues from the
    saved distribution: the replay ends within REPLAY_TOLERANCE of the saved mean and the
    next asks are those of the run left alone, to 1e-9. Without the told designs'
    genotypes (a state saved before they were kept), the replay would end far away, and
    such a state is refused there."""
    from codesign.optim.cmaes import REPLAY_TOLERANCE

    state, then = _made(60)
    _other_kernels(monkeypatch)
    resumed = make_optimizer("cmaes", 40, 0, popsize=7)
    resumed.load_state_dict(state)
    assert np.abs(resumed._es.mean - state["es_mean"].numpy()).max() <= REPLAY_TOLERANCE
    assert np.abs(resumed.ask(2) - then).max() < 1e-9

    without = {k: v for k, v in state.items() if k not in ("queue_geno", "told_geno")}
    without["log"] = [{k: v for k, v in e.items() if k != "geno"} for e in state["log"]]
    with pytest.raises(ValueError, match="a state saved without genotypes replays exactly only"):
        make_optimizer("cmaes", 40, 0, popsize=7).load_state_dict(without)
