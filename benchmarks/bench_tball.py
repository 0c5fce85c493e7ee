"""T-ball rollout throughput and the time of one 40-update PI²-CMA session.

Run:  python benchmarks/bench_tball.py [--rollouts 100] [--updates 40]

Prints rollouts/s for a serial loop (one rollout per call, one thread), one batched call (one
thread and all CPUs), a process pool with 1 and 2 workers, each as a ratio to the serial
baseline measured in the same run, and the wall time of one session (K = 20, h = 10,
Σ_init = 20·I, λ_min = 0.02: 40 × (20 + 1 evaluation) = 840 rollouts).  Target: ≤ 4 s per
session on 2 cores.  Rollouts are exploration samples at λ = 20 around θ_init, as in update 1.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import pi2cma
from pi2cma.tasks.tball import BallHeightSchedule, TBall


def samples_for(task: TBall, n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return task.initial_mean() + np.sqrt(20.0) * rng.standard_normal((n, 7, 3))


def rate(task: TBall, samples: np.ndarray, serial: bool = False) -> float:
    start = time.perf_counter()
    if serial:
        for k in range(len(samples)):
            task.rollout(samples[k : k + 1], 0.0)
    else:
        task.rollout(samples, 0.0)
    return len(samples) / (time.perf_counter() - start)


def session(n_updates: int, n_threads: int | None) -> tuple[float, float]:
    task = TBall(n_threads=n_threads)
    schedule = BallHeightSchedule()
    optimizer = pi2cma.PI2CMA(
        mean=task.initial_mean(), covar=20.0, basis=task.basis, n_samples=20,
        eliteness=10.0, covar_min=0.02, rng=0,
    )
    start = time.perf_counter()
    for update in range(n_updates):
        context = schedule(update)
        evaluation = task.rollout(optimizer.mean[None], context)
        samples = optimizer.ask()
        optimizer.tell(samples, task.rollout(samples, context).costs)
    return time.perf_counter() - start, float(evaluation.costs.sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--updates", type=int, default=40)
    args = parser.parse_args()
    cpus = os.cpu_count() or 1
    warm = TBall(n_threads=1)
    samples = samples_for(warm, args.rollouts)
    warm.rollout(samples[:2], 0.0)  # compile the model, settle the ball

    results: list[tuple[str, float]] = []
    serial = rate(TBall(n_threads=1), samples, serial=True)
    results.append(("serial (1 rollout per call, 1 thread)", serial))
    results.append(("batched, 1 thread", rate(TBall(n_threads=1), samples)))
    results.append((f"batched, {cpus} threads", rate(TBall(n_threads=cpus), samples)))
    context = multiprocessing.get_context("spawn")
    for workers in (1, 2):
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pooled = TBall(executor=pool, pool_chunk=max(1, args.rollouts // (2 * workers)))
            pooled.rollout(samples[: 2 * workers], 0.0)  # start the workers, load the model
            results.append((f"process pool, {workers} worker(s)", rate(pooled, samples)))

    print(f"T-ball rollouts ({args.rollouts} samples at lambda = 20, {cpus} CPUs)")
    for label, value in results:
        print(f"  {label:<40s} {value:8.1f} rollouts/s   x{value / serial:5.2f} vs serial")
    for threads in (1, cpus):
        seconds, cost = session(args.updates, threads)
        n_rollouts = args.updates * 21
        print(
            f"one session, {args.updates} updates ({n_rollouts} rollouts), {threads} thread(s): "
            f"{seconds:6.2f} s  ({1e3 * seconds / n_rollouts:.2f} ms/rollout, final cost "
            f"{cost:.3f}; target <= 4 s on 2 cores)"
        )


if __name__ == "__main__":
    main()
