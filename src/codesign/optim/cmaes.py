"""CMA-ES (pycma) on ``[0, 1]^dim``, buffered so that ``ask(n)`` may differ from the popsize.

Buffering: pycma samples whole populations. ``ask(n)`` hands out candidates from a queue
and samples a further population from the *current* distribution whenever the queue runs
dry (pycma allows several ``ask`` per iteration). Told designs are buffered in told order;
as soon as ``popsize`` of them are buffered, the first ``popsize`` go to pycma's ``tell``
(one CMA update) and the candidates still queued, sampled from the old distribution, are
discarded. Told designs beyond that count towards the next population.

Rejected designs (score ``None``): CMA-ES must rank a full population. A rejected design
is ranked below every simulated design of its population: its fitness is the worst
simulated fitness of that population plus one. CMA-ES uses only the ranking of the
fitness values (pycma: "beside for termination decisions, only the ranking ... is
used"; termination is never consulted here), so the offset is immaterial; rejected
designs tie among themselves and keep their told order. A population made only of
rejected designs gets equal fitness (zero), i.e. no selection pressure.

State without pickle: pycma's object is not plain data, so the state dict records the
populations told to pycma (with their fitness and pycma's genotype of each design) and how
many populations were sampled between updates. Loading replays that log into a fresh
pycma object seeded alike (its random numbers come from our own numpy Generator), giving
it each told design's recorded genotype: pycma takes a design's genotype from the designs
it sent, and a design its replay did not send bit for bit (another BLAS or thread count
decomposes the covariance differently in the last digits) would otherwise be mapped back
from its phenotype, which pycma's bound handling cannot invert, and the replay would end
far from the saved distribution (0.18-0.36 in the mean, seen on committed runs). With the
genotypes the replay ends where the saved run was, to the last digits on the same
machine and within ``REPLAY_TOLERANCE`` on another; the saved queue and told designs get
their genotypes too, so the run goes on from the designs it already handed out. A state
saved without genotypes replays as before and must match exactly.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import cma
import numpy as np
import torch

from codesign.optim.base import Optimizer, check_tell, rng_state, set_rng_state
from codesign.optim.configs import CMAES_PAPER, CMAESConfig

__all__ = ["CMAESConfig", "CMAESOptimizer", "CMAES_PAPER", "REPLAY_TOLERANCE",
           "population_fitness"]

#: Largest difference (in any coordinate) between the replayed mean and the saved one that
#: a state with genotypes accepts: float kernels of another machine move the replay in the
#: last digits, a changed pycma or a wrong log by far more.
REPLAY_TOLERANCE = 1e-9


def population_fitness(scores: np.ndarray) -> np.ndarray:
    """pycma's fitness (minimized) of one population's scores, rejected designs last.

    Args:
        scores: Scores, shape (popsize,); NaN marks rejected designs.

    Returns:
        ``-scores`` with each rejected design at the worst simulated fitness plus one
        (zero for all if none was simulated), shape (popsize,).
    """
    fitness = -scores
    rejected = np.isnan(scores)
    fitness[rejected] = fitness[~rejected].max() + 1.0 if (~rejected).any() else 0.0
    return fitness


class CMAESOptimizer(Optimizer):
    """Covariance matrix adaptation with pycma's bound handling on [0, 1] (maximizing).

    Args:
        dim: Dimension of the design space (>= 2 for pycma).
        seed: Seed of the normal samples pycma draws.
        config: CMA-ES settings.
    """

    name = "cmaes"
    config_class = CMAESConfig

    def __init__(self, dim: int, seed: int, config: CMAESConfig | None = None) -> None:
        super().__init__(dim, seed, config or CMAESConfig())
        if self.dim < 2:
            raise ValueError("cmaes needs dim >= 2")
        self._rng = np.random.default_rng(self.seed)
        self._es = self._new_es()
        self.popsize: int = self._es.popsize
        self._queue = np.zeros((0, self.dim))  # sampled, not yet asked
        self._told_X = np.zeros((0, self.dim))  # told, not yet passed to pycma
        self._told_scores = np.zeros(0)  # NaN marks rejected
        self._log: list[dict[str, Any]] = []  # told populations, for the replay
        self._asks = 0  # populations sampled since the last pycma update

    def _new_es(self) -> cma.CMAEvolutionStrategy:
        """A pycma object whose normal samples come from ``self._rng``."""
        config: CMAESConfig = self.config  # type: ignore[assignment]
        options = {
            "bounds": [0.0, 1.0],
            "randn": lambda *shape: self._rng.standard_normal(shape),
            "seed": math.nan,  # pycma must not reseed numpy's global generator
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        if config.popsize is not None:
            options["popsize"] = config.popsize
        if config.separable:
            options["CMA_diagonal"] = True
        return cma.CMAEvolutionStrategy(np.full(self.dim, config.x0), config.sigma0, options)

    def _sample(self) -> None:
        """Sample one population from the current distribution into the queue."""
        self._queue = np.concatenate([self._queue, np.asarray(self._es.ask())])
        self._asks += 1

    def _genotypes(self, X: np.ndarray) -> np.ndarray:
        """pycma's genotype of each design of ``X`` it sent, shape (n, dim); NaN rows for
        designs it did not send (or no longer remembers)."""
        out = np.full(X.shape, np.nan)
        for i, x in enumerate(X):
            entry = self._es.sent_solutions.get(x)
            if entry is not None and entry.get("geno") is not None:
                out[i] = entry["geno"]
        return out

    def _adopt(self, X: np.ndarray, genotypes: np.ndarray) -> None:
        """Make pycma take each design of ``X`` as one it sent with that genotype (rows
        of NaN are left to pycma). A design it sent already keeps its entry, its genotype
        set (a second entry of one design would change what pycma's tell pops)."""
        for x, geno in zip(X, genotypes, strict=True):
            if np.isnan(geno).any():
                continue
            entry = self._es.sent_solutions.get(x)
            if entry is not None:
                entry["geno"] = geno.copy()
            else:
                self._es.sent_solutions.insert(x.copy(), geno=geno.copy(),
                                               iteration=self._es.countiter)

    def _update(self, X: np.ndarray, fitness: np.ndarray) -> None:
        """One pycma update with a full population (fitness is minimized)."""
        if self._asks == 0:  # pycma refuses a tell before any ask in an iteration
            self._sample()
        genotypes = self._genotypes(X)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # pycma's notes on repaired points
            self._es.tell(list(X), list(fitness))
        self._log.append(
            {
                "asks": self._asks,
                "X": torch.from_numpy(X.copy()),
                "fitness": torch.from_numpy(fitness.copy()),
                "geno": torch.from_numpy(genotypes),
            }
        )
        self._asks = 0
        self._queue = np.zeros((0, self.dim))

    def ask(self, n: int) -> np.ndarray:
        """Hand out ``n`` queued candidates, sampling populations as needed.

        Returns:
            Designs, shape (n, dim), in [0, 1].
        """
        n = self._check_n(n)
        while len(self._queue) < n:
            self._sample()
        out, self._queue = self._queue[:n], self._queue[n:]
        return np.clip(out, 0.0, 1.0)

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Buffer the told designs; update CMA for every full population (labels unused)."""
        told = check_tell(self.dim, X, scores, labels)
        self._told_X = np.concatenate([self._told_X, told.X])
        self._told_scores = np.concatenate([self._told_scores, told.scores])
        while len(self._told_X) >= self.popsize:
            k = self.popsize
            self._update(self._told_X[:k], population_fitness(self._told_scores[:k]))
            self._told_X, self._told_scores = self._told_X[k:], self._told_scores[k:]

    @property
    def mean(self) -> np.ndarray:
        """The current mean of the search distribution, shape (dim,), clipped to [0, 1]."""
        return np.clip(self._es.mean, 0.0, 1.0)

    def _extra_state(self) -> dict[str, Any]:
        return {
            "log": [dict(entry) for entry in self._log],
            "asks": self._asks,
            "queue": torch.from_numpy(self._queue.copy()),
            "told_X": torch.from_numpy(self._told_X.copy()),
            "told_scores": torch.from_numpy(self._told_scores.copy()),
            "rng": rng_state(self._rng),
            "es_mean": torch.from_numpy(np.asarray(self._es.mean, dtype=np.float64).copy()),
            "queue_geno": torch.from_numpy(self._genotypes(self._queue)),
            "told_geno": torch.from_numpy(self._genotypes(self._told_X)),
        }

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._es = self._new_es()
        self._log, self._asks = [], 0
        with_genotypes = "queue_geno" in state
        for entry in state["log"]:
            for _ in range(entry["asks"]):
                self._sample()
            if "geno" in entry:
                self._adopt(entry["X"].numpy(), entry["geno"].numpy())
            self._update(entry["X"].numpy(), entry["fitness"].numpy())
        for _ in range(state["asks"]):
            self._sample()
        saved, replayed = state["es_mean"].numpy(), np.asarray(self._es.mean)
        off = float(np.abs(replayed - saved).max()) if len(saved) == len(replayed) else np.inf
        if off > (REPLAY_TOLERANCE if with_genotypes else 0.0):
            raise ValueError(f"the CMA-ES log replays to a mean {off:.3g} from the saved one "
                             + ("(pycma changed?)" if with_genotypes else
                                "(a state saved without genotypes replays exactly only with "
                                "the BLAS and thread count it was made with)"))
        self._queue = state["queue"].numpy().copy()
        self._told_X = state["told_X"].numpy().copy()
        self._told_scores = state["told_scores"].numpy().copy()
        if with_genotypes:
            self._adopt(self._queue, state["queue_geno"].numpy())
            self._adopt(self._told_X, state["told_geno"].numpy())
        set_rng_state(self._rng, state["rng"])
