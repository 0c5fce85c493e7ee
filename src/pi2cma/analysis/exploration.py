"""Exploration statistics over learning sessions (Sections 4.2 and 5, Figures 5–6).

``exploration`` is the history array of λ_m, the largest eigenvalue of dimension m's covariance:
shape (S, U, M) = (sessions, updates, joints), index u = the distribution used at update u.
Λ = Σ_m λ_m is the total exploration magnitude.  The "peak" of a joint is taken on the
session-mean curve, as the paper reads it off Figure 6 ("averaged over 10 learning sessions").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core._validation import FloatArray, as_float_array, require_finite

__all__ = [
    "check_exploration",
    "mean_std",
    "peak_updates",
    "share_at_peak",
    "total_exploration",
]


def check_exploration(exploration: Any, name: str = "exploration") -> FloatArray:
    """Return ``exploration`` as a finite float array of shape (S, U, M), or raise ValueError.

    Parameters
    ----------
    exploration
        λ_m per session, update and joint, (S, U, M).
    name
        The argument's name in error messages.
    """
    array = as_float_array(name, exploration)
    if array.ndim != 3 or min(array.shape) < 1:
        raise ValueError(
            f"{name} must have shape (S, U, M) with every axis >= 1, got {array.shape}"
        )
    require_finite(name, array)
    return array


def _check_n_first(n_first: int, n_updates: int) -> int:
    if isinstance(n_first, bool) or not isinstance(n_first, (int, np.integer)):
        raise TypeError(f"n_first must be an int, got {type(n_first).__name__}")
    if not 1 <= n_first <= n_updates:
        raise ValueError(
            f"n_first must be in [1, U] = [1, {n_updates}] (the updates to search), got {n_first}"
        )
    return int(n_first)


def total_exploration(exploration: Any) -> FloatArray:
    """Λ = Σ_m λ_m for every session and update.

    Parameters
    ----------
    exploration
        λ_m, (S, U, M).

    Returns
    -------
    numpy.ndarray
        Λ, (S, U), in the units of the covariance (rad²/s⁴ per parameter² for the arm).
    """
    return check_exploration(exploration).sum(axis=-1)


def mean_std(values: Any, name: str = "values") -> tuple[FloatArray, FloatArray]:
    """μ and σ over sessions (axis 0), as plotted in Figure 5 ("μ ± σ over 10 sessions").

    σ is the population standard deviation (ddof = 0), so one session gives σ = 0.

    Parameters
    ----------
    values
        (S, ...) with S >= 1, e.g. the learning curve ``cost`` (S, U) or Λ (S, U).
    name
        The argument's name in error messages.

    Returns
    -------
    tuple of numpy.ndarray
        μ and σ, each of shape (...).
    """
    array = as_float_array(name, values)
    if array.ndim < 1 or array.shape[0] < 1:
        raise ValueError(f"{name} must have shape (S, ...) with S >= 1, got {array.shape}")
    require_finite(name, array)
    return array.mean(axis=0), array.std(axis=0)


def peak_updates(exploration: Any, n_first: int = 100) -> np.ndarray:
    """The update at which each joint's session-mean λ_m peaks within updates 0..n_first−1.

    The paper (Section 5): λ₁ peaks after 18 updates, λ₂ at 26, λ₃ at 34.  Ties go to the
    earliest update.

    Parameters
    ----------
    exploration
        λ_m, (S, U, M).
    n_first
        Search updates u < n_first (paper: 100); 1 <= n_first <= U.

    Returns
    -------
    numpy.ndarray
        (M,) int update numbers, joint 1 (proximal) first.
    """
    array = check_exploration(exploration)
    n = _check_n_first(n_first, array.shape[1])
    return np.argmax(array[:, :n].mean(axis=0), axis=0).astype(np.int64)


def share_at_peak(exploration: Any, n_first: int = 100, baseline: float = 0.0) -> FloatArray:
    """Each joint's share of the total exploration at its own peak (session means).

    share_m = (λ̄_m(u_m) − b) / Σ_j (λ̄_j(u_m) − b), with λ̄ the session mean, u_m the peak
    update of :func:`peak_updates` and b = ``baseline``.  The paper's claim "λ₁ peaks and
    accounts for more than 50 % of the total exploration Λ" is ``share_at_peak(e)[0]`` with
    b = 0 (Λ as defined in Section 4.2); b = λ_min gives the share of the exploration above
    the floor, as stacked in the bottom of Figure 6.

    Parameters
    ----------
    exploration
        λ_m, (S, U, M).
    n_first
        Search updates u < n_first; 1 <= n_first <= U.
    baseline
        b, subtracted from every λ_m (>= 0, e.g. λ_min = 0.1).

    Returns
    -------
    numpy.ndarray
        (M,) shares in [0, 1] (NaN where Σ_j (λ̄_j − b) = 0, i.e. nothing above the baseline).
    """
    array = check_exploration(exploration)
    if not np.isfinite(baseline) or baseline < 0:
        raise ValueError(f"baseline must be a finite number >= 0, got {baseline!r}")
    peaks = peak_updates(array, n_first)
    mean = array.mean(axis=0) - baseline  # (U, M)
    joints = np.arange(array.shape[2])
    at_peak = mean[peaks]  # (M, M): row m = all joints at joint m's peak
    total = at_peak.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, at_peak[joints, joints] / total, np.nan)
    return np.asarray(share, dtype=np.float64)
