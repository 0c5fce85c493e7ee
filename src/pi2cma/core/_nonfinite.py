"""``nonfinite="worst"``: non-finite costs (a crashed or diverged rollout) become the worst cost.

For per-time-step costs (..., K, N) each NaN/±inf entry r_k,i is replaced by the largest finite
r_l,i of the same update and time step i (over the K rollouts); for episodic costs (..., K) by
the largest finite cost of the update.  A rollout that failed everywhere therefore has, at every
step, a cost-to-go at least as large as every other rollout's: it gets the smallest probability.
If every rollout of an update is non-finite at some step there is no "worst" to use and a
``ValueError`` is raised.  Each replacement is reported with a ``RuntimeWarning``.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np

from ._validation import FloatArray

NonFinite = Literal["raise", "worst"]
NONFINITE: tuple[str, ...] = ("raise", "worst")


def replace_nonfinite(costs: FloatArray, sample_axis: int) -> FloatArray:
    """Copy of ``costs`` with non-finite entries set to the worst finite cost along
    ``sample_axis`` (the K axis); returns ``costs`` itself when all are finite."""
    finite = np.isfinite(costs)
    if finite.all():
        return costs
    if not finite.any(axis=sample_axis).all():
        raise ValueError(
            "costs must hold at least one finite value per update and time step with "
            "nonfinite='worst'; all K costs are NaN or inf for some update/time step"
        )
    worst = np.where(finite, costs, -np.inf).max(axis=sample_axis, keepdims=True)
    replaced = np.where(finite, costs, worst)
    n_bad = int(finite.size - np.count_nonzero(finite))
    warnings.warn(
        f"{n_bad} non-finite cost value(s) (NaN or inf) replaced by the worst finite cost of "
        "their update and time step (nonfinite='worst')",
        RuntimeWarning,
        stacklevel=3,
    )
    return replaced
