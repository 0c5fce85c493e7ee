"""Figure 3 (T-ball): learning curve and exploration, ball and bat trajectories, swing frames.

The paper labels updates from 1; history index u is the paper's update u + 1 (see
:mod:`pi2cma.analysis.tball_claims`).  matplotlib and MuJoCo are imported lazily.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .style import COLORS, PAGE_WIDTH, new_figure, paper_style, save

#: Paper update numbers (1-based) of the ball trajectories and of the bat trajectories.
BALL_UPDATES = (1, 20, 21, 40)
BAT_UPDATES = (1, 20, 27, 40)
_REQUIRED = ("cost", "exploration", "mean", "ball_height")


def _index(paper_update: int, n_updates: int) -> int:
    return min(max(paper_update - 1, 0), n_updates - 1)


def _check(history: dict[str, np.ndarray]) -> None:
    for key in _REQUIRED:
        if key not in history:
            raise ValueError(f"history is missing {key!r}; a T-ball history needs {_REQUIRED}")


def draw_figure3(history: dict[str, np.ndarray], task: Any, session: int = 0) -> Any:
    """Figure 3: top ball paths, centre cost and λ̄ (μ ± σ, log λ), bottom bat-tip paths."""
    _check(history)
    cost = history["cost"]
    exploration = history["exploration"].mean(axis=-1)  # λ̄ per session, (S, U)
    n_sessions, n_updates = cost.shape
    updates = np.arange(1, n_updates + 1)
    target = getattr(task, "target_y", (-1.5, -1.0))
    with paper_style():
        figure = new_figure(PAGE_WIDTH, 6.0)
        grid = figure.add_gridspec(3, 4, height_ratios=[1.0, 1.2, 1.0])

        # centre: learning curve and exploration
        ax_cost = figure.add_subplot(grid[1, :2])
        ax_explore = figure.add_subplot(grid[1, 2:])
        for ax, values, label, log in (
            (ax_cost, cost, "cost of the evaluation trial", False),
            (ax_explore, exploration, "exploration λ̄ = Λ / M", True),
        ):
            if log:  # on a log axis: geometric mean, band × / ÷ the geometric std
                logs = np.log(values)
                centre = np.exp(logs.mean(axis=0))
                spread = np.exp(logs.std(axis=0))
                low, high, name = centre / spread, centre * spread, "geometric μ × / ÷ σ"
            else:
                centre, spread = values.mean(axis=0), values.std(axis=0)
                low, high, name = centre - spread, centre + spread, "μ ± σ"
            ax.fill_between(
                updates,
                low,
                high,
                color=COLORS["band"],
                lw=0,
                label=f"{name} ({n_sessions} sessions)",
            )
            ax.plot(updates, centre, color=COLORS["main"], label="geometric mean" if log else "μ")
            if n_updates > 20:
                ax.axvline(20.5, color=COLORS["event"], ls=":", lw=0.8)
            ax.set_xlabel("update")
            ax.set_ylabel(label)
            ax.set_xlim(1, max(n_updates, 2))
            if log:
                ax.set_yscale("log")
        ax_cost.set_ylim(bottom=0)
        if n_updates > 20:
            ax_cost.text(
                20.8,
                ax_cost.get_ylim()[1] * 0.92,
                "ball 5 cm lower →",
                fontsize=6.5,
                color=COLORS["event"],
                va="top",
            )
        ax_explore.legend(loc="lower left")

        # top: ball trajectories of the mean policy, side view (y, z)
        mean = history["mean"][session]
        heights = history["ball_height"]
        paths: list[dict[str, np.ndarray]] = []
        for column, update in enumerate(BALL_UPDATES):
            index = _index(update, n_updates)
            traj = task.trajectories(mean[index][None], float(heights[index]))
            paths.append(traj)
            ax = figure.add_subplot(grid[0, column])
            ball = traj["ball"][0]
            ax.axvspan(target[0], target[1], ymax=0.06, color="#2ca02c", alpha=0.35, lw=0)
            ax.plot(ball[:, 1], ball[:, 2], color=COLORS["main"])
            ax.plot(traj["landing"][0, 1], 0.0, "o", color=COLORS["main"], ms=2.5)
            ax.axhline(0.0, color=COLORS["floor"], lw=0.6)
            ax.set_xlim(0.5, -3.8)
            ax.set_ylim(-0.05, 1.6)
            ax.set_title(f"ball, update {index + 1}")
            ax.set_xlabel("y (m)")
            if column == 0:
                ax.set_ylabel("height z (m)")

        # bottom: bat-tip trajectories of the exploration trials, top view (y, x)
        samples = history.get("samples")
        for column, update in enumerate(BAT_UPDATES):
            index = _index(update, n_updates)
            ax = figure.add_subplot(grid[2, column])
            if samples is not None:
                traj = task.trajectories(samples[session, index], float(heights[index]))
                for tip in traj["bat_tip"]:
                    ax.plot(tip[:, 1], tip[:, 0], color=COLORS["main"], lw=0.5, alpha=0.6)
            ax.set_title(f"bat tip, update {index + 1}")
            ax.set_xlabel("y (m)")
            ax.set_xlim(1.2, -1.6)
            ax.set_ylim(-0.2, 1.6)
            if column == 0:
                ax.set_ylabel("x (m)")
        figure.align_ylabels()
    return figure


def figure3(history: dict[str, np.ndarray], task: Any, out_dir: str | Path) -> list[Path]:
    """Draw and save ``fig3.png`` and ``fig3.pdf``."""
    return save(draw_figure3(history, task), out_dir, "fig3")


def swing_frames(
    history: dict[str, np.ndarray],
    task: Any,
    out_dir: str | Path,
    paper_update: int = 20,
    session: int = 0,
    n_frames: int = 8,
    gif: bool = True,
) -> list[Path]:
    """Frames of the mean policy's swing after ``paper_update`` updates: a filmstrip
    ``swing_frames.png`` (MuJoCo's offscreen renderer, or a matplotlib drawing without GL) and,
    with ``gif``, an animated ``swing.gif``."""
    from ..tasks.tball_render import render_swing, save_gif

    _check(history)
    n_updates = history["cost"].shape[1]
    index = _index(paper_update, n_updates)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        swing = render_swing(
            task,
            history["mean"][session, index],
            float(history["ball_height"][index]),
            n_frames=n_frames,
            width=480,
            height=360,
        )
    for warning in caught:
        warnings.warn(str(warning.message), RuntimeWarning, stacklevel=2)
    folder = Path(out_dir)
    with paper_style():
        columns = (n_frames + 1) // 2
        figure = new_figure(PAGE_WIDTH, 2 * 0.75 * PAGE_WIDTH / columns + 0.5)
        for i, (frame, time) in enumerate(zip(swing.frames, swing.times, strict=True)):
            ax = figure.add_subplot(2, columns, i + 1)
            ax.imshow(frame)
            ax.set_axis_off()
            ax.set_title(f"t = {time:.2f} s", fontsize=6.5)
        figure.suptitle(
            f"swing of the mean policy after update {index + 1} ({swing.backend})", fontsize=7.5
        )
    written = save(figure, folder, "swing_frames")
    if gif:
        path = folder / "swing.gif"
        save_gif(swing, str(path))
        written.append(path)
    return written


def plot_tball(history: dict[str, np.ndarray], task: Any, out_dir: str | Path) -> list[Path]:
    """All T-ball figures: Figure 3 and the swing frames (+ GIF)."""
    return [*figure3(history, task, out_dir), *swing_frames(history, task, out_dir)]
