"""Figures of ``pi2cma compare``: learning and exploration curves of every algorithm.

``learning_curves``: cost of the noise-free mean (μ ± σ over sessions) against the number of
rollouts used for learning, log y.  ``exploration``: Λ = Σ_m λ_m (μ ± σ) against rollouts,
log y.  On a log axis the lower edge μ − σ of a band may be ≤ 0 (σ > μ when a few sessions
lag far behind); it is clipped at μ / 10 so that the axis stays readable, and curves with
non-positive values switch the axis to ``symlog``.  matplotlib is imported inside the
functions (through :mod:`.style`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core._validation import FloatArray
from .style import COLUMN_WIDTH, new_figure, paper_style, save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["ALGORITHM_COLORS", "draw_curves", "plot_compare"]

#: One colour per algorithm of :data:`pi2cma.experiments.compare.ALGORITHMS`.
ALGORITHM_COLORS: dict[str, str] = {
    "pi2": "#7f7f7f",
    "pi2-decay": "#bcbd22",
    "pi2cma": "#1f4e79",
    "pi2cma-paths": "#17becf",
    "pibb": "#d62728",
    "cem": "#9467bd",
    "cmaes": "#ff7f0e",
}


def _band(ax: Axes, x: FloatArray, values: FloatArray, color: str, label: str) -> None:
    """μ ± σ over the sessions of ``values`` (S, U)."""
    mean = values.mean(axis=0)
    std = values.std(axis=0)
    ax.plot(x, mean, color=color, label=label)
    low = np.where(mean > 0, np.maximum(mean - std, 0.1 * mean), mean - std)
    ax.fill_between(x, low, mean + std, color=color, alpha=0.15, linewidth=0)


def draw_curves(
    x: FloatArray, curves: Mapping[str, FloatArray], ylabel: str, title: str
) -> Figure:
    """One axis of μ ± σ bands: ``x`` (U,) rollouts, ``curves`` name → (S, U)."""
    figure = new_figure(COLUMN_WIDTH * 1.6, 2.6)
    ax = figure.add_subplot()
    for name, values in curves.items():
        _band(ax, x, np.asarray(values, dtype=float), ALGORITHM_COLORS.get(name, "k"), name)
    everything = np.concatenate([np.asarray(v, dtype=float).ravel() for v in curves.values()])
    if np.all(everything > 0):
        ax.set_yscale("log")
    else:
        nonzero = np.abs(everything[everything != 0])
        ax.set_yscale("symlog", linthresh=max(1e-3, float(np.min(nonzero, initial=1.0))))
    ax.set_xlabel("rollouts")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
    return figure


def plot_compare(result: Any, out_dir: str | Path) -> list[Path]:
    """Write ``learning_curves`` and ``exploration`` (PNG + PDF) of a
    :class:`~pi2cma.experiments.compare.CompareResult` under ``out_dir``."""
    x = np.asarray(result.rollouts, dtype=float)
    caption = f"{result.setup.name}: μ ± σ over {result.sessions} sessions"
    paths: list[Path] = []
    with paper_style():
        costs = {name: r.cost for name, r in result.results.items()}
        figure = draw_curves(x, costs, "cost of the mean policy", caption)
        paths += save(figure, out_dir, "learning_curves")
        explorations = {name: r.exploration for name, r in result.results.items()}
        figure = draw_curves(x, explorations, "exploration Λ = Σ_m λ_m", caption)
        paths += save(figure, out_dir, "exploration")
    return paths
