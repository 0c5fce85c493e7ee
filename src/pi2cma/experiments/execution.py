"""Run the sessions of a configuration: evaluator, checkpoints and resume in one place.

Every experiment (reaching, T-ball, generic) calls :func:`run_configured` instead of
:func:`pi2cma.runner.run_sessions`, so the ``[evaluation]`` and ``[checkpoint]`` tables and
``--resume`` work the same way for all of them::

    out_dir = Path(out) / config.name
    write_config(out_dir, config, ...)
    history = run_configured(config, task, out_dir, progress=progress)

Checkpoints go to ``out_dir/checkpoints``; each stores the configuration's result-determining
tables (:meth:`ExperimentConfig.identity`) and a resume refuses a checkpoint written by another
configuration.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluation import Evaluator, make_evaluator
from ..runner import CheckpointPolicy, run_sessions
from ..tasks.base import Task
from .config import ExperimentConfig

CHECKPOINT_DIR = "checkpoints"


def build_evaluator(config: ExperimentConfig) -> Evaluator:
    """The evaluator of the ``[evaluation]`` table (close it, or use it as a context manager)."""
    values = config.evaluation
    return make_evaluator(
        values.get("executor", "inline"),
        workers=values.get("workers"),
        scheduler=values.get("scheduler"),
        chunk_size=values.get("chunk_size"),
        granularity=values.get("granularity", "session"),
    )


def checkpoint_policy(config: ExperimentConfig, out_dir: str | Path) -> CheckpointPolicy:
    """Checkpoints in ``out_dir/checkpoints`` every ``[checkpoint] every`` updates."""
    return CheckpointPolicy(Path(out_dir) / CHECKPOINT_DIR, every=int(config.checkpoint["every"]))


def checkpoint_metadata(config: ExperimentConfig) -> dict[str, Any]:
    """What a checkpoint stores of the configuration (JSON-normalised: tuples are lists)."""
    return {"config": json.loads(json.dumps(config.identity()))}


def run_configured(
    config: ExperimentConfig,
    task: Task,
    out_dir: str | Path,
    progress: bool = True,
    description: str | None = None,
    evaluator: Evaluator | None = None,
    record_samples: bool = False,
) -> dict[str, np.ndarray]:
    """Run (or, with ``config.resume``, continue) the sessions of ``config`` on ``task``.

    Parameters
    ----------
    config
        The validated configuration; its ``[evaluation]`` table chooses the backend and its
        ``[checkpoint]`` table how often to checkpoint.
    task
        The task, built by the caller (usually ``config.build_task()``).
    out_dir
        The result folder; checkpoints go to ``out_dir/checkpoints``.
    evaluator
        Use this evaluator instead of the ``[evaluation]`` table's (left open).

    Returns
    -------
    dict
        The history arrays (see :func:`pi2cma.runner.run_sessions`).  Raises
        :class:`pi2cma.runner.RunInterrupted` after checkpointing on SIGINT/SIGTERM.
    """
    own = evaluator is None
    active = build_evaluator(config) if evaluator is None else evaluator
    try:
        return run_sessions(
            task,
            config.optimizer_factory(task),
            config.build_schedule(),
            config.sessions,
            config.updates,
            seed=config.seed,
            progress=progress,
            description=description,
            evaluator=active,
            checkpoint=checkpoint_policy(config, out_dir),
            resume=config.resume,
            metadata=checkpoint_metadata(config),
            record_samples=record_samples,
        )
    finally:
        if own:
            active.close()
