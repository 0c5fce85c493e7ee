"""The via-point tasks: shapes, cost accounting against independent references, learning."""

from __future__ import annotations

import numpy as np
import pytest

import pi2cma
from pi2cma.policies.dmp import DMP, reference_trajectory
from pi2cma.tasks.base import Task
from pi2cma.tasks.reaching import end_effector
from pi2cma.tasks.viapoint import ViaPoint, ViaPointArm


def unit_responses(task: ViaPoint) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """y(t_v) and ÿ as affine functions of the weights (the DMP is linear in them), M = 1."""
    n_params = task.n_params
    y0, _, a0 = task.dmp.trajectory(np.zeros((1, n_params)))
    eye = np.eye(n_params).reshape(n_params, 1, n_params)
    ys, _, accs = task.dmp.trajectory(eye)  # (B, N, 1)
    via_gain = ys[:, task.via_index, 0] - y0[task.via_index, 0]  # (B,)
    acc_gain = (accs[:, :, 0] - a0[:, 0]).T  # (N, B)
    return y0[task.via_index, 0], via_gain, a0[:, 0], acc_gain


def test_shapes_and_protocol() -> None:
    for task in (ViaPoint(), ViaPointArm(n_joints=4)):
        assert isinstance(task, Task)
        n_dims, n_params, n_steps = task.n_dims, task.n_params, task.n_steps
        assert task.basis.shape == (n_steps, n_params)
        assert task.initial_mean().shape == (n_dims, n_params)
        samples = np.random.default_rng(0).standard_normal((3, 7, n_dims, n_params))
        result = task.rollout(samples, None)
        assert result.costs.shape == (3, 7, n_steps)
        assert result.record["via_error"].shape == (3, 7)
        assert np.all(np.isfinite(result.costs)) and np.all(result.costs >= 0)
    assert ViaPoint().n_steps == 51 and ViaPoint().via_index == 30


def test_via_cost_sits_at_the_via_time_only() -> None:
    task = ViaPoint(acceleration_weight=0.0)
    costs = task.rollout(np.ones((2, 1, 5))).costs
    others = np.delete(costs, task.via_index, axis=-1)
    assert np.all(others == 0) and np.all(costs[:, task.via_index] > 0)


def test_exact_pass_without_acceleration_penalty_costs_nothing() -> None:
    """Weights solving y(t_v) = v (from the DMP's linearity) cost ~0, the global minimum; an
    independent Euler integration confirms that this trajectory really is at v at 0.3 s."""
    task = ViaPoint(acceleration_weight=0.0)
    y_via0, via_gain, _, _ = unit_responses(task)
    weights = (0.25 - y_via0) * via_gain / (via_gain @ via_gain)  # minimum-norm exact solution
    result = task.rollout(weights.reshape(1, 1, 5))
    assert result.costs.sum() < 1e-12
    assert result.record["via_error"][0] < 1e-10
    assert task.rollout(np.zeros((1, 1, 5))).costs.sum() > 1e5  # the unforced DMP misses it
    assert isinstance(task.dmp, DMP)
    euler = reference_trajectory(task.dmp, weights.reshape(1, 5), substeps=50)  # (N, 1)
    index = int(np.argmin(np.abs(np.arange(task.n_steps) * 0.01 - 0.3)))
    assert abs(euler[index, 0] - 0.25) < 2e-3  # one step off would be ≈ 0.04 away
    assert abs(euler[index + 1, 0] - 0.25) > 5e-3


def test_costs_are_the_documented_quadratic() -> None:
    """J(w) = 1e8 (y(t_v) − v)² + a Σ_i ÿ_i²; its closed-form minimiser is a true minimum."""
    task = ViaPoint()
    y_via0, via_gain, acc0, acc_gain = unit_responses(task)
    rng = np.random.default_rng(1)
    w = rng.standard_normal(5)
    expected = 1e8 * (y_via0 + via_gain @ w - 0.25) ** 2 + 1e-4 * np.sum((acc0 + acc_gain @ w) ** 2)
    total = task.rollout(w.reshape(1, 1, 5)).costs.sum()
    assert total == pytest.approx(expected, rel=1e-9)
    design = np.vstack([1e4 * via_gain[None, :], 1e-2 * acc_gain])
    target = np.concatenate([[1e4 * (0.25 - y_via0)], -1e-2 * acc0])
    best, *_ = np.linalg.lstsq(design, target, rcond=None)
    optimum = task.rollout(best.reshape(1, 1, 5)).costs.sum()
    perturbed = task.rollout(best + 1e-4 * rng.standard_normal((50, 1, 1, 5))).costs.sum(-1)
    assert np.all(perturbed > optimum)
    assert 0 < optimum < 1.0


def test_arm_kinematics_and_costs() -> None:
    lengths = np.full(2, 0.5)
    np.testing.assert_allclose(
        end_effector(np.array([np.pi / 2, -np.pi / 2]), lengths), [0.5, 0.5], atol=1e-15
    )
    arm = ViaPointArm(n_joints=10)
    np.testing.assert_allclose(arm.via_position(np.zeros(10)), [1.0, 0.0], atol=1e-15)
    goal = np.zeros(10)
    goal[0] = np.pi / 2
    np.testing.assert_allclose(arm.via_position(goal), [0.0, 1.0], atol=1e-15)
    # zero weights: independently integrated joint angles at 0.3 s, FK by hand
    angles = reference_trajectory(arm.dmp, np.zeros((10, 5)), substeps=50)[30]
    absolute = np.cumsum(angles)
    point = np.array([np.sum(0.1 * np.cos(absolute)), np.sum(0.1 * np.sin(absolute))])
    error = arm.rollout(np.zeros((1, 10, 5))).record["via_error"][0]
    assert error == pytest.approx(np.linalg.norm(point - [0.5, 0.5]), abs=2e-3)
    # joint-weighted acceleration penalty (M + 1 − m) / Σ: the proximal joint weighs 10/55
    arm0 = ViaPointArm(n_joints=10, acceleration_weight=1.0, via_weight=1e-300)
    bump = np.zeros((2, 10, 5))
    bump[0, 0, 2] = bump[1, 9, 2] = 1.0
    extra = arm0.rollout(bump).costs.sum(-1) - arm0.rollout(np.zeros((1, 10, 5))).costs.sum()
    _, _, acc_zero = arm0.dmp.trajectory(np.zeros((10, 5)))
    _, _, acc_bump = arm0.dmp.trajectory(bump)  # (2, N, M)
    change = np.sum(acc_bump**2 - acc_zero**2, axis=-2)  # (2, M)
    np.testing.assert_allclose(extra, [10 / 55 * change[0, 0], 1 / 55 * change[1, 9]], rtol=1e-9)


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="via_time"):
        ViaPoint(via_time=0.9)
    with pytest.raises(ValueError, match="samples"):
        ViaPoint().rollout(np.zeros((3, 2, 5)))
    with pytest.raises(ValueError, match="context"):
        ViaPoint().rollout(np.zeros((3, 1, 5)), context=[0.1, 0.2])
    with pytest.raises(ValueError, match="via_point"):
        ViaPointArm(via_point=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="acceleration_weight"):
        ViaPoint(acceleration_weight=-1.0)
    context_cost = ViaPoint(acceleration_weight=0.0).rollout(np.zeros((1, 1, 5)), context=[0.4])
    assert context_cost.record["via_error"][0] == pytest.approx(
        abs(ViaPoint().dmp.trajectory(np.zeros((1, 5)))[0][30, 0] - 0.4)
    )


def _learn(task: ViaPoint | ViaPointArm, updates: int, seed: int) -> tuple[float, float]:
    opt = pi2cma.PI2CMA(
        task.initial_mean(), 1.0, basis=task.basis, n_samples=10, covar_min=1e-3, rng=seed
    )
    before = float(task.rollout(opt.mean[None]).costs.sum())
    for _ in range(updates):
        samples = opt.ask()
        opt.tell(samples, task.rollout(samples).costs)
    return before, float(task.rollout(opt.mean[None]).costs.sum())


def test_pi2cma_learns_the_1d_via_point() -> None:
    task = ViaPoint()
    before, after = _learn(task, 40, seed=0)
    assert after < 1e-3 * before


def test_pi2cma_learns_the_arm_via_point() -> None:
    task = ViaPointArm()
    before, after = _learn(task, 40, seed=0)
    assert after < 1e-2 * before
