"""Figures 5–8 of the reaching experiment (Sections 4.2, 5 and 5.1).

Every ``figureN(...)`` draws one figure with :func:`draw_figureN` and writes ``figN.png`` and
``figN.pdf`` under ``out_dir`` (see :func:`pi2cma.plots.style.save`), returning the two paths.
``history`` is the output contract of ``history.npz`` (a mapping such as the dict returned by
:func:`pi2cma.runner.run_sessions` or a loaded ``numpy.lib.npyio.NpzFile``):

* ``cost`` (S, U): total cost of the noise-free mean rollout (the learning curve);
* ``exploration`` (S, U, M): λ_m;
* ``goal`` (U, 2): the goal, m;
* ``mean`` (S, U, M, B): the policy parameters θ (Figure 7 only).

Index u is the distribution used at update u.  matplotlib is imported inside the functions.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..analysis.exploration import check_exploration, mean_std, peak_updates
from ..analysis.sensitivity import (
    PAPER_TARGET,
    SensitivityResult,
    SensitivityStudy,
    paper_sensitivity,
)
from ..core._validation import FloatArray, as_float_array, require_finite
from ..tasks.reaching import ReachingArm
from .style import COLORS, COLUMN_WIDTH, PAGE_WIDTH, joint_colors, new_figure, paper_style, save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "FIGURE7_UPDATES",
    "SCHEDULE_CHANGES",
    "draw_figure5",
    "draw_figure6",
    "draw_figure7",
    "draw_figure8",
    "figure5",
    "figure6",
    "figure7",
    "figure8",
    "plot_reaching",
]

SCHEDULE_CHANGES = (150, 200, 250)
"""Updates at which the paper's goal schedule changes piece (ALGORITHM.md §11)."""

SCHEDULE_LABELS = ("goal 1", "goal 2", "moving goal", "goal 1")
"""Names of the schedule's pieces, drawn above Figure 5."""

FIGURE7_UPDATES = (0, 10, 20, 30, 50, 100, 149)
"""Default updates of Figure 7: the start, the rise and peak of exploration (Section 5: λ₁, λ₂, λ₃
peak near 18, 26, 34; the goal is reached near 50), the decay, and the learned movement just
before the goal changes at 150."""

HistoryLike = Mapping[str, Any]


# --------------------------------------------------------------------------------------------
# history access


def _history_array(history: HistoryLike, key: str, ndim: int, meaning: str) -> FloatArray:
    """``history[key]`` as a finite float array with ``ndim`` axes, or a ValueError naming it."""
    if not isinstance(history, Mapping) and not hasattr(history, "files"):
        raise TypeError(f"history must be a mapping of arrays, got {type(history).__name__}")
    if key not in history:
        raise ValueError(f"history is missing key {key!r} (expected shape {meaning})")
    array = as_float_array(f"history[{key!r}]", history[key])
    if array.ndim != ndim or min(array.shape, default=0) < 1:
        raise ValueError(
            f"history[{key!r}] must have shape {meaning} with every axis >= 1, got {array.shape}"
        )
    require_finite(f"history[{key!r}]", array)
    return array


def _exploration(history: HistoryLike) -> FloatArray:
    array = _history_array(history, "exploration", 3, "(S, U, M)")
    return check_exploration(array, "history['exploration']")


def _check_covar_min(covar_min: float) -> float:
    if not np.isfinite(covar_min) or covar_min < 0:
        raise ValueError(f"covar_min must be a finite number >= 0 (λ_min), got {covar_min!r}")
    return float(covar_min)


def _check_updates_match(name: str, n_updates: int, expected: int) -> None:
    if n_updates != expected:
        raise ValueError(
            f"history[{name!r}] has {n_updates} updates but history['exploration'] has {expected}"
        )


def _mark_changes(ax: Axes, changes: Sequence[int], n_updates: int) -> None:
    for change in changes:
        if 0 < change < n_updates:
            ax.axvline(change, color=COLORS["event"], lw=0.6, ls=":", zorder=0)


# --------------------------------------------------------------------------------------------
# Figure 5


def draw_figure5(
    history: HistoryLike,
    covar_min: float = 0.1,
    changes: Sequence[int] = SCHEDULE_CHANGES,
) -> Figure:
    """Figure 5: the goal, the learning curve and Λ over all updates.

    Parameters
    ----------
    history
        Needs ``goal`` (U, 2), ``cost`` (S, U) and ``exploration`` (S, U, M).
    covar_min
        λ_min; the level M·λ_min is marked in the bottom panel.
    changes
        Updates at which the schedule changes, marked by dotted lines (those in 1..U−1).

    Returns
    -------
    matplotlib.figure.Figure
        Top: goal y (m); centre: cost μ ± σ over sessions (log axis); bottom: Λ μ ± σ.
    """
    lambda_min = _check_covar_min(covar_min)
    exploration = _exploration(history)
    n_sessions, n_updates, n_joints = exploration.shape
    cost = _history_array(history, "cost", 2, "(S, U)")
    goal = _history_array(history, "goal", 2, "(U, 2)")
    if cost.shape != (n_sessions, n_updates):
        raise ValueError(
            f"history['cost'] must have shape (S, U) = {(n_sessions, n_updates)} like "
            f"history['exploration'], got {cost.shape}"
        )
    _check_updates_match("goal", goal.shape[0], n_updates)
    if goal.shape[1] != 2:
        raise ValueError(f"history['goal'] must have shape (U, 2), got {goal.shape}")
    updates = np.arange(n_updates)
    cost_mean, cost_std = mean_std(cost, "history['cost']")
    total_mean, total_std = mean_std(exploration.sum(axis=-1), "Λ")
    band = f"μ ± σ ({n_sessions} session{'s' if n_sessions != 1 else ''})"
    marker = "o" if n_updates < 3 else None  # a line through one or two points is invisible

    with paper_style():
        figure = new_figure(1.45 * COLUMN_WIDTH, 4.6)
        top, centre, bottom = figure.subplots(
            3, 1, sharex=True, gridspec_kw={"height_ratios": [1.0, 1.7, 1.7]}
        )

        top.plot(updates, goal[:, 1], color=COLORS["goal"], lw=1.2, marker=marker)
        top.set_ylabel("goal y (m)")
        low, high = float(goal[:, 1].min()), float(goal[:, 1].max())
        pad = max(0.1 * (high - low), 0.03)
        top.set_ylim(low - pad, high + pad)
        edges = [0, *[c for c in changes if 0 < c < n_updates], n_updates]
        for j, (start, stop) in enumerate(itertools.pairwise(edges)):
            label = SCHEDULE_LABELS[j] if j < len(SCHEDULE_LABELS) else f"piece {j + 1}"
            top.text(
                0.5 * (start + stop),
                1.04,
                label,
                transform=top.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=6.5,
                color="#333333",
            )

        # Learning curve on a log axis: where μ − σ <= 0 the band runs off the bottom of the axes
        # (its lower edge is clipped far below the visible range, which starts at ½ min μ).
        positive = cost_mean[cost_mean > 0]
        bottom_limit = 0.5 * float(positive.min()) if positive.size else 1e-12
        floor = 1e-3 * bottom_limit
        centre.fill_between(
            updates,
            np.maximum(cost_mean - cost_std, floor),
            np.maximum(cost_mean + cost_std, floor),
            color=COLORS["band"],
            lw=0,
            alpha=0.8,
            label=band,
        )
        centre.plot(
            updates, np.maximum(cost_mean, floor), color=COLORS["main"], label="μ", marker=marker
        )
        centre.set_yscale("log")
        centre.set_ylim(bottom=bottom_limit)
        centre.set_ylabel("cost of the mean policy")
        centre.legend(loc="upper right", ncols=2)

        bottom.fill_between(
            updates,
            total_mean - total_std,
            total_mean + total_std,
            color=COLORS["band"],
            lw=0,
            alpha=0.8,
            label=band,
        )
        bottom.plot(updates, total_mean, color=COLORS["main"], label="μ", marker=marker)
        bottom.axhline(
            n_joints * lambda_min,
            color=COLORS["floor"],
            lw=0.8,
            ls="--",
            label=f"M·λ$_{{min}}$ = {n_joints * lambda_min:g}",
        )
        bottom.set_ylabel("Λ = Σ$_m$ λ$_m$")
        bottom.set_xlabel("update")
        headroom = 1.25 * max(float(np.max(total_mean + total_std)), n_joints * lambda_min)
        bottom.set_ylim(0, headroom)  # room for the legend above the curve
        bottom.legend(loc="upper right", ncols=3)

        for ax in (top, centre, bottom):
            _mark_changes(ax, changes, n_updates)
        bottom.set_xlim((0, n_updates - 1) if n_updates > 1 else (-0.5, 0.5))
        figure.align_ylabels([top, centre, bottom])
    return figure


def figure5(
    history: HistoryLike,
    out_dir: str | Path,
    covar_min: float = 0.1,
    changes: Sequence[int] = SCHEDULE_CHANGES,
) -> list[Path]:
    """Draw :func:`draw_figure5` and save ``fig5.png`` / ``fig5.pdf``; return the paths."""
    return save(draw_figure5(history, covar_min, changes), out_dir, "fig5")


# --------------------------------------------------------------------------------------------
# Figure 6


def draw_figure6(
    history: HistoryLike,
    covar_min: float = 0.1,
    n_first: int = 100,
    n_marked: int = 3,
) -> Figure:
    """Figure 6: λ_m per joint (session mean) over the first updates, and stacked λ_m − λ_min.

    Parameters
    ----------
    history
        Needs ``exploration`` (S, U, M).
    covar_min
        λ_min, subtracted in the bottom panel.
    n_first
        Number of updates shown (paper: 100); clipped to U.
    n_marked
        The peak update of the first ``n_marked`` joints is marked (paper: λ₁, λ₂, λ₃).  The
        markers are the Line2D with gid ``"peaks"`` in the top axes, at x = the peak updates of
        :func:`pi2cma.analysis.exploration.peak_updates`.
    """
    lambda_min = _check_covar_min(covar_min)
    exploration = _exploration(history)
    _, n_updates, n_joints = exploration.shape
    if isinstance(n_first, bool) or not isinstance(n_first, (int, np.integer)) or n_first < 1:
        raise ValueError(f"n_first must be an int >= 1, got {n_first!r}")
    if isinstance(n_marked, bool) or not isinstance(n_marked, (int, np.integer)) or n_marked < 0:
        raise ValueError(f"n_marked must be an int >= 0, got {n_marked!r}")
    shown = min(int(n_first), n_updates)
    n_marked = min(int(n_marked), n_joints)
    mean = exploration[:, :shown].mean(axis=0)  # (U', M)
    peaks = peak_updates(exploration, shown)
    updates = np.arange(shown)
    colors = joint_colors(n_joints)

    with paper_style():
        figure = new_figure(1.45 * COLUMN_WIDTH, 4.2)
        top, bottom = figure.subplots(2, 1, sharex=True)
        for m in range(n_joints):
            top.plot(updates, mean[:, m], color=colors[m], lw=1.0, label=f"{m + 1}")
        top.axhline(lambda_min, color=COLORS["floor"], lw=0.7, ls="--", label="λ$_{min}$")
        marked = np.arange(n_marked)
        if n_marked:
            top.plot(
                peaks[marked],
                mean[peaks[marked], marked],
                ls="none",
                marker="o",
                mfc="none",
                mec="black",
                mew=0.8,
                ms=5,
                gid="peaks",
                label="peak",
            )
        # Peak labels sit in a band above the curves (the y range gets 30 % headroom), on the
        # dotted line of their update, alternating between two rows so close peaks do not clash.
        for m in range(n_marked):
            peak = int(peaks[m])
            for ax in (top, bottom):
                ax.axvline(peak, color=colors[m], lw=0.7, ls=":", zorder=0)
            right_half = peak > 0.7 * (shown - 1)  # label left of the line, clear of the legend
            top.text(
                peak,
                0.97 - 0.1 * (m % 2),
                f"λ$_{{{m + 1}}}$ peak: {peak} "
                if right_half
                else f" λ$_{{{m + 1}}}$ peak: {peak}",
                transform=top.get_xaxis_transform(),
                ha="right" if right_half else "left",
                va="top",
                fontsize=6.5,
                color=colors[m],
            )
        top.set_ylabel("λ$_m$ (mean over sessions)")
        top.set_ylim(0, 1.3 * max(float(mean.max()), lambda_min))
        top.legend(
            title="joint m",
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            ncols=1,
            handlelength=1.2,
            borderaxespad=0.0,
            title_fontsize=6.5,
        )

        excess = np.clip(mean - lambda_min, 0.0, None)
        bottom.stackplot(updates, excess.T, colors=colors, lw=0)
        bottom.set_ylabel("Σ$_m$ (λ$_m$ − λ$_{min}$), stacked")
        bottom.set_xlabel("update")
        bottom.set_ylim(bottom=0)
        bottom.set_xlim(0, max(shown - 1, 1))
        figure.align_ylabels([top, bottom])
    return figure


def figure6(
    history: HistoryLike,
    out_dir: str | Path,
    covar_min: float = 0.1,
    n_first: int = 100,
    n_marked: int = 3,
) -> list[Path]:
    """Draw :func:`draw_figure6` and save ``fig6.png`` / ``fig6.pdf``; return the paths."""
    return save(draw_figure6(history, covar_min, n_first, n_marked), out_dir, "fig6")


# --------------------------------------------------------------------------------------------
# Figure 7


def _draw_arm(ax: Axes, points: FloatArray, colors: np.ndarray, lw: float = 1.8) -> None:
    """One posture, (M + 1, 2): links coloured per joint (the distal links are millimetres long,
    so joints are not drawn as dots, which would hide them); the base is a small square."""
    from matplotlib.collections import LineCollection

    segments = np.stack([points[:-1], points[1:]], axis=1)  # (M, 2, 2)
    ax.add_collection(
        LineCollection(list(segments), colors=colors, linewidths=lw, capstyle="round")
    )
    ax.plot(*points[0], ls="none", marker="s", ms=2.5, color="black")


def draw_figure7(
    history: HistoryLike,
    task: ReachingArm,
    updates: Sequence[int] = FIGURE7_UPDATES,
    session: int | None = 0,
    covar_min: float = 0.1,
) -> Figure:
    """Figure 7: the movement of the mean policy at several updates, λ_m as bars under each.

    Parameters
    ----------
    history
        Needs ``mean`` (S, U, M, B), ``exploration`` (S, U, M) and ``goal`` (U, 2).
    task
        The arm, to turn θ into postures.
    updates
        Updates to draw; those >= U are dropped (at least one must remain).
    session
        The session drawn (a policy that was actually run), or ``None`` for the session
        average of θ and of λ_m.
    covar_min
        λ_min, marked in the bar plots.

    Notes
    -----
    Each arm panel shows the stretched start posture and every 5th intermediate posture faintly,
    the path of the end effector, the final posture (links coloured per joint as in the bars)
    and the goal of that update (red cross).
    """
    if not isinstance(task, ReachingArm):
        raise TypeError(f"task must be a ReachingArm, got {type(task).__name__}")
    lambda_min = _check_covar_min(covar_min)
    exploration = _exploration(history)
    n_sessions, n_updates, n_joints = exploration.shape
    means = _history_array(history, "mean", 4, "(S, U, M, B)")
    goal = _history_array(history, "goal", 2, "(U, 2)")
    if means.shape[:3] != exploration.shape:
        raise ValueError(
            f"history['mean'] must have shape (S, U, M, B) with (S, U, M) = {exploration.shape}, "
            f"got {means.shape}"
        )
    if means.shape[3] != task.n_params or n_joints != task.n_dims:
        raise ValueError(
            f"history['mean'] has (M, B) = {means.shape[2:]} but task has "
            f"(M, B) = {(task.n_dims, task.n_params)}"
        )
    _check_updates_match("goal", goal.shape[0], n_updates)
    chosen = sorted({int(u) for u in updates if 0 <= int(u) < n_updates})
    if not chosen:
        raise ValueError(
            f"updates must contain at least one update in [0, U) = [0, {n_updates}), "
            f"got {tuple(updates)}"
        )
    if session is None:
        params = means[:, chosen].mean(axis=0)  # (n, M, B)
        lambdas = exploration[:, chosen].mean(axis=0)  # (n, M)
        who = f"mean over {n_sessions} sessions"
    else:
        if not 0 <= session < n_sessions:
            raise ValueError(f"session must be in [0, S) = [0, {n_sessions}), got {session!r}")
        params = means[session, chosen]
        lambdas = exploration[session, chosen]
        who = f"session {session}"
    postures = task.arm_postures(params)  # (n, N + 1, M + 1, 2)
    colors = joint_colors(n_joints)
    goals = goal[chosen]
    points = np.concatenate([postures.reshape(-1, 2), goals])
    x_low, y_low = points.min(axis=0) - 0.06
    x_high, y_high = points.max(axis=0) + 0.06
    aspect = (y_high - y_low) / (x_high - x_low)
    n_steps = postures.shape[1] - 1
    faint = list(range(0, n_steps, 5))
    joints = np.arange(1, n_joints + 1)
    # λ spans orders of magnitude (λ_min to tens): a log axis keeps the floor-level bars visible.
    log_bars = lambda_min > 0
    bar_low = 0.6 * lambda_min if log_bars else 0.0
    bar_high = (1.6 if log_bars else 1.08) * max(float(lambdas.max()), lambda_min, 1e-12)

    with paper_style():
        from matplotlib.lines import Line2D
        from matplotlib.ticker import FormatStrFormatter, LogLocator, MaxNLocator, NullFormatter

        # Plain-number labels on the log axis: 1-2-5 steps within about a decade, else decades.
        subs = (1.0, 2.0, 5.0) if bar_high / max(bar_low, 1e-300) < 15 else (1.0,)

        n = len(chosen)
        column = min(max(1.0, 2.4 / n), (PAGE_WIDTH - 0.5) / n)
        width = column * n + 0.5
        figure = new_figure(width, column * aspect + 0.8 * column + 1.05)
        grid = figure.add_gridspec(2, n, height_ratios=[aspect, 0.8])
        arm_axes: list[Axes] = []
        bar_axes: list[Axes] = []
        for j, u in enumerate(chosen):
            first = arm_axes[0] if arm_axes else None
            ax = figure.add_subplot(grid[0, j], sharex=first, sharey=first)
            movement = postures[j]
            for i in faint:
                ax.plot(movement[i, :, 0], movement[i, :, 1], color="#bbbbbb", lw=0.4)
            ax.plot(movement[:, -1, 0], movement[:, -1, 1], color="#555555", lw=0.6, ls="--")
            _draw_arm(ax, movement[-1], colors)
            ax.plot(*goals[j], ls="none", marker="x", ms=4.5, mew=1.1, color=COLORS["goal"])
            ax.set_title(f"update {u}", pad=2)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlim(x_low, x_high)
            ax.set_ylim(y_low, y_high)
            ax.xaxis.set_major_locator(MaxNLocator(3))
            ax.yaxis.set_major_locator(MaxNLocator(3))
            ax.tick_params(labelsize=6)
            ax.set_xlabel("x (m)", labelpad=1)
            if j == 0:
                ax.set_ylabel("y (m)")
            else:
                ax.tick_params(labelleft=False)
            arm_axes.append(ax)

            bars = figure.add_subplot(grid[1, j], sharey=bar_axes[0] if bar_axes else None)
            if log_bars:
                bars.set_yscale("log")
                bars.yaxis.set_major_locator(LogLocator(subs=subs))
                bars.yaxis.set_major_formatter(FormatStrFormatter("%g"))
                bars.yaxis.set_minor_formatter(NullFormatter())
            bars.set_ylim(bar_low, bar_high)
            bars.bar(joints, lambdas[j], color=colors, width=0.8)
            bars.axhline(lambda_min, color=COLORS["floor"], lw=0.6, ls="--")
            bars.set_xticks([1, n_joints] if n_joints > 1 else [1])
            bars.set_xlim(0.3, n_joints + 0.7)
            bars.tick_params(labelsize=6)
            bars.set_xlabel("joint m", labelpad=1)
            if j == 0:
                bars.set_ylabel("λ$_m$")
            else:
                bars.tick_params(labelleft=False, which="both")
            bar_axes.append(bars)
        handles = [
            Line2D([], [], color=colors[0], lw=1.6, label=f"final posture ({who})"),
            Line2D([], [], color="#bbbbbb", lw=0.8, label="every 5th time step"),
            Line2D([], [], color="#555555", lw=0.6, ls="--", label="end-effector path"),
            Line2D([], [], color=COLORS["goal"], ls="none", marker="x", mew=1.1, label="goal"),
            Line2D([], [], color=COLORS["floor"], lw=0.6, ls="--", label="λ$_{min}$"),
        ]
        n_columns = max(1, min(len(handles), int(width / 1.45)))  # ~1.45 in per legend entry
        figure.legend(handles=handles, loc="outside upper center", ncols=n_columns)
    return figure


def figure7(
    history: HistoryLike,
    task: ReachingArm,
    out_dir: str | Path,
    updates: Sequence[int] = FIGURE7_UPDATES,
    session: int | None = 0,
    covar_min: float = 0.1,
) -> list[Path]:
    """Draw :func:`draw_figure7` and save ``fig7.png`` / ``fig7.pdf``; return the paths."""
    return save(draw_figure7(history, task, updates, session, covar_min), out_dir, "fig7")


# --------------------------------------------------------------------------------------------
# Figure 8


def _as_study(sensitivity: SensitivityStudy | SensitivityResult) -> SensitivityStudy:
    if isinstance(sensitivity, SensitivityStudy):
        return sensitivity
    if isinstance(sensitivity, SensitivityResult):
        return SensitivityStudy.from_result(sensitivity)
    raise TypeError(
        "study must be a SensitivityStudy (see paper_sensitivity) or a SensitivityResult, "
        f"got {type(sensitivity).__name__}"
    )


def draw_figure8(study: SensitivityStudy | SensitivityResult) -> Figure:
    """Figure 8: the perturbed postures with the targets, and the per-joint distance change.

    Parameters
    ----------
    study
        :func:`pi2cma.analysis.sensitivity.paper_sensitivity`: the paper's target and a grid;
        or one :class:`SensitivityResult`, split by :meth:`SensitivityStudy.from_result` (the
        first row equal to (0, 0.5) is the paper's target, the other rows the grid).

    Notes
    -----
    Left: the stretched arm (black) and the M postures with one joint at δ (coloured by the
    perturbed joint), the grid targets (grey dots) and the paper's target (black star).  Right:
    |d_perturbed − d_default| per perturbed joint for the paper's target, and μ ± σ over the grid.
    """
    study = _as_study(study)
    paper, grid = study.paper, study.grid
    n_joints = paper.n_joints
    colors = joint_colors(n_joints)
    joints = np.arange(1, n_joints + 1)
    grid_mean, grid_std = mean_std(grid.difference, "grid difference")
    degrees = np.degrees(paper.perturbation)
    target = paper.targets[0]
    name = "paper target" if np.allclose(target, PAPER_TARGET, atol=1e-12) else "reference target"

    with paper_style():
        figure = new_figure(PAGE_WIDTH, 2.75)
        left, zoom, right = figure.subplots(1, 3, gridspec_kw={"width_ratios": [1.0, 0.55, 1.05]})
        for ax in (left, zoom):
            for m in range(n_joints):
                posture = paper.perturbed_postures[m]
                ax.plot(
                    posture[:, 0],
                    posture[:, 1],
                    color=colors[m],
                    lw=1.0,
                    zorder=2,
                    label="joint m at δ (blue: m = 1 … red: M)" if m == 0 else "_",
                )
            ax.plot(
                paper.default_posture[:, 0],
                paper.default_posture[:, 1],
                color="black",
                lw=1.4,
                label="stretched arm",
                zorder=3,
            )
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
        left.scatter(
            grid.targets[:, 0],
            grid.targets[:, 1],
            s=3,
            color="#9a9a9a",
            lw=0,
            label=f"grid targets ({grid.n_targets})",
            zorder=1,
        )
        left.plot(
            paper.targets[:, 0],
            paper.targets[:, 1],
            ls="none",
            marker="*",
            ms=8,
            color=COLORS["goal"],
            label=name,
            zorder=4,
        )
        left.set_ylabel("y (m)")
        left.set_title(f"one joint at δ = {degrees:.0f}°", pad=3)
        left.set_xlim(-1.05, 1.08)
        left.set_ylim(-1.05, 1.05)
        left.legend(
            loc="upper center",
            bbox_to_anchor=(0.5, -0.2),
            ncols=2,
            fontsize=6,
            handlelength=1.5,
            columnspacing=1.0,
        )

        # Zoom on the hand: the distal perturbations barely move it.
        tip = paper.default_posture[-1]
        hands = paper.perturbed_postures[:, -1]
        half = 0.6 * float(np.max(np.abs(hands[-4:] - tip))) + 1e-3
        zoom.set_xlim(tip[0] - 2 * half, tip[0] + 0.4 * half)
        zoom.set_ylim(tip[1] - 0.6 * half, tip[1] + 1.8 * half)
        zoom.xaxis.set_major_locator(_max_ticks(2))
        zoom.yaxis.set_major_locator(_max_ticks(3))
        zoom.set_title(f"hand, joints {max(n_joints - 3, 1)}–{n_joints}", pad=3)
        left.indicate_inset_zoom(zoom, edgecolor="#777777", lw=0.6)

        right.errorbar(
            joints,
            grid_mean,
            yerr=grid_std,
            color=COLORS["main"],
            marker="s",
            ms=3,
            capsize=2,
            lw=1.0,
            elinewidth=0.7,
            label=f"grid: μ ± σ over {grid.n_targets} targets",
        )
        right.plot(
            joints,
            paper.difference[0],
            color=COLORS["goal"],
            marker="o",
            ms=3.5,
            lw=1.0,
            label=f"{name} ({target[0]:g}, {target[1]:g})",
        )
        right.set_xticks(joints)
        right.set_xlabel("perturbed joint m")
        right.set_ylabel("|d$_{bent}$ − d$_{stretched}$| (m)")
        right.set_ylim(bottom=0)
        right.set_title("distance change per joint", pad=3)
        right.legend(loc="upper right")
    return figure


def _max_ticks(n: int) -> Any:
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(n)


def figure8(study: SensitivityStudy | SensitivityResult, out_dir: str | Path) -> list[Path]:
    """Draw :func:`draw_figure8` and save ``fig8.png`` / ``fig8.pdf``; return the paths."""
    return save(draw_figure8(study), out_dir, "fig8")


# --------------------------------------------------------------------------------------------


def plot_reaching(
    history: HistoryLike,
    task: ReachingArm,
    out_dir: str | Path,
    sensitivity: SensitivityStudy | SensitivityResult | None = None,
    covar_min: float = 0.1,
) -> list[Path]:
    """Figures 5–8 under ``out_dir``; ``sensitivity`` defaults to ``paper_sensitivity(task)``
    (a plain :class:`SensitivityResult` is read as in :func:`draw_figure8`).

    Returns
    -------
    list of pathlib.Path
        fig5.png, fig5.pdf, …, fig8.png, fig8.pdf.
    """
    study = paper_sensitivity(task) if sensitivity is None else sensitivity
    return [
        *figure5(history, out_dir, covar_min),
        *figure6(history, out_dir, covar_min),
        *figure7(history, task, out_dir, covar_min=covar_min),
        *figure8(study, out_dir),
    ]
