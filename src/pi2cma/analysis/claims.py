"""The claims of Sections 4.2 and 5, each checked against a measured number.

Every claim is a :class:`Claim` — what the paper says, the paper's number, what we measured, and
whether it holds under the stated criterion.  Claims whose update window lies beyond the run
(e.g. a 30-update smoke test) are reported with ``passed = None`` ("not measured").
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..core._validation import FloatArray
from ..tasks.reaching import ReachingArm, end_effector

#: Exploration counts as "at its minimum" when Λ ≤ this factor × M·λ_min.
MINIMUM_TOLERANCE = 1.25


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and its measurement."""

    name: str
    statement: str
    paper: Any
    measured: Any
    criterion: str
    passed: bool | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _window(values: FloatArray, start: int, stop: int) -> FloatArray | None:
    """values[start:stop] along the last axis, or None if the run is shorter than ``stop``."""
    if values.shape[-1] < stop:
        return None
    return values[..., start:stop]


def goal_distances(history: dict[str, np.ndarray], task: ReachingArm) -> FloatArray:
    """‖x_N − g‖ of every session's evaluation (mean) rollout at every update: (S, U) in m."""
    final_angles = history["mean"] @ task.policy.final_position_gain  # (S, U, M)
    return np.linalg.norm(end_effector(final_angles, task.lengths) - history["goal"], axis=-1)


def _round(value: float, digits: int = 4) -> float:
    return float(np.round(value, digits))


def _minimal_claim(
    name: str, statement: str, total: FloatArray, window: tuple[int, int], floor: float
) -> Claim:
    """ "Exploration is at its minimum": mean Λ over ``window`` ≤ MINIMUM_TOLERANCE · M·λ_min."""
    values = _window(total, *window)
    level = None if values is None else _round(values.mean())
    return Claim(
        name,
        statement,
        floor,
        level,
        f"mean Λ over updates {window[0]}–{window[1] - 1} ≤ {MINIMUM_TOLERANCE}·M·λ_min",
        None if level is None else level <= MINIMUM_TOLERANCE * floor,
    )


def reaching_claims(
    history: dict[str, np.ndarray],
    task: ReachingArm,
    covar_min: float,
    sensitivity_decreasing: bool | None = None,
) -> list[Claim]:
    """Check Sections 4.2 and 5 on a reaching history (see the module docstring)."""
    exploration = history["exploration"]  # (S, U, M)
    n_updates = exploration.shape[1]
    n_dims = exploration.shape[2]
    total = exploration.sum(axis=-1).mean(axis=0)  # Λ, mean over sessions, (U,)
    per_joint = exploration.mean(axis=0)  # (U, M)
    floor = n_dims * covar_min
    claims: list[Claim] = []

    first = total[: min(100, n_updates)]
    peak = int(np.argmax(first))
    claims.append(
        Claim(
            "exploration_peak",
            "In the first 30 updates exploration goes up; between 30 and 100 it decreases (4.2)",
            {"peak_update": 30},
            {"peak_update": peak, "peak_Lambda": _round(first[peak])},
            "Λ (mean over sessions) peaks within updates 20–40 at more than 2·M·λ_min",
            (20 <= peak <= 40 and first[peak] > 2 * floor) if n_updates >= 100 else None,
        )
    )
    claims.append(
        _minimal_claim(
            "exploration_minimal_100_149",
            "After 100 updates exploration approximately reaches its minimum M·λ_min = 1 (4.2)",
            total,
            (100, 150),
            floor,
        )
    )
    before, after = _window(total, 100, 150), _window(total, 150, 180)
    rise = None if before is None or after is None else _round(after.max() / before.mean())
    claims.append(
        Claim(
            "readapts_after_switch",
            "When the goal changes abruptly at update 150, exploration goes up again (4.2)",
            "rises",
            None if rise is None else {"max_Lambda_150_179_over_100_149": rise},
            "max Λ over 150–179 ≥ 2 × mean Λ over 100–149",
            None if rise is None else rise >= 2.0,
        )
    )
    claims.append(
        _minimal_claim(
            "relearned_by_180",
            "At update 180 the task has again been learned, and exploration is minimal (4.2)",
            total,
            (180, 200),
            floor,
        )
    )
    window = _window(total, 200, 250)
    level = None if window is None else _round(window.mean())
    claims.append(
        Claim(
            "exploration_on_while_goal_moves",
            "Whilst the goal is moving (200–250), exploration is constantly on (4.2)",
            "above minimum",
            level,
            "mean Λ over updates 200–249 ≥ 1.5·M·λ_min",
            None if level is None else level >= 1.5 * floor,
        )
    )
    claims.append(
        _minimal_claim(
            "decays_after_250",
            "When the goal remains still again at update 250, exploration decreases again (4.2)",
            total,
            (280, 300),
            floor,
        )
    )
    n_first = min(100, n_updates)
    peaks = [int(np.argmax(per_joint[:n_first, m])) for m in range(min(3, n_dims))]
    paper_peaks = (18, 26, 34)
    ordered = all(a < b for a, b in itertools.pairwise(peaks)) and all(
        abs(peak - expected) <= 8 for peak, expected in zip(peaks, paper_peaks, strict=False)
    )
    claims.append(
        Claim(
            "proximodistal_order",
            "λ1, λ2, λ3 peak at updates 18, 26, 34: joints are freed proximal to distal (5)",
            list(paper_peaks),
            peaks,
            "peak updates of the session-mean λ1 < λ2 < λ3 (first 100 updates), each within ±8"
            " updates of the paper's",
            ordered if n_updates >= 100 else None,
        )
    )
    share = _round(per_joint[peaks[0], 0] / per_joint[peaks[0]].sum())
    claims.append(
        Claim(
            "lambda1_share_at_peak",
            "After 18 updates λ1 peaks and accounts for more than 50% of Λ (5, B)",
            0.5,
            share,
            "λ1 / Λ at λ1's peak > 0.5",
            share > 0.5 if n_updates >= 100 else None,
        )
    )
    distances = goal_distances(history, task)  # (S, U)
    mean_distance = distances.mean(axis=0)
    reached = np.flatnonzero(mean_distance[: min(150, n_updates)] < 0.01)
    first_reached = int(reached[0]) if reached.size else None
    per_session = [
        int(np.flatnonzero(d[: min(150, n_updates)] < 0.01)[0])
        if np.any(d[: min(150, n_updates)] < 0.01)
        else None
        for d in distances
    ]
    claims.append(
        Claim(
            "goal_reached",
            "At update 50 the goal is reached (5, E)",
            50,
            {"mean_distance_below_1cm": first_reached, "per_session": per_session},
            "mean end-effector distance of the mean policy < 1 cm first at update ≤ 65",
            (first_reached is not None and first_reached <= 65) if n_updates >= 100 else None,
        )
    )
    window = _window(np.moveaxis(per_joint, 0, -1), 140, 150)  # (M, 10)
    excess = None if window is None else _round((window - covar_min).sum(axis=0).mean())
    claims.append(
        Claim(
            "exploration_ceases_by_150",
            "At update 150 all exploration beyond λ_min has decayed in all joints (5, F)",
            0.0,
            excess,
            "mean Σ_m (λ_m − λ_min) over updates 140–149 ≤ 0.25·M·λ_min",
            None if excess is None else excess <= (MINIMUM_TOLERANCE - 1) * floor,
        )
    )
    if sensitivity_decreasing is not None:
        claims.append(
            Claim(
                "sensitivity_order",
                "Perturbing proximal joints changes the distance to the target more (5.1)",
                "decreasing proximal → distal",
                sensitivity_decreasing,
                "mean |distance difference| decreases with the joint index, on the paper's target"
                " and averaged over a grid of 80 reachable targets",
                sensitivity_decreasing,
            )
        )
    return claims


def summarize(claims: list[Claim]) -> dict[str, Any]:
    """JSON-ready summary: every claim plus counts of passed / failed / not measured."""
    return {
        "claims": [c.to_dict() for c in claims],
        "passed": sum(c.passed is True for c in claims),
        "failed": sum(c.passed is False for c in claims),
        "not_measured": sum(c.passed is None for c in claims),
    }
