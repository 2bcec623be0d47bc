"""TuRBO-1 (Eriksson et al. 2019): BO in one trust region that adapts and restarts.

The GP and the acquisition are ``bo``'s (qLogNEI by default, maximized inside the region:
a box around the best design, stretched by the GP's lengthscales). The region's side
doubles after ``success_tolerance`` improving batches in a row and halves after
``failure_tolerance`` batches without an improvement of 0.1%; when it falls below
``length_min`` the method restarts: a new initial design and a GP on the designs told
since.

Settings for a 200-evaluation budget in 185 dimensions: the published defaults want
``2 d = 370`` initial points and a failure tolerance of ``ceil(d / q) = 93`` batches, which
never triggers at this budget. Here the initial design is ``bo``'s 10 points and the
region halves after 3 failed batches (6 evaluations at q = 2), so it can collapse from
0.8 to below 0.5^5 and restart after about 30 evaluations without progress.
"""

from __future__ import annotations

from codesign.optim.bo import BOOptimizer
from codesign.optim.configs import TuRBOConfig
from codesign.optim.space import TrustRegion

__all__ = ["TuRBOConfig", "TuRBOOptimizer"]


class TuRBOOptimizer(BOOptimizer):
    """``bo`` on the raw parameters inside a TuRBO-1 trust region that restarts.

    Args:
        dim: Dimension of the design space.
        seed: Seed of every random choice.
        config: Settings.
    """

    name = "turbo"
    config_class = TuRBOConfig

    def __init__(self, dim: int, seed: int, config: TuRBOConfig | None = None) -> None:
        config = config or TuRBOConfig()
        region = TrustRegion.from_config(config)
        super().__init__(dim, seed, config, region=region, restart=True)
