"""pi2cma — policy improvement with adaptive exploration.

Notation (used in every docstring): K samples (rollouts) per update, N time steps, M policy
dimensions (one Gaussian each), B parameters per dimension, S independent learning sessions.
θ_μ (M, B) is the mean, Σ_m (B, B) the covariance of dimension m, λ_m its largest eigenvalue
(the exploration magnitude) and Λ = Σ_m λ_m.
"""

from .core import (
    CEM,
    CMAES,
    PI2,
    PI2CMA,
    PIBB,
    Optimizer,
    PathState,
    UpdateConfig,
    UpdateInfo,
    bound_covar,
    costs_to_probabilities,
    exploration_magnitude,
    update,
)

__version__ = "0.1.0"

__all__ = [
    "CEM",
    "CMAES",
    "PI2",
    "PI2CMA",
    "PIBB",
    "Optimizer",
    "PathState",
    "UpdateConfig",
    "UpdateInfo",
    "__version__",
    "bound_covar",
    "costs_to_probabilities",
    "exploration_magnitude",
    "update",
]
