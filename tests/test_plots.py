"""Figures 5–8 and the exploration statistics behind them (pi2cma.analysis.exploration)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.patches import Rectangle

from pi2cma import PI2CMA, Optimizer
from pi2cma.analysis.exploration import mean_std, peak_updates, share_at_peak, total_exploration
from pi2cma.analysis.sensitivity import (
    PAPER_TARGET,
    paper_sensitivity,
    reachable_targets,
    sensitivity,
)
from pi2cma.core._validation import FloatArray
from pi2cma.plots.reaching import (
    draw_figure5,
    draw_figure6,
    draw_figure7,
    draw_figure8,
    figure5,
    plot_reaching,
)
from pi2cma.plots.style import joint_colors, new_figure, save
from pi2cma.runner import run_sessions
from pi2cma.tasks.reaching import ReachingArm
from pi2cma.tasks.schedules import paper_reaching_schedule

TASK = ReachingArm()
PLANTED_PEAKS = (5, 9, 14)
PLANTED_HEIGHTS = (3.0, 2.0, 1.0)


def synthetic_history(n_sessions: int = 2, n_updates: int = 30) -> dict[str, np.ndarray]:
    """λ_m = 0.1 plus Gaussian bumps for joints 1–3.  With two sessions, session 0 peaks one
    update before and session 1 one update after PLANTED_PEAKS, so only the session *mean* peaks
    exactly at PLANTED_PEAKS."""
    rng = np.random.default_rng(1)
    updates = np.arange(n_updates)
    exploration = np.full((n_sessions, n_updates, 10), 0.1)
    shifts = 2.0 * np.arange(n_sessions) - (n_sessions - 1)  # (-1, +1) for S = 2
    for m, (peak, height) in enumerate(zip(PLANTED_PEAKS, PLANTED_HEIGHTS, strict=True)):
        centres = peak + shifts[:, None]
        exploration[:, :, m] += height * np.exp(-0.5 * ((updates - centres) / 2.0) ** 2)
    cost = 1e4 * np.exp(-updates / 5.0)[None, :] * (1.0 + 0.5 * np.arange(n_sessions))[:, None]
    mean = rng.normal(0.0, 20.0, (n_sessions, n_updates, 10, 3))
    return {
        "cost": cost,
        "exploration": exploration,
        "goal": paper_reaching_schedule().values(n_updates),
        "mean": mean,
        "rollout_costs": np.repeat(cost[:, :, None], 10, axis=2),
    }


def assert_image(path: Path, min_height: int, min_width: int) -> None:
    from matplotlib.image import imread

    assert path.stat().st_size > 5_000
    pixels = imread(path)
    assert pixels.shape[0] >= min_height and pixels.shape[1] >= min_width
    assert pixels.std() > 0.01  # not a blank canvas


def assert_pdf(path: Path) -> None:
    assert path.stat().st_size > 2_000
    assert path.read_bytes()[:5] == b"%PDF-"


# ------------------------------------------------------------------ analysis.exploration


def test_peak_updates_find_the_planted_peaks() -> None:
    exploration = synthetic_history()["exploration"]
    peaks = peak_updates(exploration, n_first=30)
    assert tuple(peaks[:3]) == PLANTED_PEAKS
    # Each session alone peaks elsewhere: the peak is that of the session-mean curve.
    assert tuple(peak_updates(exploration[:1], n_first=30)[:3]) == tuple(
        p - 1 for p in PLANTED_PEAKS
    )
    assert peaks.dtype.kind == "i" and peaks.shape == (10,)
    # Only the first n_first updates are searched: the peak of joint 3 (14) is then cut off.
    assert peak_updates(exploration, n_first=12)[2] == 11


def test_share_at_peak_by_hand() -> None:
    exploration = synthetic_history()["exploration"]
    mean = exploration.mean(axis=0)
    u = PLANTED_PEAKS[0]
    share = share_at_peak(exploration, n_first=30)
    assert share[0] == pytest.approx(mean[u, 0] / mean[u].sum(), rel=1e-12)
    above = share_at_peak(exploration, n_first=30, baseline=0.1)
    assert above[0] == pytest.approx((mean[u, 0] - 0.1) / (mean[u] - 0.1).sum(), rel=1e-12)
    assert above[0] > share[0]
    # Joint 10 never rises above the floor: its share of the excess is undefined.
    flat = np.full((1, 5, 2), 0.1)
    assert np.all(np.isnan(share_at_peak(flat, 5, baseline=0.1)))


def test_total_and_mean_std() -> None:
    exploration = synthetic_history()["exploration"]
    total = total_exploration(exploration)
    assert total.shape == (2, 30)
    assert np.allclose(total, exploration.sum(axis=2))
    mu, sigma = mean_std(np.array([[1.0, 2.0], [3.0, 6.0]]))
    assert np.allclose(mu, [2.0, 4.0]) and np.allclose(sigma, [1.0, 2.0])  # ddof = 0


def test_exploration_input_errors() -> None:
    with pytest.raises(ValueError, match="exploration"):
        peak_updates(np.zeros((3, 10)))
    with pytest.raises(ValueError, match="n_first"):
        peak_updates(np.ones((1, 5, 2)), n_first=6)
    with pytest.raises(ValueError, match="exploration"):
        total_exploration(np.full((1, 2, 3), np.nan))
    with pytest.raises(ValueError, match="baseline"):
        share_at_peak(np.ones((1, 5, 2)), 5, baseline=-1.0)


# ------------------------------------------------------------------ figures


def test_figure6_marks_the_planted_peaks() -> None:
    history = synthetic_history()
    figure = draw_figure6(history, covar_min=0.1, n_first=100)  # clipped to U = 30
    top = figure.axes[0]
    markers = [line for line in top.get_lines() if line.get_gid() == "peaks"]
    assert len(markers) == 1
    assert tuple(np.asarray(markers[0].get_xdata())) == PLANTED_PEAKS
    mean = history["exploration"].mean(axis=0)
    assert np.allclose(markers[0].get_ydata(), [mean[u, m] for m, u in enumerate(PLANTED_PEAKS)])
    labels = [text.get_text() for text in top.texts]
    assert any("peak: 14" in label for label in labels)
    # Bottom: the stacked λ_m − λ_min of the session mean; its top edge is Σ (λ_m − λ_min).
    stacks = figure.axes[1].collections
    assert len(stacks) == 10
    top_edge = np.asarray(stacks[-1].get_paths()[0].vertices)[:, 1].max()
    assert top_edge == pytest.approx((mean - 0.1).sum(axis=1).max(), rel=1e-9)


def test_figure5_draws_the_history() -> None:
    history = synthetic_history()
    figure = draw_figure5(history, covar_min=0.1)
    top, centre, bottom = figure.axes
    assert np.allclose(top.get_lines()[0].get_ydata(), history["goal"][:, 1])
    assert centre.get_yscale() == "log"
    assert np.allclose(centre.get_lines()[0].get_ydata(), history["cost"].mean(axis=0))
    lam = history["exploration"].sum(axis=2).mean(axis=0)
    assert np.allclose(bottom.get_lines()[0].get_ydata(), lam)
    floor = [line for line in bottom.get_lines() if "min" in str(line.get_label())]
    assert len(floor) == 1 and np.allclose(floor[0].get_ydata(), 1.0)  # M · λ_min = 10 · 0.1
    assert top.get_ylabel() == "goal y (m)"


def test_figure7_draws_the_movement_and_bars_of_the_session() -> None:
    history = synthetic_history()
    figure = draw_figure7(history, TASK, updates=(0, 5, 29, 400), session=1)
    arms, bars = figure.axes[0::2], figure.axes[1::2]
    assert [ax.get_title() for ax in arms] == ["update 0", "update 5", "update 29"]
    postures = TASK.arm_postures(history["mean"][1, 29])  # (N + 1, M + 1, 2)
    collection = arms[2].collections[0]
    assert isinstance(collection, LineCollection)
    links = collection.get_segments()
    assert len(links) == 10
    assert np.allclose(links[-1][1], postures[-1, -1])  # the hand of the final posture
    heights = [patch.get_height() for patch in bars[1].patches if isinstance(patch, Rectangle)]
    assert np.allclose(heights, history["exploration"][1, 5])
    mean_figure = draw_figure7(history, TASK, updates=(5,), session=None)
    heights = [
        patch.get_height() for patch in mean_figure.axes[1].patches if isinstance(patch, Rectangle)
    ]
    assert np.allclose(heights, history["exploration"][:, 5].mean(axis=0))


def test_figure8_draws_the_study() -> None:
    study = paper_sensitivity(n_radii=2, n_angles=4)
    figure = draw_figure8(study)
    right = figure.axes[2]
    lines = right.get_lines()
    assert any(np.allclose(line.get_ydata(), study.paper.difference[0]) for line in lines)
    grid_mean = study.grid.difference.mean(axis=0)
    assert any(np.allclose(line.get_ydata(), grid_mean) for line in lines)


def test_figure8_reads_one_stacked_result() -> None:
    task_grid = reachable_targets(TASK, 2, 4)
    stacked = sensitivity(TASK, np.vstack([[PAPER_TARGET], task_grid]))
    right = draw_figure8(stacked).axes[2]
    lines = right.get_lines()
    assert any(np.allclose(line.get_ydata(), stacked.difference[0]) for line in lines)
    grid_mean = stacked.difference[1:].mean(axis=0)
    assert any(np.allclose(line.get_ydata(), grid_mean) for line in lines)


def test_plot_reaching_writes_all_figures(tmp_path: Path) -> None:
    def make(mean: FloatArray, seeds: Sequence[np.random.SeedSequence]) -> Optimizer:
        return PI2CMA(
            mean, 0.1, basis=TASK.basis, n_samples=10, eliteness=10, covar_min=0.1,
            evolution_paths=True, rng=seeds,
        )  # fmt: skip

    history = run_sessions(TASK, make, paper_reaching_schedule(), 2, 30, seed=0)
    paths = plot_reaching(history, TASK, tmp_path / "figs")
    names = [path.name for path in paths]
    assert names == [f"fig{n}.{ext}" for n in (5, 6, 7, 8) for ext in ("png", "pdf")]
    for path in paths:
        if path.suffix == ".png":
            assert_image(path, 500, 900)
        else:
            assert_pdf(path)


def test_figure5_with_one_update(tmp_path: Path) -> None:
    history = synthetic_history(n_sessions=1, n_updates=1)
    png, pdf = figure5(history, tmp_path)
    assert_image(png, 900, 900)
    assert_pdf(pdf)


def test_history_errors() -> None:
    history = synthetic_history()
    missing = {key: value for key, value in history.items() if key != "exploration"}
    with pytest.raises(ValueError, match="exploration"):
        draw_figure5(missing)
    with pytest.raises(ValueError, match="cost"):
        draw_figure5({**history, "cost": history["cost"][:, :10]})
    with pytest.raises(ValueError, match="goal"):
        draw_figure5({**history, "goal": history["goal"][:5]})
    with pytest.raises(ValueError, match="covar_min"):
        draw_figure6(history, covar_min=-0.1)
    with pytest.raises(ValueError, match="n_first"):
        draw_figure6(history, n_first=0)
    with pytest.raises(ValueError, match="updates"):
        draw_figure7(history, TASK, updates=(30, 31))
    with pytest.raises(ValueError, match="session"):
        draw_figure7(history, TASK, session=2)
    with pytest.raises(ValueError, match="mean"):
        draw_figure7({**history, "mean": history["mean"][..., :2]}, TASK)
    with pytest.raises(TypeError, match="study"):
        draw_figure8(history)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="history"):
        draw_figure6([1, 2, 3])  # type: ignore[arg-type]


def test_style(tmp_path: Path) -> None:
    colors = joint_colors(10)
    assert colors.shape == (10, 4)
    assert len({tuple(np.round(c, 3)) for c in colors}) == 10
    with pytest.raises(ValueError, match="n_joints"):
        joint_colors(0)
    figure = new_figure(2.0, 1.0)
    figure.add_subplot().plot([0, 1], [0, 1])
    png, pdf = save(figure, tmp_path / "new", "tiny")
    assert png == tmp_path / "new" / "tiny.png" and pdf.suffix == ".pdf"
    assert_image(png, 290, 590)  # 2 × 1 in at 300 dpi
    with pytest.raises(ValueError, match="name"):
        save(figure, tmp_path, "sub/tiny")


def test_importing_the_plots_does_not_import_matplotlib() -> None:
    code = "import sys, pi2cma, pi2cma.plots.reaching; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
