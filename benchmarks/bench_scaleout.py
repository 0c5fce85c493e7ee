"""Scale-out benchmark: T-ball rollouts/s on 1 and 2 workers (process pool and Dask
LocalCluster on loopback), and Dask's overhead against inline for the cheap reaching task.

Run:  python benchmarks/bench_scaleout.py [--sessions 4] [--updates 3]

Every backend's history is checked to be bit-identical to the inline one.  T-ball needs MuJoCo
(``pi2cma[mujoco]``); without it only the reaching part runs.  Timings exclude starting the
workers (the pool or cluster is warmed up by one update first).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from pi2cma import PI2CMA
from pi2cma.evaluation import DaskEvaluator, Evaluator, InlineEvaluator, ProcessPoolEvaluator
from pi2cma.runner import run_sessions
from pi2cma.tasks.base import Task


def factory(task: Task, covar: float, covar_min: float, n_samples: int) -> Callable[..., Any]:
    def make(mean: np.ndarray, seeds: Any) -> PI2CMA:
        return PI2CMA(
            mean, covar, basis=task.basis, n_samples=n_samples, covar_min=covar_min, rng=seeds
        )

    return make


def timed(
    task: Task, make: Callable[..., Any], schedule: Any, sessions: int, updates: int, ev: Evaluator
) -> tuple[float, dict[str, np.ndarray]]:
    run_sessions(task, make, schedule, sessions, 1, evaluator=ev)  # warm up the workers
    start = time.perf_counter()
    history = run_sessions(task, make, schedule, sessions, updates, evaluator=ev)
    return time.perf_counter() - start, history


def same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def dask(workers: int, scratch: str) -> DaskEvaluator:
    return DaskEvaluator(workers=workers, local_directory=scratch)


def bench_tball(sessions: int, updates: int, scratch: str) -> None:
    try:
        from pi2cma.tasks.tball import TBall, paper_ball_schedule
    except ImportError as error:
        print(f"T-ball skipped: {error}")
        return
    task = TBall(n_threads=1)
    make = factory(task, 20.0, 0.02, 20)
    schedule = paper_ball_schedule()
    n_rollouts = sessions * updates * 21  # K = 20 samples + the mean, per session and update
    seconds, reference = timed(task, make, schedule, sessions, updates, InlineEvaluator())
    rates = {"inline (1 thread)": n_rollouts / seconds}
    for label, build in [
        ("process pool, 1 worker", lambda: ProcessPoolEvaluator(1)),
        ("process pool, 2 workers", lambda: ProcessPoolEvaluator(2)),
        ("dask LocalCluster, 1 worker", lambda: dask(1, scratch)),
        ("dask LocalCluster, 2 workers", lambda: dask(2, scratch)),
    ]:
        with build() as evaluator:
            seconds, history = timed(task, make, schedule, sessions, updates, evaluator)
        assert same(reference, history), f"{label}: history differs from inline"
        rates[label] = n_rollouts / seconds
    print(f"T-ball, {sessions} sessions × {updates} updates × 21 rollouts (identical histories):")
    base = rates["inline (1 thread)"]
    for label, rate in rates.items():
        print(f"  {label:30s} {rate:8.1f} rollouts/s   × {rate / base:4.2f} vs inline")
    for kind in ("process pool", "dask LocalCluster"):
        two, one = rates[f"{kind}, 2 workers"], rates[f"{kind}, 1 worker"]
        print(f"  {kind}: 2 workers / 1 worker = {two / one:.2f}")


def bench_reaching(scratch: str) -> None:
    from pi2cma.tasks.reaching import ReachingArm
    from pi2cma.tasks.schedules import paper_reaching_schedule

    task = ReachingArm()
    make = factory(task, 0.1, 0.1, 10)
    sessions, updates = 10, 50
    inline, reference = timed(
        task, make, paper_reaching_schedule(), sessions, updates, InlineEvaluator()
    )
    with dask(2, scratch) as evaluator:
        distributed, history = timed(
            task, make, paper_reaching_schedule(), sessions, updates, evaluator
        )
    assert same(reference, history)
    per_update = (distributed - inline) / updates * 1e3
    print(f"Reaching, {sessions} sessions × {updates} updates (identical histories):")
    print(
        f"  inline {inline / updates * 1e3:7.2f} ms/update, dask (2 workers) "
        f"{distributed / updates * 1e3:7.2f} ms/update"
    )
    print(
        f"  dask / inline = {distributed / inline:.1f}  (overhead {per_update:.1f} ms per update)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=4)
    parser.add_argument("--updates", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pi2cma-dask-") as scratch:
        bench_tball(args.sessions, args.updates, scratch)
        bench_reaching(scratch)


if __name__ == "__main__":
    main()
