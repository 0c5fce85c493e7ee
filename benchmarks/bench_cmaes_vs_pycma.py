"""pi2cma's CMAES vs pycma: evaluations to reach f < 1e-8 on standard test functions.

Runs sphere, ellipsoid (condition 1e6) and Rosenbrock in 10 and 30 dimensions with the default
population size λ = 4 + ⌊3 ln n⌋, the same start and the same number of seeds for both, and
prints the median number of evaluations of each and their ratio (ours / pycma).  A run that has
not reached the target after ``--max-evals`` (or whose step size collapsed, e.g. Rosenbrock's
local optimum) counts as infinite.

Usage::

    python benchmarks/bench_cmaes_vs_pycma.py [--seeds 10] [--active] [--dims 10,30]

``--active`` compares ``CMAES(active=True)`` with pycma's default (negative weights); without it
``CMAES(active=False)`` is compared with pycma's ``CMA_active=False``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import pi2cma

TARGET = 1e-8
Function = Callable[[np.ndarray], np.ndarray]


def sphere(x: np.ndarray) -> np.ndarray:
    """f(x) = Σ x_i², rows of x (..., n) → (...)."""
    return np.sum(x**2, axis=-1)


def ellipsoid(x: np.ndarray) -> np.ndarray:
    """f(x) = Σ 10^{6 (i−1)/(n−1)} x_i² (condition number 1e6)."""
    n = x.shape[-1]
    return np.sum(10.0 ** (6.0 * np.arange(n) / (n - 1)) * x**2, axis=-1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    """f(x) = Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)²."""
    return np.sum(100.0 * (x[..., 1:] - x[..., :-1] ** 2) ** 2 + (1.0 - x[..., :-1]) ** 2, axis=-1)


FUNCTIONS: dict[str, Function] = {
    "sphere": sphere,
    "ellipsoid": ellipsoid,
    "rosenbrock": rosenbrock,
}


def start(name: str, n: int) -> tuple[np.ndarray, float]:
    """x0 and σ0: ones and 1 for sphere/ellipsoid, zeros and 0.5 for Rosenbrock."""
    if name == "rosenbrock":
        return np.zeros(n), 0.5
    return np.ones(n), 1.0


def evals_ours(name: str, n: int, seed: int, active: bool, max_evals: int) -> float:
    """Evaluations until the best sample of a generation has f < 1e-8 (inf if never)."""
    function = FUNCTIONS[name]
    x0, sigma0 = start(name, n)
    opt = pi2cma.CMAES(x0.reshape(1, n), sigma0**2, active=active, rng=seed)
    evals = 0
    while evals < max_evals:
        samples = opt.ask()
        costs = function(samples.reshape(opt.n_samples, n))
        evals += opt.n_samples
        if costs.min() < TARGET:
            return float(evals)
        opt.tell(samples, costs)
        flat = costs.max() - costs.min() <= 1e-12 * abs(costs.min())
        if flat or float(opt.condition[0]) > 1e14:
            return np.inf  # converged elsewhere (local optimum): pycma's tolfun/tolconditioncov
    return np.inf


def evals_pycma(name: str, n: int, seed: int, active: bool, max_evals: int) -> float:
    """The same protocol with ``cma.CMAEvolutionStrategy`` (seed + 1: pycma's seed 0 is random)."""
    import cma

    function = FUNCTIONS[name]
    x0, sigma0 = start(name, n)
    options = {
        "popsize": pi2cma.core.cmaes.default_population_size(n),
        "seed": seed + 1,
        "CMA_active": active,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "tolfun": 1e-12,
        "tolfunhist": 0,
        "tolx": 0,
        "tolstagnation": 10**9,
        "tolflatfitness": 10**9,
        "maxfevals": max_evals,
    }
    es = cma.CMAEvolutionStrategy(x0, sigma0, options)
    while not es.stop():
        solutions = es.ask()
        costs = function(np.asarray(solutions))
        if costs.min() < TARGET:
            return float(es.countevals + len(solutions))
        es.tell(solutions, list(costs))
    return np.inf


def compare(
    name: str, n: int, seeds: int, active: bool, max_evals: int
) -> tuple[float, float, list[float], list[float]]:
    """Median evaluations (ours, pycma) and the per-seed values."""
    ours = [evals_ours(name, n, s, active, max_evals) for s in range(seeds)]
    ref = [evals_pycma(name, n, s, active, max_evals) for s in range(seeds)]
    return float(np.median(ours)), float(np.median(ref)), ours, ref


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--dims", default="10,30")
    parser.add_argument("--active", action="store_true")
    parser.add_argument("--max-evals", type=int, default=300_000)
    args = parser.parse_args()
    variant = "active (pycma default)" if args.active else "positive weights (CMA_active=False)"
    print(f"CMAES vs pycma, {variant}, {args.seeds} seeds, target f < {TARGET:g}\n")
    print("| function | n | λ | median evals pi2cma | median evals pycma | ratio | wall s |")
    print("|---|---|---|---|---|---|---|")
    for n in (int(d) for d in args.dims.split(",")):
        for name in FUNCTIONS:
            tic = time.perf_counter()
            ours, ref, _, _ = compare(name, n, args.seeds, args.active, args.max_evals)
            lam = pi2cma.core.cmaes.default_population_size(n)
            print(
                f"| {name} | {n} | {lam} | {ours:.0f} | {ref:.0f} | {ours / ref:.3f} | "
                f"{time.perf_counter() - tic:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
