"""DMP and minimum-jerk policies: goal convergence, fitting, integration, batching."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2cma.policies.dmp import DMP, reference_trajectory
from pi2cma.policies.minjerk import minimum_jerk

START = np.array([1.2, 0.35, -0.4])
GOAL = np.array([-1.2, 0.35, 0.6])


def long_dmp(**options: object) -> DMP:
    return DMP(START, GOAL, duration=1.0, dt=0.001, n_steps=4001, **options)  # type: ignore[arg-type]


def demo(dmp: DMP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return minimum_jerk(START, GOAL, 1.0, dmp.times[:1001])


def test_minimum_jerk_boundary_conditions_and_derivatives() -> None:
    times = np.linspace(-0.1, 1.1, 1201)
    y, yd, ydd = minimum_jerk(START, GOAL, 1.0, times)
    inside = (times >= 0) & (times <= 1)
    np.testing.assert_allclose(y[times <= 0], np.broadcast_to(START, y[times <= 0].shape))
    np.testing.assert_allclose(y[times >= 1], np.broadcast_to(GOAL, y[times >= 1].shape))
    assert np.all(yd[~inside] == 0) and np.all(ydd[~inside] == 0)
    # analytic derivatives agree with finite differences
    step = times[1] - times[0]
    np.testing.assert_allclose(
        np.gradient(y, step, axis=0)[inside][5:-5], yd[inside][5:-5], atol=1e-3
    )
    np.testing.assert_allclose(
        np.gradient(yd, step, axis=0)[inside][5:-5], ydd[inside][5:-5], atol=1e-2
    )
    # peak velocity of a minimum-jerk movement is 1.875 amplitude / duration at t = T/2
    np.testing.assert_allclose(np.abs(yd).max(axis=0), 1.875 * np.abs(GOAL - START), rtol=1e-4)


@pytest.mark.parametrize("method", ["trajectory", "forcing"])
def test_fit_reproduces_minimum_jerk(method: str) -> None:
    dmp = long_dmp()
    y, yd, ydd = demo(dmp)
    weights = dmp.fit(y, yd, ydd, method=method)  # type: ignore[arg-type]
    assert weights.shape == (3, 3)
    out, _, acc = dmp.trajectory(weights, 0, 1001)
    amplitude = np.abs(GOAL - START).max()
    assert np.abs(out - y).max() < 0.005 * amplitude
    # accelerations: RMS error ≈ 11 % of the demonstration's RMS, and the acceleration cost
    # Σ q̈² of the fit is within 5 % of the demonstration's (what the T-ball cost sees)
    moving = [0, 2]
    rms_error = np.sqrt(((acc - ydd) ** 2).mean(axis=0))[moving]
    rms = np.sqrt((ydd**2).mean(axis=0))[moving]
    assert np.all(rms_error < 0.15 * rms)
    np.testing.assert_allclose((acc**2).sum(), (ydd**2).sum(), rtol=0.05)
    # a dimension that does not move gets zero weights
    np.testing.assert_allclose(weights[1], 0.0, atol=1e-9)


def test_trajectory_fit_beats_forcing_fit_on_positions() -> None:
    dmp = long_dmp()
    y, yd, ydd = demo(dmp)
    errors = {}
    for method in ("trajectory", "forcing"):
        out, _, _ = dmp.trajectory(dmp.fit(y, yd, ydd, method=method), 0, 1001)  # type: ignore[arg-type]
        errors[method] = float(((out - y) ** 2).sum())
    assert errors["trajectory"] <= errors["forcing"]


@pytest.mark.parametrize("options", [{}, {"alpha_g": None, "gating": "phase", "alpha_z": 25.0,
                                          "alpha_x": 4.0}])
def test_dmp_reaches_goal(options: dict[str, object]) -> None:
    dmp = long_dmp(**options)
    rng = np.random.default_rng(3)
    weights = np.concatenate([dmp.fit(demo(dmp)[0])[None], 20.0 * rng.standard_normal((5, 3, 3))])
    y, yd, _ = dmp.trajectory(weights)
    assert np.abs(y[:, -1] - GOAL).max() < 1e-3
    assert np.abs(yd[:, -1]).max() < 1e-2
    np.testing.assert_array_equal(y[:, 0], np.broadcast_to(START, (6, 3)))


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_integration_is_stable_and_matches_reference(dt: float) -> None:
    dmp = DMP(START, GOAL, dt=dt, n_steps=round(3.0 / dt) + 1)
    phi, _ = dmp._discretisation()
    assert np.abs(np.linalg.eigvals(phi)).max() < 1.0
    weights = 30.0 * np.random.default_rng(0).standard_normal((3, 3))
    exact, _, _ = dmp.trajectory(weights)
    euler = reference_trajectory(dmp, weights, substeps=50)
    scale = np.abs(exact - GOAL).max()
    assert np.abs(exact - euler).max() < 2e-3 * scale
    assert np.all(np.isfinite(exact)) and np.abs(exact).max() < 10 * (scale + 1)


def test_velocity_and_acceleration_are_consistent_with_positions() -> None:
    dmp = long_dmp()
    weights = 10.0 * np.random.default_rng(1).standard_normal((3, 3))
    y, yd, ydd = dmp.trajectory(weights)
    np.testing.assert_allclose(np.gradient(y, dmp.dt, axis=0)[1:-1], yd[1:-1], atol=2e-3)
    # the acceleration returned is the model's: τ² ÿ = α_z (β_z (g_t − y) − τ ẏ) + f
    goal_t = GOAL + dmp._goal_offset()[:, None] * (START - GOAL)
    model = dmp.alpha_z * (dmp.beta_z * (goal_t - y) - yd) + dmp.forcing(weights)
    np.testing.assert_allclose(ydd, model, atol=1e-9)


def test_batched_trajectories_are_bit_identical() -> None:
    dmp = long_dmp()
    weights = np.random.default_rng(2).standard_normal((2, 4, 3, 3)) * 15
    y, yd, ydd = dmp.trajectory(weights, 100, 900)
    for i in range(2):
        for k in range(4):
            single = dmp.trajectory(weights[i, k], 100, 900)
            for got, want in zip((y, yd, ydd), single, strict=True):
                np.testing.assert_array_equal(got[i, k], want)
    assert y.shape == (2, 4, 800, 3)


@settings(max_examples=25, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.integers(0, 8))
def test_trajectory_is_affine_in_the_weights(a: float, b: float, index: int) -> None:
    dmp = DMP(START, GOAL, n_steps=300, dt=0.005)
    w1 = np.zeros((3, 3))
    w1.flat[index] = a
    w2 = np.full((3, 3), b)
    free, _, _ = dmp.trajectory(np.zeros((3, 3)))
    y1, _, _ = dmp.trajectory(w1)
    y2, _, _ = dmp.trajectory(w2)
    y12, _, _ = dmp.trajectory(w1 + w2)
    tolerance = 1e-9 * (1 + abs(a) + abs(b))
    np.testing.assert_allclose(y12 - free, (y1 - free) + (y2 - free), atol=tolerance)


def test_basis_is_gated_and_normalised() -> None:
    dmp = long_dmp()
    basis = dmp.basis
    assert basis.shape == (4001, 3)
    np.testing.assert_allclose(basis.sum(axis=1), dmp.gate(dmp.times))
    assert basis[0].argmax() == 0 and basis[500].argmax() == 1 and basis[990].argmax() == 2
    assert basis[2000:].max() < 1e-6  # the gate switches the forcing term off after τ


def test_errors_name_the_argument() -> None:
    dmp = long_dmp()
    with pytest.raises(ValueError, match=r"weights must have shape \(\.\.\., M, B\)"):
        dmp.trajectory(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="start and goal"):
        DMP(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="y must have shape"):
        dmp.fit(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="method"):
        dmp.fit(np.zeros((10, 3)), method="nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="weights must be finite"):
        dmp.trajectory(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="duration"):
        minimum_jerk(START, GOAL, 0.0, [0.0])
