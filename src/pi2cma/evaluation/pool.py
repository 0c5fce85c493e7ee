"""Evaluation on a :class:`concurrent.futures.Executor` — a process pool or any user executor."""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from ..tasks.base import RolloutResult, Task
from .base import (
    Chunk,
    ChunkResult,
    Evaluator,
    Granularity,
    Request,
    TaskPayload,
    merge_results,
    run_chunk,
    split_requests,
)


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which checkpoints and stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ExecutorEvaluator(Evaluator):
    """Chunks of rollouts as jobs on ``executor`` (any :class:`concurrent.futures.Executor`).

    Parameters
    ----------
    executor
        Where the jobs run.  It is not shut down by :meth:`close` (the caller owns it).
    workers
        How many jobs run at once, used only to choose the default chunk size.
    chunk_size
        Rollouts per job (rounded down to whole sessions); default ceil(R / (4 · workers)) for
        R rollouts per update.
    granularity
        ``"session"`` (jobs hold whole sessions; exact for any vectorised task) or
        ``"rollout"`` (see :func:`~pi2cma.evaluation.base.split_requests`).
    """

    kind = "executor"

    def __init__(
        self,
        executor: Executor,
        workers: int | None = None,
        chunk_size: int | None = None,
        granularity: Granularity = "session",
    ) -> None:
        if not isinstance(executor, Executor):
            raise TypeError(
                f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}"
            )
        _check_positive("workers", workers)
        _check_positive("chunk_size", chunk_size)
        self._executor = executor
        self.workers = workers or getattr(executor, "_max_workers", None) or os.cpu_count() or 1
        self.chunk_size = chunk_size
        self.granularity: Granularity = granularity
        self._payloads: dict[int, tuple[Task, TaskPayload]] = {}

    def _payload(self, task: Task) -> TaskPayload:
        cached = self._payloads.get(id(task))
        if cached is None or cached[0] is not task:
            cached = (task, TaskPayload.of(task))
            self._payloads[id(task)] = cached
        return cached[1]

    def _run(self, payload: TaskPayload, chunks: Sequence[Chunk]) -> list[ChunkResult]:
        futures = [self._executor.submit(run_chunk, payload, chunk) for chunk in chunks]
        try:
            return [future.result() for future in futures]
        except BaseException:
            for future in futures:
                future.cancel()
            raise

    def evaluate_many(self, task: Task, requests: Sequence[Request]) -> list[RolloutResult]:
        chunks, leads = split_requests(requests, self.chunk_size, self.workers, self.granularity)
        results = self._run(self._payload(task), chunks)
        return merge_results(chunks, results, leads)

    def describe(self) -> str:
        return f"{self.kind} ({type(self._executor).__name__}, {self.workers} workers)"


class ProcessPoolEvaluator(ExecutorEvaluator):
    """Chunks of rollouts on a :class:`~concurrent.futures.ProcessPoolExecutor` it owns.

    Workers are started with the ``spawn`` method (safe with threads and MuJoCo) and ignore
    SIGINT.  If a worker process dies (the pool breaks), the pool is restarted and the whole
    request is run again, up to ``retries`` times — rollouts are deterministic, so the result
    is unchanged.
    """

    kind = "process"

    def __init__(
        self,
        workers: int | None = None,
        chunk_size: int | None = None,
        granularity: Granularity = "session",
        retries: int = 2,
    ) -> None:
        _check_positive("workers", workers)
        self._n_workers = workers or os.cpu_count() or 1
        self.retries = retries
        super().__init__(self._new_pool(), self._n_workers, chunk_size, granularity)

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self._n_workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_sigint,
        )

    def _run(self, payload: TaskPayload, chunks: Sequence[Chunk]) -> list[ChunkResult]:
        for attempt in range(self.retries + 1):
            try:
                return super()._run(payload, chunks)
            except BrokenProcessPool:
                self._executor.shutdown(wait=False, cancel_futures=True)
                self._executor = self._new_pool()
                if attempt == self.retries:
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)

    def describe(self) -> str:
        return f"process pool ({self._n_workers} workers)"


def _check_positive(name: str, value: int | None) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
        raise ValueError(f"{name} must be an integer >= 1 or None, got {value!r}")
