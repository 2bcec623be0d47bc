"""What LABO's latent space can reach at its local optimum on Hartmann-6 in 185-d.

Runs ``labo`` (today's defaults; ``--plain``: without ``anchored``, as before it) on
Hartmann-6 embedded in 185-d, batch 2, to ``--budget`` evaluations, then asks of its
latent space at that point, with the true objective as an oracle (no GP):

- ``best``: the best told design's score, and ``reencoded``: the score of
  ``decode(encode(best))`` (does the latent space even hold the best design?);
- ``region``: the best score of ``--samples`` latents drawn uniformly in the current
  trust region around the best's latent (the most qLogNEI could find there), decoded
  plainly and (``region_anchored``) shifted so that the centre decodes to the best;
- ``image``: the best score CMA-ES finds over the whole latent cube through the decoder
  (``--oracle-evals`` evaluations from the best's latent): the best the decoder can
  produce at all;
- ``optimum``: the score of ``decode(encode(argmax))``, the true optimum (3.32) passed
  through the latent space, and its error on the 6 active coordinates.

One JSON object on stdout. Summarized in docs/optimizers.md ("the local optimum").

Example::

    python benchmarks/labo_reach.py --budget 60 --seed 0 --plain
"""

from __future__ import annotations

import argparse
import json
import sys

import cma
import numpy as np
import torch

from codesign.optim import make_optimizer
from codesign.optim.bo import lengthscales
from codesign.optim.synthetic import make_problem


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=60, help="evaluations (>= 12)")
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--oracle-evals", type=int, default=4000)
    parser.add_argument("--plain", action="store_true", help="run labo with anchored=False")
    args = parser.parse_args(argv)
    if args.budget < 12:
        parser.error(f"--budget must be >= 12, got {args.budget}")
    torch.set_num_threads(1)
    problem = make_problem("hartmann6")
    opt = make_optimizer("labo", 185, args.seed, **({"anchored": False} if args.plain else {}))
    while len(opt.history) < args.budget:
        X = opt.ask(2)
        opt.tell(X, problem(X), problem.labels(X))
    opt.ask(2)  # trains the latent space and fits the GP on every told design
    space, active = opt.space, list(problem.active)
    y = problem(opt.history.X)
    best = opt.history.X[int(np.argmax(y))]
    center = space.encode(best[None])[0]
    reencoded = space.decode(center[None])[0]
    rng = np.random.default_rng(args.seed)

    box = opt.region.bounds(center, lengthscales(opt.gp))
    Z = box[0] + (box[1] - box[0]) * rng.random((args.samples, center.size))
    decoded = space.decode(Z)
    region = problem(decoded)
    anchored = problem(np.clip(decoded + best - reencoded, 0, 1))

    es = cma.CMAEvolutionStrategy(center, 0.2, {
        "bounds": [0, 1], "seed": args.seed + 1, "verbose": -9, "popsize": 20,
        "maxfevals": args.oracle_evals})
    while not es.stop():
        Zs = np.asarray(es.ask())
        es.tell(Zs, (-problem(space.decode(Zs))).tolist())
    image = -float(es.result.fbest)

    optimum = problem.argmax.copy()
    inactive = list(problem.inactive)
    optimum[inactive] = best[inactive]
    passed = space.decode(space.encode(optimum[None]))
    print(json.dumps({
        "seed": args.seed, "budget": args.budget, "anchored": opt.config.anchored,
        "best": float(y.max()),
        "reencoded": float(problem(reencoded[None])[0]),
        "reencoded_active_error": float(np.abs(reencoded[active] - best[active]).mean()),
        "region_length": float(opt.region.length),
        "region": float(region.max()), "region_median": float(np.median(region)),
        "region_anchored": float(anchored.max()),
        "region_active_spread": float(decoded[:, active].std(0).mean()),
        "image": image,
        "optimum": float(problem(optimum[None])[0]),
        "optimum_through_latent": float(problem(passed)[0]),
        "optimum_active_error": float(np.abs(passed[0, active] - optimum[active]).mean()),
        "best_to_optimum_active": float(np.abs(best[active] - optimum[active]).mean())}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
