"""Frames of a T-ball swing: MuJoCo's offscreen renderer, or a matplotlib drawing without GL.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported; this module sets
``MUJOCO_GL=egl`` unless the variable is already set (EGL renders headless, without a GPU, with
the ``libegl1`` library that desktop and CI images usually have).  ``MUJOCO_GL=osmesa`` needs
Debian's ``libosmesa6``.  When no GL context can be created, :func:`render_swing` warns and
draws the arm, bat, ball, tee and target area with matplotlib instead (needs nothing else).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .tball import JOINT_NAMES, TBall, _simulator

os.environ.setdefault("MUJOCO_GL", "egl")

Backend = Literal["auto", "mujoco", "matplotlib"]
Image = NDArray[np.uint8]

__all__ = ["Swing", "render_swing", "save_gif"]


@dataclass(frozen=True)
class Swing:
    """Rendered frames (F, H, W, 3) uint8, their times (F,) s, and the backend that drew them."""

    frames: Image
    times: NDArray[np.float64]
    backend: str


def _simulate_states(task: TBall, weights: NDArray[np.float64], context: float,
                     times: NDArray[np.float64]) -> list[dict[str, NDArray[np.float64]]]:
    """Step one rollout and keep qpos and body/site positions at ``times`` (s)."""
    import mujoco

    simulator = _simulator(task.config)
    model = simulator.model(context)
    data = mujoco.MjData(model)
    state = simulator._states[float(context)]
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    frame_steps = np.round(times / simulator.dt).astype(int)
    last = int(frame_steps.max())
    y, yd, _ = simulator.dmp.trajectory(weights, 0, last + 1)
    snapshots = []
    for n in range(last + 1):
        if n in frame_steps:
            snapshots.append({
                "qpos": data.qpos.copy(),
                "xpos": data.xpos.copy(),
                "site_xpos": data.site_xpos.copy(),
            })
        data.ctrl[:7] = y[n]
        data.ctrl[7:] = yd[n]
        mujoco.mj_step(model, data)
    counts = {int(s): int((frame_steps == s).sum()) for s in np.unique(frame_steps)}
    expanded = []
    for snapshot, step in zip(snapshots, sorted(counts), strict=True):
        expanded.extend([snapshot] * counts[step])
    return expanded


def _render_mujoco(task: TBall, weights: NDArray[np.float64], context: float,
                   times: NDArray[np.float64], width: int, height: int, camera: str) -> Image:
    import mujoco

    simulator = _simulator(task.config)
    model = simulator.model(context)
    data = mujoco.MjData(model)
    snapshots = _simulate_states(task, weights, context, times)
    frames = []
    with mujoco.Renderer(model, height, width) as renderer:
        for snapshot in snapshots:
            data.qpos[:] = snapshot["qpos"]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    return np.stack(frames)


def _render_matplotlib(task: TBall, weights: NDArray[np.float64], context: float,
                       times: NDArray[np.float64], width: int, height: int) -> Image:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    simulator = _simulator(task.config)
    model = simulator.model(context)
    bodies = [model.body(name).id for name in ("upper_arm", "forearm", "hand")]
    tip = model.site("bat_tip").id
    ball = model.body("ball").id
    tee = model.body("tee").id
    radius = simulator.ball_radius
    snapshots = _simulate_states(task, weights, context, times)
    frames = []
    dpi = 100
    for snapshot, t in zip(snapshots, times, strict=True):
        fig, axes = plt.subplots(1, 2, figsize=(width / dpi, height / dpi), dpi=dpi)
        xpos = snapshot["xpos"]
        arm = np.vstack([xpos[bodies], snapshot["site_xpos"][tip]])
        for ax, (i, j, label) in zip(axes, ((1, 2, "side (y, z)"), (0, 1, "top (x, y)")),
                                     strict=True):
            if label.startswith("top"):
                ax.axhspan(-1.5, -1.0, color="tab:red", alpha=0.25, label="target")
                ax.set_xlim(-0.5, 2.0)
                ax.set_ylim(-3.5, 0.5)
            else:
                ax.axvspan(-1.5, -1.0, ymax=0.05, color="tab:red", alpha=0.5)
                ax.set_xlim(-3.5, 0.5)
                ax.set_ylim(0.0, 1.6)
                top = model.body_pos[tee][2] + model.geom("tee_cup").pos[2]
                ax.plot([xpos[tee][1]] * 2, [0.0, top], color="0.2", lw=2)
            ax.plot(arm[:3, i], arm[:3, j], "-o", color="0.5", lw=4, ms=4)
            ax.plot(arm[2:, i], arm[2:, j], "-", color="saddlebrown", lw=3)
            ax.add_patch(plt.Circle((xpos[ball][i], xpos[ball][j]), radius, color="gold"))
            ax.set_aspect("equal")
            ax.set_title(f"{label}  t = {t:.2f} s", fontsize=8)
            ax.tick_params(labelsize=6)
        fig.tight_layout()
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())  # type: ignore[attr-defined]
        plt.close(fig)
    return np.stack(frames)


def render_swing(
    task: TBall,
    weights: Any,
    context: float = 0.0,
    *,
    n_frames: int = 12,
    duration: float | None = None,
    width: int = 640,
    height: int = 480,
    camera: str = "side",
    backend: Backend = "auto",
) -> Swing:
    """Frames of one swing of ``weights`` (7, 3) with ball-height offset ``context`` (m).

    Parameters
    ----------
    task
        The T-ball task (its model and DMP).
    weights
        (7, 3) DMP weights, e.g. the mean after some update.
    context
        Ball-height offset in m.
    n_frames
        Frames, equally spaced over [0, duration].
    duration
        Time span in s (default: τ + 0.5 s, long enough to see the ball fly).
    width, height
        Frame size in pixels.
    camera
        A camera of ``tball.xml`` (``"side"`` or ``"top"``) for the MuJoCo backend.
    backend
        ``"mujoco"`` (offscreen GL), ``"matplotlib"`` (no GL), or ``"auto"``: MuJoCo, and
        matplotlib with a warning when no GL context can be created.
    """
    w = np.asarray(weights, dtype=float)
    if w.shape != (len(JOINT_NAMES), 3):
        raise ValueError(f"weights must have shape (M, B) = (7, 3), got {w.shape}")
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    span = task.config.duration + 0.5 if duration is None else float(duration)
    if not 0 < span <= task.config.t_max:
        raise ValueError(f"duration must be in (0, t_max = {task.config.t_max}] s, got {span}")
    times = np.linspace(0.0, span, n_frames)
    if backend in ("auto", "mujoco"):
        try:
            frames = _render_mujoco(task, w, float(context), times, width, height, camera)
            return Swing(frames, times, f"mujoco ({os.environ.get('MUJOCO_GL', 'default')})")
        except Exception as error:  # no GL context: EGL/OSMesa libraries missing, no display
            if backend == "mujoco":
                raise RuntimeError(
                    f"MuJoCo offscreen rendering failed with MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL')!r}: {error}. Use MUJOCO_GL=egl (libegl1) or "
                    "MUJOCO_GL=osmesa (Debian package libosmesa6), or backend='matplotlib'."
                ) from error
            warnings.warn(
                f"MuJoCo offscreen rendering is unavailable (MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r}: {error}); drawing the swing with matplotlib "
                "instead. Install libegl1 (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa) for "
                "rendered frames.",
                RuntimeWarning,
                stacklevel=2,
            )
    elif backend != "matplotlib":
        raise ValueError(f"backend must be 'auto', 'mujoco' or 'matplotlib', got {backend!r}")
    frames = _render_matplotlib(task, w, float(context), times, width, height)
    return Swing(frames, times, "matplotlib")


def save_gif(swing: Swing, path: str, fps: float = 10.0) -> None:
    """Write the frames as an animated GIF (Pillow, a matplotlib dependency)."""
    from PIL import Image as PILImage

    images = [PILImage.fromarray(frame) for frame in swing.frames]
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
    )
