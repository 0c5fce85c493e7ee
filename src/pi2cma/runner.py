"""Learning sessions: optimizer × task × schedule, vectorised across S sessions.

Each update u: the context is read from the schedule; the noise-free mean is rolled out (the
evaluation rollout, whose total cost is the learning curve); K samples are drawn, rolled out and
told to the optimizer.  History index u is the distribution *used at* update u.

Sessions are independent: session s draws from its own Generator, seeded with child s of
``SeedSequence(seed).spawn(S)``, so a session's numbers do not depend on how many sessions run
beside it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from .core._validation import FloatArray
from .core.optimizer import Optimizer
from .tasks.base import RolloutResult, Task

OptimizerFactory = Callable[[FloatArray, Sequence[np.random.SeedSequence]], Optimizer]


class ContextSchedule(Protocol):
    """Anything with a history ``key`` that maps an update number to the task's context."""

    @property
    def key(self) -> str: ...

    def __call__(self, update: int) -> Any: ...


def session_seeds(seed: int, n_sessions: int) -> list[np.random.SeedSequence]:
    """The seed of every session: the children of ``SeedSequence(seed)``."""
    return list(np.random.SeedSequence(seed).spawn(n_sessions))


class History:
    """Preallocated per-update records of S sessions (``arrays`` is what ``history.npz`` holds)."""

    def __init__(self, n_sessions: int, n_updates: int) -> None:
        self.n_sessions = n_sessions
        self.n_updates = n_updates
        self.arrays: dict[str, np.ndarray] = {}

    def put(self, key: str, update: int, value: Any, per_session: bool = True) -> None:
        """Store ``value`` ((S, ...) if per_session else (...)) at update ``update``."""
        value = np.asarray(value)
        if key not in self.arrays:
            shape = (
                (self.n_sessions, self.n_updates, *value.shape[1:])
                if per_session
                else (
                    self.n_updates,
                    *value.shape,
                )
            )
            self.arrays[key] = np.full(shape, np.nan, dtype=np.result_type(value, np.float64))
        if per_session:
            self.arrays[key][:, update] = value
        else:
            self.arrays[key][update] = value


def record_update(
    history: History,
    update: int,
    optimizer: Optimizer,
    context: Any,
    context_key: str,
    evaluation: RolloutResult,
    rollouts: RolloutResult,
) -> None:
    """Write one update's numbers into ``history``."""
    history.put(context_key, update, np.asarray(context, dtype=float), per_session=False)
    history.put("cost", update, evaluation.costs.sum(axis=-1)[:, 0])
    history.put("exploration", update, optimizer.exploration)
    history.put("mean", update, optimizer.mean)
    history.put("rollout_costs", update, rollouts.costs.sum(axis=-1))
    for key, value in rollouts.record.items():
        history.put(key, update, value)
    for key, value in evaluation.record.items():
        history.put(f"eval_{key}", update, np.asarray(value)[:, 0])


def run_sessions(
    task: Task,
    make_optimizer: OptimizerFactory,
    schedule: ContextSchedule,
    n_sessions: int,
    n_updates: int,
    seed: int = 0,
    progress: bool = False,
    description: str | None = None,
) -> dict[str, np.ndarray]:
    """Run S learning sessions of U updates, batched; return the history arrays.

    ``make_optimizer(mean (S, M, B), seeds)`` builds the batched optimizer.  Returned keys:
    ``cost`` (S, U), ``exploration`` (S, U, M), ``mean`` (S, U, M, B), ``rollout_costs``
    (S, U, K), ``schedule.key`` (U, ...), every rollout record (S, U, K, ...) and
    ``eval_<key>`` (S, U, ...) for the evaluation rollout's record.
    """
    if n_sessions < 1 or n_updates < 1:
        raise ValueError(f"n_sessions and n_updates must be >= 1, got {n_sessions} and {n_updates}")
    mean = np.broadcast_to(task.initial_mean(), (n_sessions, task.n_dims, task.n_params)).copy()
    optimizer = make_optimizer(mean, session_seeds(seed, n_sessions))
    history = History(n_sessions, n_updates)
    for update in _progress(range(n_updates), progress, description or task.name):
        context = schedule(update)
        evaluation = task.rollout(optimizer.mean[:, None], context)
        samples = optimizer.ask()
        rollouts = task.rollout(samples, context)
        record_update(history, update, optimizer, context, schedule.key, evaluation, rollouts)
        optimizer.tell(samples, rollouts.costs)
    return history.arrays


def _progress(iterable: range, enabled: bool, description: str) -> Any:
    if not enabled:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=description, unit="update", leave=False)
