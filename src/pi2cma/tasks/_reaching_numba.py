"""Compiled (numba, ``cache=True``) reaching rollout and sampling, for the benchmark's numba path.

:func:`rollout_costs` computes exactly what :meth:`pi2cma.tasks.reaching.ReachingArm.rollout`
computes (eq 4 as the quadratic form g_iᵀ (Σ_m w_m θ_m θ_mᵀ) g_i, eq 3 at q_N = θ · v), to
≤ 1e-12; :func:`sample` draws θ_k = θ_μ + L z_k with L the Cholesky factor of each Σ_m, as
:meth:`pi2cma.core.optimizer.Optimizer.ask` does.  Imported lazily (needs numba).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ..core._validation import FloatArray


@njit(cache=True, fastmath=False)
def _rollout_kernel(
    params: np.ndarray,  # (R, M, B)
    goals: np.ndarray,  # (R, 2)
    lengths: np.ndarray,  # (M,)
    joint_weights: np.ndarray,  # (M,)
    basis: np.ndarray,  # (N, B)
    gain: np.ndarray,  # (B,) q_N = θ · v
    distance_weight: float,
    acceleration_weight: float,
    comfort_abs: bool,
    out: np.ndarray,  # out (R, N)
) -> None:
    n_rollouts, n_dims, n_params = params.shape
    n_steps = basis.shape[0]
    moments = np.empty((n_params, n_params))
    for r in range(n_rollouts):
        for b in range(n_params):
            for c in range(n_params):
                moments[b, c] = 0.0
        angle = 0.0
        x = 0.0
        y = 0.0
        comfort = -math.inf
        for m in range(n_dims):
            w = joint_weights[m]
            q = 0.0
            for b in range(n_params):
                theta_b = params[r, m, b]
                q += theta_b * gain[b]
                weighted = theta_b * w
                for c in range(n_params):
                    moments[b, c] += weighted * params[r, m, c]
            angle += q  # absolute angle of link m
            x += math.cos(angle) * lengths[m]
            y += math.sin(angle) * lengths[m]
            comfort = max(comfort, abs(q) if comfort_abs else q)
        for i in range(n_steps):  # eq 4: 10⁻⁵ g_iᵀ (Σ_m w_m θ_m θ_mᵀ) g_i
            total = 0.0
            for b in range(n_params):
                for c in range(n_params):
                    total += moments[b, c] * (basis[i, b] * basis[i, c])
            out[r, i] = acceleration_weight * total
        dx = x - goals[r, 0]
        dy = y - goals[r, 1]
        out[r, n_steps - 1] += distance_weight * (dx * dx + dy * dy) + comfort  # eq 3


def rollout_costs(task: Any, samples: FloatArray, goal: FloatArray) -> FloatArray:
    """Costs (..., K, N) of ``samples`` (..., K, M, B) for ``task`` (a ``ReachingArm``) and goal
    (2,) or one per session (..., 2) — :meth:`ReachingArm.rollout` ``.costs``, compiled."""
    lead = samples.shape[:-2]
    params = np.ascontiguousarray(samples, dtype=np.float64).reshape(-1, *samples.shape[-2:])
    goals = np.asarray(goal, dtype=np.float64)
    if goals.ndim > 1:
        goals = goals[..., None, :]
    goals = np.ascontiguousarray(np.broadcast_to(goals, (*lead, 2))).reshape(-1, 2)
    out = np.empty((params.shape[0], task.n_steps))
    _rollout_kernel(
        params, goals, task.lengths, task.joint_weights, task.basis,
        task.policy.final_position_gain, float(task.distance_weight),
        float(task.acceleration_weight), task.comfort == "max_abs", out,
    )
    return out.reshape(*lead, task.n_steps)


@njit(cache=True, fastmath=False)
def _sample_kernel(
    mean: np.ndarray,  # (S, M, B)
    covar: np.ndarray,  # (S, M, B, B)
    noise: np.ndarray,  # (S, K, M, B)
    out: np.ndarray,  # out (S, K, M, B)
) -> None:
    n_sessions, n_samples, n_dims, n_params = noise.shape
    factor = np.empty((n_params, n_params))
    for s in range(n_sessions):
        for m in range(n_dims):
            # Cholesky–Banachiewicz, lower triangular L with L Lᵀ = Σ_m
            for a in range(n_params):
                for b in range(n_params):
                    factor[a, b] = 0.0
            for a in range(n_params):
                for b in range(a + 1):
                    total = covar[s, m, a, b]
                    for c in range(b):
                        total -= factor[a, c] * factor[b, c]
                    if a == b:
                        factor[a, a] = math.sqrt(total)
                    else:
                        factor[a, b] = total / factor[b, b]
            for k in range(n_samples):
                for a in range(n_params):
                    total = 0.0
                    for b in range(a + 1):
                        total += factor[a, b] * noise[s, k, m, b]
                    out[s, k, m, a] = mean[s, m, a] + total


def sample(mean: FloatArray, covar: FloatArray, noise: FloatArray) -> FloatArray:
    """θ_k = θ_μ + L z_k: mean (S, M, B), covar (S, M, B, B), noise z (S, K, M, B) → samples
    (S, K, M, B)."""
    out = np.empty(noise.shape)
    _sample_kernel(
        np.ascontiguousarray(mean), np.ascontiguousarray(covar), np.ascontiguousarray(noise), out
    )
    return out
