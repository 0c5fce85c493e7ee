"""Every preset, driven by ask/tell as a black-box optimiser, improves on sphere and ellipsoid.

5-D problems as a plain n-vector (mean (1, n)), 5 sessions batched in one optimizer (mean
(S, 1, n)), 100 updates from x0 = 1.  The PI² family has no step-size control, so it is run as
the paper runs it — with an eigenvalue floor λ_min (covar_min) on the covariance; CEM also with
the usual smoothing (learning_rate 0.5; de Boer et al. 2005).  CMA-ES needs neither.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import pi2cma

N_DIMS, N_SESSIONS, N_UPDATES = 5, 5, 100


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=-1)


def ellipsoid(x: np.ndarray) -> np.ndarray:
    """Condition number 1e3."""
    return np.sum(10.0 ** (3.0 * np.arange(N_DIMS) / (N_DIMS - 1)) * x**2, axis=-1)


def _pi2cma(mean: np.ndarray) -> Any:
    return pi2cma.PI2CMA(mean, 0.5, n_samples=10, projection="none", covar_min=1e-4, rng=0)


def _pibb(mean: np.ndarray) -> Any:
    return pi2cma.PIBB(mean, 0.5, n_samples=10, covar_min=1e-4, rng=0)


def _cem(mean: np.ndarray) -> Any:
    return pi2cma.CEM(mean, 0.5, n_samples=20, covar_min=1e-4, learning_rate=0.5, rng=0)


def _cmaes(mean: np.ndarray) -> Any:
    return pi2cma.CMAES(mean, 0.5, n_samples=10, rng=0)


PRESETS: dict[str, tuple[Callable[[np.ndarray], Any], bool, float]] = {
    # name: (factory, per-time-step costs?, required improvement factor of f(mean))
    "pi2cma": (_pi2cma, True, 1e-2),
    "pibb": (_pibb, False, 1e-2),
    "cem": (_cem, False, 1e-2),
    "cmaes": (_cmaes, False, 1e-6),
}


@pytest.mark.parametrize("function", [sphere, ellipsoid], ids=["sphere", "ellipsoid"])
@pytest.mark.parametrize("preset", list(PRESETS))
def test_preset_improves(preset: str, function: Callable[[np.ndarray], np.ndarray]) -> None:
    factory, per_step, factor = PRESETS[preset]
    opt = factory(np.ones((N_SESSIONS, 1, N_DIMS)))
    initial = function(opt.mean[:, 0])
    for _ in range(N_UPDATES):
        samples = opt.ask()  # (S, K, 1, n)
        costs = function(samples[:, :, 0, :])  # (S, K)
        if per_step:
            # "episodic-ish" PI²-CMA: the black-box cost is the terminal cost of 4 time steps
            costs = np.concatenate([np.zeros((*costs.shape, 3)), costs[..., None]], axis=-1)
        opt.tell(samples, costs)
    final = function(opt.mean[:, 0])
    assert np.all(final < factor * initial), f"{preset}: f(mean) {final} from {initial}"
    # sessions are independent: they did not all end at the same point
    assert np.ptp(opt.mean[:, 0, 0]) > 0
