"""``structured``: a trust-region search that uses what the design layer knows of a hand.

TuRBO-1's loop (Eriksson et al. 2019), with the problem's structure (a ``Structure``) put
to use where TuRBO learns it from evaluations or never does:

* **Model**: one GP per block of the structure, on that block's canonical inputs and
  targets. For a hand (``HandStructure``): a block per grasp type of the task set, whose
  inputs are the canonical morphology and that type's controls
  (``design.structure.grasp_inputs``) and whose target is the mean reward of the type's
  tasks (the per-task rewards ``tell`` carries); the predicted score is the task-share
  weighted sum of the blocks less the exact cost term (the ``composite`` model of
  docs/surrogates.md). A design whose inert coordinates differ is the same point.
* **Candidates**: ``n_candidates`` designs around the region's centre, each moving a
  random subset of the centre's *live* coordinates (each with probability
  ``min(1, perturbed / live)``, at least one) to a uniform value in the box of side
  ``length`` around it, then made canonical; designs the structure rejects (fingers
  mounted closer than 12 degrees) are dropped before anything is asked.
* **Batch**: Thompson sampling: per design of the batch one joint posterior draw of every
  block over the candidates, and the candidate with the best drawn score.
* **Region**: TuRBO's size rule (``TrustRegion``). On a collapse the next centre is the
  best of one posterior draw over ``restart_candidates`` random feasible designs and is
  asked first, so the new region's hand structure (finger count, segment counts) is the
  one the model rates best, not a random one; the model keeps every design told.

The initial design: ``n_init`` random feasible canonical designs.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
import torch

from codesign.design import DIM, GRASP_TYPES, decode
from codesign.design.structure import canonical, grasp_inputs, live_mask
from codesign.optim.base import History, Optimizer, check_tell, rng_state, set_rng_state
from codesign.optim.configs import StructuredConfig
from codesign.optim.gp import fit_gp, hyperparameters, seeded_torch
from codesign.optim.space import TrustRegion

__all__ = ["Block", "CubeStructure", "HandStructure", "Structure", "StructuredOptimizer"]

_MAX_DRAWS = 50  # rounds of random draws to fill a sample with feasible designs


@dataclass(frozen=True)
class Block:
    """One additive part of the predicted score.

    Attributes:
        name: what it models (a grasp type, or ``score``).
        inputs: indices of the design coordinates its GP reads, sorted.
        weight: its weight in the score (a grasp type's share of the tasks).
    """

    name: str
    inputs: np.ndarray
    weight: float


class Structure(Protocol):
    """What ``structured`` knows of a problem on ``[0, 1]^dim`` before evaluating it.

    The score is ``sum(block.weight * target_b) - penalty(X)``, ``target_b`` being what
    ``targets`` makes of a told design's score and rewards.
    """

    dim: int
    blocks: tuple[Block, ...]

    def live(self, X: np.ndarray) -> np.ndarray:
        """Booleans (n, dim): the coordinates of designs X (n, dim) that matter."""

    def canonical(self, X: np.ndarray) -> np.ndarray:
        """Designs (n, dim) with every inert coordinate at a fixed value."""

    def assess(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The known part of designs X (n, dim): the penalty (n,) subtracted from the
        blocks' sum, and whether each is rejected unevaluated (n,) booleans."""

    def targets(self, scores: np.ndarray, rewards: np.ndarray | None) -> np.ndarray:
        """Per block the target of each told design, shape (n, blocks); NaN rows where
        it is not known (a rejected design, one told without rewards)."""


class CubeStructure:
    """No structure: every coordinate live, one block (the score), nothing known."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.blocks = (Block("score", np.arange(dim), 1.0),)

    def live(self, X: np.ndarray) -> np.ndarray:
        return np.ones(np.shape(X), bool)

    def canonical(self, X: np.ndarray) -> np.ndarray:
        return np.asarray(X, dtype=np.float64)

    def assess(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(len(X)), np.zeros(len(X), bool)

    def targets(self, scores: np.ndarray, rewards: np.ndarray | None) -> np.ndarray:
        return np.asarray(scores, dtype=np.float64)[:, None]


class HandStructure:
    """The hand problem: theta (185,), a block per grasp type of the training tasks.

    Args:
        task_types: the grasp type of each training task, in task order.
        fingers: the finger count the run fixes, None for a free one.
        cost_weight: the score's weight of the morphology cost (``sim.evaluator``'s).
    """

    def __init__(self, task_types: Sequence[str], fingers: int | None = None,
                 cost_weight: float = 0.1) -> None:
        types = np.asarray(tuple(task_types))
        unknown = sorted(set(types.tolist()) - set(GRASP_TYPES))
        if len(types) == 0 or unknown:
            raise ValueError(f"task types must be a non-empty sequence of {GRASP_TYPES}, "
                             f"got {tuple(task_types)!r}")
        self.fingers, self.cost_weight = fingers, cost_weight
        self.columns = {g: types == g for g in GRASP_TYPES if (types == g).any()}
        self.blocks = tuple(Block(g, grasp_inputs(g), float(c.mean()))
                            for g, c in self.columns.items())
        self.dim = DIM

    def live(self, X: np.ndarray) -> np.ndarray:
        return live_mask(X, self.fingers)

    def canonical(self, X: np.ndarray) -> np.ndarray:
        return canonical(X, self.fingers)

    def assess(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        designs = [decode(x, self.fingers) for x in X]
        return (self.cost_weight * np.array([d.cost for d in designs]),
                np.array([d.rejection is not None for d in designs], bool))

    def targets(self, scores: np.ndarray, rewards: np.ndarray | None) -> np.ndarray:
        if rewards is None:
            return np.full((len(scores), len(self.blocks)), np.nan)
        return np.stack([rewards[:, c].mean(axis=1) for c in self.columns.values()], axis=1)


class StructuredOptimizer(Optimizer):
    """The search of the module docstring.

    Args:
        dim: Dimension of the design space (the structure's).
        seed: Seed of every random choice, fit and draw.
        config: Settings.
        structure: What is known of the problem; None: nothing (``CubeStructure``).

    Attributes:
        history: Every design told, with scores and rewards.
        restarts: Number of region restarts so far.
        last_timings: Seconds the last proposal spent in ``fit`` and ``acquisition``.
    """

    name = "structured"
    config_class = StructuredConfig
    uses_structure: ClassVar[bool] = True
    wants_rewards: ClassVar[bool] = True

    def __init__(self, dim: int, seed: int, config: StructuredConfig | None = None,
                 structure: Structure | None = None) -> None:
        super().__init__(dim, seed, config or StructuredConfig())
        self.structure: Structure = structure or CubeStructure(self.dim)
        if self.structure.dim != self.dim:
            raise ValueError(f"the structure is of dimension {self.structure.dim}, the "
                             f"optimizer of {self.dim}")
        self.region = TrustRegion.from_config(self.config)
        self.history = History(self.dim)
        self._rng = np.random.default_rng(self.seed)
        self._since = 0  # first record of the current region
        self._anchor: np.ndarray | None = None  # a restart's centre, until a design is told
        self._warm: dict[str, dict[str, torch.Tensor]] = {}
        self.restarts = 0
        self.last_timings: dict[str, float] = {}

    @classmethod
    def from_options(cls, dim: int, seed: int, options: dict[str, Any]) -> Optimizer:
        """Make the optimizer from the config's fields and, under ``structure``, a
        ``Structure`` (see ``Optimizer.from_options``)."""
        options = dict(options)
        structure = options.pop("structure", None)
        return cls(dim, seed, cls.config_class.from_options(options), structure)

    @property
    def in_initial_design(self) -> bool:
        """Whether the next ``ask`` is random."""
        config: StructuredConfig = self.config  # type: ignore[assignment]
        return len(self.history) < config.n_init or self._training()[0].sum() < 2

    def ask(self, n: int) -> np.ndarray:
        """Propose ``n`` feasible canonical designs, shape (n, dim)."""
        n = self._check_n(n)
        if self.in_initial_design:
            return self._feasible_sample(n)[0]
        seed = int(self._rng.integers(2**31))
        start = time.perf_counter()
        models = self._fit(seed)
        fitted = time.perf_counter()
        chosen = [] if self._anchor is None else [self._anchor]
        X = np.concatenate([np.array(chosen).reshape(-1, self.dim),
                            self._thompson(models, *self._candidates(), n - len(chosen),
                                           seed)])
        self._anchor = None
        self.last_timings = {"fit": fitted - start, "acquisition": time.perf_counter() - fitted}
        return X

    def tell(self, X: np.ndarray, scores: Sequence[float | None] | np.ndarray,
             labels: np.ndarray | None = None, rewards: np.ndarray | None = None) -> None:
        """Record the designs (see ``Optimizer.tell``; labels unused); count the batch
        for the region once the model proposes."""
        told = check_tell(self.dim, X, scores, labels, self.history.n_tasks, rewards)
        config: StructuredConfig = self.config  # type: ignore[assignment]
        modelled = len(self.history) >= config.n_init
        before = self.history.scores[self._since:]
        best_before = np.nanmax(before) if np.isfinite(before).any() else None
        self.history.add(told)
        if modelled and best_before is not None:
            feasible = told.scores[told.feasible]
            improved = bool(len(feasible)) and \
                feasible.max() > best_before + 1e-3 * abs(best_before)
            self.region.update(improved)
            if self.region.collapsed:
                self._restart()

    def _training(self) -> tuple[np.ndarray, np.ndarray]:
        """The rows of the record the model learns from (every block's target known and a
        score), (N,) booleans, and every row's targets, (N, blocks)."""
        targets = self.structure.targets(self.history.scores, self.history.rewards)
        return np.isfinite(targets).all(axis=1) & ~np.isnan(self.history.scores), targets

    def _feasible(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The canonical designs of X (m, dim) the structure does not reject, (k, dim),
        and their penalties, (k,)."""
        penalty, rejected = self.structure.assess(X)
        return X[~rejected], penalty[~rejected]

    def _feasible_sample(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` uniform random designs, canonical, none rejected, shape (n, dim), and
        their penalties, (n,)."""
        found, penalties = np.zeros((0, self.dim)), np.zeros(0)
        for _ in range(_MAX_DRAWS):
            X, penalty = self._feasible(
                self.structure.canonical(self._rng.random((max(n, 8), self.dim))))
            found, penalties = np.concatenate([found, X]), np.concatenate([penalties, penalty])
            if len(found) >= n:
                return found[:n], penalties[:n]
        raise RuntimeError(f"no feasible design in {_MAX_DRAWS} rounds of random draws")

    def _fit(self, seed: int) -> list[Any]:
        """One GP per block on the modelled records' canonical inputs."""
        config: StructuredConfig = self.config  # type: ignore[assignment]
        rows, targets = self._training()
        Z = self.structure.canonical(self.history.X[rows])
        targets = targets[rows]
        models = []
        for b, block in enumerate(self.structure.blocks):
            warm = self._warm.get(block.name) if config.warm_start else None
            model = fit_gp(Z[:, block.inputs], targets[:, b], config.kernel, seed + b, warm)
            self._warm[block.name] = hyperparameters(model)
            models.append(model)
        return models

    def _centre(self) -> np.ndarray:
        """The region's centre: a restart's anchor until it is told, then the best design
        told since the region started (the best of all before any)."""
        if self._anchor is not None:
            return self._anchor
        since = self.history.scores[self._since:]
        if np.isfinite(since).any():
            return self.history.X[self._since + int(np.nanargmax(since))]
        return self.history.X[int(np.nanargmax(self.history.scores))]

    def _candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """Feasible canonical designs around the centre (see the module docstring), (m,
        dim), and their penalties, (m,)."""
        config: StructuredConfig = self.config  # type: ignore[assignment]
        centre = self.structure.canonical(self._centre()[None])[0]
        live = np.flatnonzero(self.structure.live(centre[None])[0])
        m = config.n_candidates
        chance = min(1.0, config.perturbed / len(live))
        moved = self._rng.random((m, len(live))) < chance
        moved[np.arange(m), self._rng.integers(len(live), size=m)] = True
        low = np.clip(centre[live] - self.region.length / 2, 0.0, 1.0)
        high = np.clip(centre[live] + self.region.length / 2, 0.0, 1.0)
        X = np.repeat(centre[None], m, axis=0)
        X[:, live] = np.where(moved, low + (high - low) * self._rng.random((m, len(live))),
                              centre[live])
        return self._feasible(self.structure.canonical(X))

    def _thompson(self, models: list[Any], X: np.ndarray, penalty: np.ndarray, q: int,
                  seed: int) -> np.ndarray:
        """``q`` distinct designs of X (m, dim) with penalties (m,), each the best of one
        joint draw."""
        if q <= 0:
            return np.zeros((0, self.dim))
        if len(X) < q:
            more, extra = self._feasible_sample(q - len(X))
            X, penalty = np.concatenate([X, more]), np.concatenate([penalty, extra])
        draws = self._draws(models, X, penalty, q, seed)  # (q, m)
        picked: list[int] = []
        for draw in draws:
            order = np.argsort(-draw, kind="stable")
            picked.append(int(next(i for i in order if i not in picked)))
        return X[picked]

    def _draws(self, models: list[Any], X: np.ndarray, penalty: np.ndarray, q: int,
               seed: int) -> np.ndarray:
        """``q`` joint posterior draws of the predicted score over X (m, dim) with
        penalties (m,): (q, m)."""
        total = np.tile(-penalty, (q, 1))
        with seeded_torch(seed), torch.no_grad():
            for block, model in zip(self.structure.blocks, models, strict=True):
                inputs = torch.as_tensor(X[:, block.inputs], dtype=torch.float64)
                sample = model.posterior(inputs).rsample(torch.Size([q]))
                total += block.weight * sample.squeeze(-1).numpy()
        return total

    def _restart(self) -> None:
        """A new region centred on the best of one draw over random feasible designs."""
        config: StructuredConfig = self.config  # type: ignore[assignment]
        seed = int(self._rng.integers(2**31))
        X, penalty = self._feasible_sample(config.restart_candidates)
        draw = self._draws(self._fit(seed), X, penalty, 1, seed)[0]
        self._anchor = X[int(np.argmax(draw))]
        self._since = len(self.history)
        self.region.reset()
        self.restarts += 1

    def _extra_state(self) -> dict[str, Any]:
        return {
            "history": self.history.state_dict(),
            "rng": rng_state(self._rng),
            "since": self._since,
            "anchor": None if self._anchor is None else torch.from_numpy(self._anchor.copy()),
            "restarts": self.restarts,
            "warm": {k: {n: p.clone() for n, p in v.items()} for k, v in self._warm.items()},
            "region": self.region.state_dict(),
        }

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.history.load_state_dict(state["history"])
        set_rng_state(self._rng, state["rng"])
        self._since, self.restarts = int(state["since"]), int(state["restarts"])
        self._anchor = None if state["anchor"] is None else state["anchor"].numpy().copy()
        self._warm = state["warm"]
        self.region.load_state_dict(state["region"])
