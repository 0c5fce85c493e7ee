"""Minimum-jerk trajectories (Flash & Hogan 1985), the T-ball initialisation (Appendix A).

A minimum-jerk movement from ``start`` to ``goal`` in ``duration`` seconds follows the quintic
s(u) = 10u³ − 15u⁴ + 6u⁵, u = t / duration, which has zero velocity and acceleration at both
ends.  Before t = 0 the trajectory rests at ``start``, after ``duration`` at ``goal``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core._validation import FloatArray, as_float_array, require_finite, require_positive


def minimum_jerk(
    start: Any, goal: Any, duration: float, times: Any
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions, velocities and accelerations of a minimum-jerk movement.

    Parameters
    ----------
    start, goal
        (M,) start and end pose (any unit, e.g. rad).
    duration
        Movement duration in s (> 0).
    times
        (T,) time points in s.

    Returns
    -------
    y, yd, ydd
        (T, M) position, velocity (unit/s) and acceleration (unit/s²).
    """
    start_a = np.atleast_1d(as_float_array("start", start))
    goal_a = np.atleast_1d(as_float_array("goal", goal))
    times_a = as_float_array("times", times)
    if start_a.ndim != 1 or goal_a.shape != start_a.shape:
        raise ValueError(
            f"start and goal must both have shape (M,), got {start_a.shape} and {goal_a.shape}"
        )
    if times_a.ndim != 1:
        raise ValueError(f"times must have shape (T,), got {times_a.shape}")
    require_positive("duration", float(duration))
    for name, array in (("start", start_a), ("goal", goal_a), ("times", times_a)):
        require_finite(name, array)
    u = np.clip(times_a / duration, 0.0, 1.0)[:, None]  # (T, 1)
    inside = ((times_a >= 0.0) & (times_a <= duration))[:, None]
    span = (goal_a - start_a)[None, :]  # (1, M)
    y = start_a + span * (10 * u**3 - 15 * u**4 + 6 * u**5)
    yd = np.where(inside, span * (30 * u**2 - 60 * u**3 + 30 * u**4) / duration, 0.0)
    ydd = np.where(inside, span * (60 * u - 180 * u**2 + 120 * u**3) / duration**2, 0.0)
    return y, yd, ydd
