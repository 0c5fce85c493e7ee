"""Fused compiled per-time-step PI²-CMA update (numba, ``cache=True``; imported lazily).

One pass over sessions s, dimensions m and time steps i computes what
:func:`pi2cma.core.update.update_unchecked` computes for the configuration of the reaching
benchmark: ``pi2`` weighting, ``covar`` projection, ``linear`` temporal weights, ``adapt`` with
per-step boundcovar (absolute bounds).  It returns the new mean, the T-weighted average of the
bounded per-step covariances and the probabilities; the rest (learning rate, evolution paths,
symmetrisation) is shared numpy code.  numpy is the reference; this agrees with it to ≤ 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._clamp3 import _ERR_CAP, ERR_FACTOR, GAP_RTOL
from .weighting import FLAT_COSTS_RTOL

_EPS = float(np.finfo(np.float64).eps)
_TWO_PI_3 = 2.0 * math.pi / 3.0
_ROWS = (0, 1, 2, 0, 0, 1)  # the unique-entry order of _clamp3.ENTRY_INDEX
_COLS = (0, 1, 2, 1, 2, 2)


@njit(cache=True, fastmath=False)
def _uncertain(value: float, gap: float, bound: float, scale: float) -> bool:
    if not math.isfinite(bound):
        return False
    distance = abs(value - bound)
    tol = ERR_FACTOR * _EPS * scale
    return distance * gap <= tol * (gap + scale) and distance <= _ERR_CAP * scale


@njit(cache=True, fastmath=False)
def clamp3(entries: np.ndarray, floor: float, cap: float, out: np.ndarray) -> bool:
    """Closed-form clamp of one symmetric 3 × 3 matrix given by its six entries
    (a00, a11, a22, a01, a02, a12) into ``out``; False for a hard case (caller uses eigh).

    Same method and fallback rules as :func:`pi2cma.core._clamp3.clamp3_entries`.
    """
    a00, a11, a22, a01, a02, a12 = (
        entries[0], entries[1], entries[2], entries[3], entries[4], entries[5]
    )
    q = (a00 + a11 + a22) / 3.0
    b00 = a00 - q
    b11 = a11 - q
    b22 = a22 - q
    off = a01 * a01 + a02 * a02 + a12 * a12
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    det = (
        b00 * (b11 * b22 - a12 * a12)
        - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02)
    )
    r = det / (2.0 * p * p * p) if p > 0.0 else 0.0
    r = min(1.0, max(-1.0, r))
    phi = math.acos(r) / 3.0
    l1 = q + 2.0 * p * math.cos(phi)
    l3 = q + 2.0 * p * math.cos(phi + _TWO_PI_3)
    l2 = 3.0 * q - l1 - l3
    scale = max(abs(l1), abs(l3))
    if not math.isfinite(scale):
        return False
    gap1 = l1 - l2
    gap3 = l2 - l3
    gap2 = min(gap1, gap3)
    for bound in (floor, cap):
        if (
            _uncertain(l1, gap1, bound, scale)
            or _uncertain(l2, gap2, bound, scale)
            or _uncertain(l3, gap3, bound, scale)
        ):
            return False
    mode_floor = l2 < floor
    mode_cap = l2 > cap
    mode_inside = not (mode_floor or mode_cap)
    need1 = (mode_floor and not l1 < floor) or (mode_inside and l1 > cap)
    need3 = (mode_cap and not l3 > cap) or (mode_inside and l3 < floor)
    if need1 and need3:
        return False
    if (need1 and gap1 < GAP_RTOL * scale) or (need3 and gap3 < GAP_RTOL * scale):
        return False
    base = 1.0 if mode_inside else 0.0
    diag = floor if mode_floor else (cap if mode_cap else 0.0)
    alpha = 0.0
    v0 = v1 = v2 = 0.0
    if need1 or need3:
        value = l1 if need1 else l3
        d0 = a00 - value
        d1 = a11 - value
        d2 = a22 - value
        # cross products of the rows of A − λI; the largest is along the eigenvector
        c0, c1, c2 = a01 * a12 - a02 * d1, a02 * a01 - d0 * a12, d0 * d1 - a01 * a01
        n_best = c0 * c0 + c1 * c1 + c2 * c2
        v0, v1, v2 = c0, c1, c2
        c0, c1, c2 = a01 * d2 - a02 * a12, a02 * a02 - d0 * d2, d0 * a12 - a01 * a02
        n = c0 * c0 + c1 * c1 + c2 * c2
        if n > n_best:
            n_best, v0, v1, v2 = n, c0, c1, c2
        c0, c1, c2 = d1 * d2 - a12 * a12, a12 * a02 - a01 * d2, a01 * a12 - d1 * a02
        n = c0 * c0 + c1 * c1 + c2 * c2
        if n > n_best:
            n_best, v0, v1, v2 = n, c0, c1, c2
        if not n_best > 0.0:
            return False
        inv = 1.0 / math.sqrt(n_best)
        v0 *= inv
        v1 *= inv
        v2 *= inv
        rayleigh = (
            a00 * v0 * v0 + a11 * v1 * v1 + a22 * v2 * v2
            + 2.0 * (a01 * v0 * v1 + a02 * v0 * v2 + a12 * v1 * v2)
        )
        clamped = min(max(rayleigh, floor), cap)
        reference = rayleigh if mode_inside else (floor if mode_floor else cap)
        alpha = clamped - reference
    out[0] = base * a00 + diag + alpha * v0 * v0
    out[1] = base * a11 + diag + alpha * v1 * v1
    out[2] = base * a22 + diag + alpha * v2 * v2
    out[3] = base * a01 + alpha * v0 * v1
    out[4] = base * a02 + alpha * v0 * v2
    out[5] = base * a12 + alpha * v1 * v2
    return True


@njit(cache=True, fastmath=False)
def _bound_eigh(matrix: np.ndarray, floor: float, cap: float) -> np.ndarray:
    """boundcovar of one (B, B) matrix by eigh (the reference rule)."""
    sym = 0.5 * (matrix + matrix.T)
    values, vectors = np.linalg.eigh(sym)
    size = matrix.shape[0]
    out = np.zeros((size, size))
    for j in range(size):
        value = min(max(values[j], floor), cap)
        for a in range(size):
            for b in range(size):
                out[a, b] += value * vectors[a, j] * vectors[b, j]
    return 0.5 * (out + out.T)


@njit(cache=True, fastmath=False)
def pi2cma_kernel(
    mean: np.ndarray,  # (S, M, B)
    covar: np.ndarray,  # (S, M, B, B)
    samples: np.ndarray,  # (S, K, M, B)
    costs: np.ndarray,  # (S, K, N)
    basis: np.ndarray,  # (N, B)
    eliteness: float,
    floor: float,
    cap: float,
    bounded: bool,
    new_mean: np.ndarray,  # out (S, M, B)
    raw_covar: np.ndarray,  # out (S, M, B, B)
    probabilities: np.ndarray,  # out (S, K, N)
) -> None:
    """One per-time-step update of S sessions (Alg. 1 lines 14–28) into the ``out`` arrays.

    ``bounded``: apply boundcovar into [floor, cap] per time step (else plain averaging).
    """
    n_sessions, n_samples, n_dims, n_params = samples.shape
    n_steps = costs.shape[2]
    t_weights = np.empty(n_steps)
    t_sum = 0.0
    for i in range(n_steps):
        t_sum += n_steps - i
    for i in range(n_steps):
        t_weights[i] = (n_steps - i) / t_sum  # (Alg. 1 l. 27) T_i = (N − i) / Σ_j (N − j)
    to_go = np.empty(n_samples)
    eps = np.empty((n_samples, n_params))
    weighted = np.empty(n_params)
    metric = np.empty(n_params)
    entries = np.empty(6)
    clamped = np.empty(6)
    acc6 = np.empty(6)
    sigma = np.empty((n_params, n_params))
    step = np.empty(n_params)
    for s in range(n_sessions):
        # probabilities per time step (Alg. 1 lines 17–19), cost-to-go accumulated backwards
        for k in range(n_samples):
            to_go[k] = 0.0
        for i in range(n_steps - 1, -1, -1):
            low = math.inf
            high = -math.inf
            for k in range(n_samples):
                to_go[k] += costs[s, k, i]
                low = min(low, to_go[k])
                high = max(high, to_go[k])
            spread = high - low
            flat = spread <= FLAT_COSTS_RTOL * max(abs(low), abs(high)) or spread == 0.0
            total = 0.0
            for k in range(n_samples):
                e = 1.0 if flat else math.exp(-eliteness * (to_go[k] - low) / spread)
                probabilities[s, k, i] = e
                total += e
            for k in range(n_samples):
                probabilities[s, k, i] /= total
        for m in range(n_dims):
            for k in range(n_samples):
                for b in range(n_params):
                    eps[k, b] = samples[s, k, m, b] - mean[s, m, b]  # ε around the old mean
            for b in range(n_params):
                step[b] = 0.0
            for a in range(6):
                acc6[a] = 0.0
            for a in range(n_params):
                for b in range(n_params):
                    raw_covar[s, m, a, b] = 0.0
            for i in range(n_steps):
                # mean (line 22): δθ_i = Σ g (gᵀ Σ_k P ε_k) / (gᵀ Σ g)
                for b in range(n_params):
                    weighted[b] = 0.0
                for k in range(n_samples):
                    pk = probabilities[s, k, i]
                    for b in range(n_params):
                        weighted[b] += pk * eps[k, b]
                along = 0.0
                denominator = 0.0
                for b in range(n_params):
                    along += weighted[b] * basis[i, b]
                    total = 0.0
                    for c in range(n_params):
                        total += covar[s, m, b, c] * basis[i, c]
                    metric[b] = total
                    denominator += total * basis[i, b]
                coefficient = t_weights[i] * along / denominator
                for b in range(n_params):
                    step[b] += metric[b] * coefficient
                # covariance (lines 23–24), averaged with T_i (line 28)
                if n_params == 3:
                    for a in range(6):
                        entries[a] = 0.0
                    for k in range(n_samples):
                        pk = probabilities[s, k, i]
                        e0, e1, e2 = eps[k, 0], eps[k, 1], eps[k, 2]
                        entries[0] += pk * e0 * e0
                        entries[1] += pk * e1 * e1
                        entries[2] += pk * e2 * e2
                        entries[3] += pk * e0 * e1
                        entries[4] += pk * e0 * e2
                        entries[5] += pk * e1 * e2
                    if bounded:
                        if not clamp3(entries, floor, cap, clamped):
                            for a in range(3):
                                sigma[a, a] = entries[a]
                            sigma[0, 1] = sigma[1, 0] = entries[3]
                            sigma[0, 2] = sigma[2, 0] = entries[4]
                            sigma[1, 2] = sigma[2, 1] = entries[5]
                            fixed = _bound_eigh(sigma, floor, cap)
                            for a in range(6):
                                clamped[a] = fixed[_ROWS[a], _COLS[a]]
                    else:
                        for a in range(6):
                            clamped[a] = entries[a]
                    for a in range(6):
                        acc6[a] += t_weights[i] * clamped[a]
                else:
                    for a in range(n_params):
                        for b in range(n_params):
                            sigma[a, b] = 0.0
                    for k in range(n_samples):
                        pk = probabilities[s, k, i]
                        for a in range(n_params):
                            for b in range(n_params):
                                sigma[a, b] += pk * eps[k, a] * eps[k, b]
                    if bounded:
                        sigma_b = _bound_eigh(sigma, floor, cap)
                    else:
                        sigma_b = sigma.copy()
                    for a in range(n_params):
                        for b in range(n_params):
                            raw_covar[s, m, a, b] += t_weights[i] * sigma_b[a, b]
            for b in range(n_params):
                new_mean[s, m, b] = mean[s, m, b] + step[b]
            if n_params == 3:
                for a in range(3):
                    raw_covar[s, m, a, a] = acc6[a]
                raw_covar[s, m, 0, 1] = raw_covar[s, m, 1, 0] = acc6[3]
                raw_covar[s, m, 0, 2] = raw_covar[s, m, 2, 0] = acc6[4]
                raw_covar[s, m, 1, 2] = raw_covar[s, m, 2, 1] = acc6[5]
