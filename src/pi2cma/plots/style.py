"""A small shared publication style for the figures (matplotlib imported lazily).

Figures are built as :class:`matplotlib.figure.Figure` objects with an Agg canvas — never through
pyplot's global state — so drawing works headless and does not touch the user's backend.
Draw inside ``with paper_style():`` so that the rc settings below apply to every artist.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "COLORS",
    "DPI",
    "RC",
    "joint_colors",
    "new_figure",
    "paper_style",
    "save",
]

DPI = 300
"""Resolution of the PNG files (dots per inch)."""

COLUMN_WIDTH = 3.4
"""Width of one column of a two-column paper, in inches."""

PAGE_WIDTH = 7.0
"""Width of a full page (both columns), in inches."""

RC: dict[str, Any] = {
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 6.5,
    "legend.frameon": False,
    "lines.linewidth": 1.2,
    "lines.markersize": 4.0,
    "axes.linewidth": 0.6,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.minor.width": 0.4,
    "ytick.minor.width": 0.4,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": False,
    "figure.dpi": 100,
    "savefig.dpi": DPI,
    "pdf.fonttype": 42,  # embed TrueType, editable text in the PDF
    "ps.fonttype": 42,
}
"""rc settings of the paper style."""

COLORS: dict[str, str] = {
    "main": "#1f4e79",  # learning curve, Λ
    "band": "#9ecae1",  # μ ± σ bands
    "goal": "#000000",  # goals / targets (markers: × in Fig 7, ★ in Fig 8)
    "floor": "#555555",  # the λ_min level
    "event": "#999999",  # schedule changes
    "arm": "#222222",
}
"""Named colours shared by every figure."""


def joint_colors(n_joints: int) -> np.ndarray:
    """One RGBA colour per joint, proximal (blue) → distal (orange-red): (M, 4).

    An ordered map (turbo, from 0.05 to 0.9: its darkest and reddest ends are left out) so the
    colour encodes the position of the joint along the arm while neighbouring joints — the
    proximal ones matter most in Figures 6–7 — stay distinguishable.  The goal is drawn in
    black, never in a joint colour.
    """
    if n_joints < 1:
        raise ValueError(f"n_joints must be >= 1, got {n_joints!r}")
    import matplotlib

    cmap = matplotlib.colormaps["turbo"]
    return np.asarray(cmap(np.linspace(0.05, 0.9, n_joints)))


@contextmanager
def paper_style() -> Iterator[None]:
    """Context in which figures are drawn with :data:`RC` (restores the previous rc after)."""
    import matplotlib

    rc: Any = RC  # matplotlib types rc keys as a Literal union
    with matplotlib.rc_context(rc):
        yield


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure of ``width`` × ``height`` inches on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def save(figure: Figure, out_dir: str | Path, name: str) -> list[Path]:
    """Write ``name.png`` (:data:`DPI` dpi) and ``name.pdf`` under ``out_dir``.

    Parameters
    ----------
    figure
        The figure to save.
    out_dir
        Directory, created if missing.
    name
        File stem, e.g. ``"fig5"``.

    Returns
    -------
    list of pathlib.Path
        The PNG and the PDF path, in that order.
    """
    if not name or Path(name).name != name:
        raise ValueError(f"name must be a plain file stem without directories, got {name!r}")
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / f"{name}.png", directory / f"{name}.pdf"]
    with paper_style():
        figure.savefig(paths[0], dpi=DPI)
        figure.savefig(paths[1])
    return paths
