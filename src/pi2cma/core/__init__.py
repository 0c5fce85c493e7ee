"""The optimizer core: numpy only."""

from .cmaes import CMAES
from .config import UpdateConfig
from .covariance import bound_covar, bound_covar_eigh, exploration_magnitude
from .optimizer import CEM, PI2, PI2CMA, PIBB, Optimizer
from .paths import PathState
from .update import UpdateInfo, update
from .weighting import costs_to_probabilities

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
    "bound_covar",
    "bound_covar_eigh",
    "costs_to_probabilities",
    "exploration_magnitude",
    "update",
]
