"""The claims of Section 4.1 (T-ball, Figure 3), each checked against a measured number.

Update numbers: the paper's Figure 3 counts updates from 1; history index u is the
distribution used at update u + 1 of the paper (index 0 = the initial policy, index 19 = the
paper's update 20, the last with the ball at its normal height, index 20 = the paper's 21).
"""

from __future__ import annotations

import numpy as np

from ..core._validation import FloatArray
from .claims import Claim

#: The paper lowers the ball after update 20: index 20 is the first lowered one.
LOWERED_AT = 20


def in_target(landing: FloatArray, target_y: tuple[float, float]) -> np.ndarray:
    """Whether landings (..., 2) lie in the strip target_y[0] ≤ y ≤ target_y[1]."""
    return (landing[..., 1] >= target_y[0]) & (landing[..., 1] <= target_y[1])


def tball_claims(
    history: dict[str, np.ndarray], target_y: tuple[float, float] = (-1.5, -1.0)
) -> list[Claim]:
    """Check Section 4.1 on a T-ball history with keys ``cost`` (S, U), ``exploration``
    (S, U, M) and ``eval_landing`` (S, U, 2)."""
    cost = history["cost"]
    exploration = history["exploration"].mean(axis=-1)  # λ̄ = Λ / M per session, (S, U)
    landing = history["eval_landing"]
    n_updates = cost.shape[1]
    hits = in_target(landing, target_y)  # (S, U)
    claims: list[Claim] = []

    first = [int(np.flatnonzero(h)[0]) if h.any() else None for h in hits[:, :LOWERED_AT]]
    known = [f for f in first if f is not None]
    median_first = float(np.median(known)) if len(known) == len(first) else None
    claims.append(
        Claim(
            "first_landing_in_target",
            "The ball lands in the target area for the first time after only 5 updates (4.1)",
            5,
            {"per_session": first, "median": median_first},
            "median over sessions of the first index whose mean-policy ball lands in the target"
            " ≤ 7",
            None if n_updates < LOWERED_AT else (median_first is not None and median_first <= 7),
        )
    )
    enough = n_updates >= LOWERED_AT
    last = LOWERED_AT - 1
    if enough:
        landed = float(hits[:, last].mean())
        reduction = float(np.median(exploration[:, last] / exploration[:, 0]))
        peak_before = float(np.median(exploration[:, : last + 1].max(axis=1)))
    claims.append(
        Claim(
            "learned_by_20",
            "After 20 updates the ball lands in the target and exploration has been dramatically"
            " reduced (4.1, C–F)",
            {"in_target": 1.0, "exploration_vs_initial": "much lower"},
            None
            if not enough
            else {
                "fraction_in_target": round(landed, 3),
                "median_lambda_20_over_initial": round(reduction, 4),
                "median_peak_lambda_1_20": round(peak_before, 3),
            },
            "all sessions' mean policies land in the target at the paper's update 20 and the "
            "median λ̄ there is at least an order of magnitude below its initial value",
            None if not enough else (landed == 1.0 and reduction <= 0.1),
        )
    )
    enough = n_updates > LOWERED_AT
    if enough:
        jump = float(np.median(cost[:, LOWERED_AT] / cost[:, last]))
        missed = float(1.0 - hits[:, LOWERED_AT].mean())
    claims.append(
        Claim(
            "cost_jumps_when_lowered",
            "With the ball 5 cm lower it no longer lands in the target, so costs go up (4.1, G–H)",
            "jump",
            None
            if not enough
            else {
                "median_cost_ratio_21_over_20": round(jump, 3),
                "fraction_out_of_target": round(missed, 3),
            },
            "median cost at the paper's update 21 ≥ 2 × at update 20",
            None if not enough else jump >= 2.0,
        )
    )
    window_end = min(n_updates, LOWERED_AT + 15)
    enough = n_updates >= LOWERED_AT + 10
    if enough:
        after = exploration[:, LOWERED_AT:window_end]
        mean_after = after.mean(axis=0)
        peak_index = LOWERED_AT + int(np.argmax(mean_after))
        rise = float(np.median(after.max(axis=1) / exploration[:, last]))
    claims.append(
        Claim(
            "exploration_rises_and_peaks",
            "After the ball is lowered exploration increases again and peaks after 27 updates "
            "(4.1, I–J)",
            {"peak_update": 27},
            None
            if not enough
            else {"peak_update": peak_index + 1, "median_rise_over_update_20": round(rise, 3)},
            "session-mean λ̄ peaks within the paper's updates 22–32 and the median rise over the"
            " value at update 20 is ≥ 2",
            None if not enough else (22 <= peak_index + 1 <= 32 and rise >= 2.0),
        )
    )
    enough = n_updates >= 40
    if enough:
        final = n_updates - 1
        cost_ratio = float(np.median(cost[:, final] / cost[:, last]))
        decay = float(np.median(exploration[:, final] / exploration[:, LOWERED_AT:].max(axis=1)))
        landed_final = float(hits[:, final].mean())
    claims.append(
        Claim(
            "low_again_by_40",
            "After 40 updates the costs and exploration are both very low (4.1, K)",
            "low",
            None
            if not enough
            else {
                "median_cost_40_over_cost_20": round(cost_ratio, 3),
                "median_lambda_40_over_peak_after_lowering": round(decay, 4),
                "fraction_in_target": round(landed_final, 3),
            },
            "median cost at the last update ≤ 1.5 × at update 20, λ̄ ≤ 0.1 × its peak after the"
            " lowering, and all sessions land in the target",
            None if not enough else (cost_ratio <= 1.5 and decay <= 0.1 and landed_final == 1.0),
        )
    )
    return claims
