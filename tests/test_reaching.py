"""The planar reaching arm and its costs against closed-form cases (Appendix B)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pi2cma.policies.basis import BasisPolicy, normalized_gaussian_basis
from pi2cma.tasks.reaching import ReachingArm, end_effector, forward_kinematics, link_lengths
from pi2cma.tasks.schedules import GOAL_1, GOAL_2, constant, paper_reaching_schedule, switch


def test_link_lengths_ratio_and_total() -> None:
    lengths = link_lengths(10)
    assert lengths.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(lengths[1:] / lengths[:-1], 0.6)
    assert lengths[0] == pytest.approx(0.4 / (1 - 0.6**10))


def test_forward_kinematics_closed_form() -> None:
    lengths = link_lengths(10)
    stretched = end_effector(np.zeros(10), lengths)
    np.testing.assert_allclose(stretched, [1.0, 0.0], atol=1e-15)
    up = np.zeros(10)
    up[0] = math.pi / 2
    np.testing.assert_allclose(end_effector(up, lengths), [0.0, 1.0], atol=1e-15)
    # elbow: first joint stays, second joint turns the rest of the arm by 90°
    bent = np.zeros(10)
    bent[1] = math.pi / 2
    rest = lengths[1:].sum()
    np.testing.assert_allclose(end_effector(bent, lengths), [lengths[0], rest], atol=1e-15)
    points = forward_kinematics(bent, lengths)
    assert points.shape == (11, 2)
    np.testing.assert_allclose(points[0], [0, 0])
    np.testing.assert_allclose(points[-1], end_effector(bent, lengths), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), lengths)


def test_basis_is_normalised_and_centred() -> None:
    policy = BasisPolicy()
    basis = policy.basis
    assert basis.shape == (50, 3)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0)
    np.testing.assert_allclose(policy.centers, [0.0, 0.25, 0.5])
    # at t = 0 the first kernel dominates: Ψ_1 = 1, Ψ_2 = exp(-25)
    expected = np.array([1.0, math.exp(-25.0), math.exp(-100.0)])
    np.testing.assert_allclose(basis[0], expected / expected.sum(), rtol=1e-12)
    with pytest.raises(ValueError, match="width"):
        normalized_gaussian_basis(policy.times, policy.centers, 0.0)


def test_constant_acceleration_integrates_in_closed_form() -> None:
    policy = BasisPolicy()
    accelerations = np.full(policy.n_steps, 2.0)  # θ = (2, 2, 2) gives q̈ = 2 everywhere
    velocity, position = policy.integrate(accelerations)
    n, dt = policy.n_steps, policy.dt
    assert velocity[-1] == pytest.approx(2.0 * n * dt)
    # semi-implicit Euler: q_N = a dt² N (N + 1) / 2
    assert position[-1] == pytest.approx(2.0 * dt**2 * n * (n + 1) / 2)
    assert policy.final_positions(np.full(3, 2.0)) == pytest.approx(position[-1])


def test_costs_of_eq3_and_eq4_by_hand() -> None:
    task = ReachingArm()
    theta = np.zeros((1, 10, 3))
    theta[0, 0] = 1.0  # constant acceleration 1 rad/s² on joint 1 only
    costs = task.rollout(theta, GOAL_1).costs
    assert costs.shape == (1, 50)
    weight_joint1 = 10 / 55
    np.testing.assert_allclose(costs[0, :-1], 1e-5 * weight_joint1, rtol=1e-12)
    q1 = 0.01**2 * 50 * 51 / 2
    x = np.array([math.cos(q1), math.sin(q1)])
    phi = 1e4 * np.sum((x - np.array(GOAL_1)) ** 2) + q1
    assert costs[0, -1] == pytest.approx(1e-5 * weight_joint1 + phi, rel=1e-12)


def test_comfort_max_versus_max_abs() -> None:
    angles = np.array([-0.3, 0.1] + [0.0] * 8)
    assert ReachingArm(comfort="max").comfort_cost(angles) == pytest.approx(0.1)
    assert ReachingArm(comfort="max_abs").comfort_cost(angles) == pytest.approx(0.3)


def test_rollout_is_vectorised_over_sessions_and_samples() -> None:
    task = ReachingArm()
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(2, 4, 10, 3))
    goals = np.array([GOAL_1, GOAL_2])
    batched = task.rollout(samples, goals).costs
    for s in range(2):
        for k in range(4):
            single = task.rollout(samples[s, k][None], goals[s]).costs[0]
            np.testing.assert_allclose(batched[s, k], single, rtol=1e-14)


def test_rollout_rejects_bad_shapes() -> None:
    task = ReachingArm()
    with pytest.raises(ValueError, match=r"samples must have shape \(\.\.\., M, B\)"):
        task.rollout(np.zeros((4, 10, 2)), GOAL_1)
    with pytest.raises(ValueError, match="goal"):
        task.rollout(np.zeros((4, 10, 3)), (0.0, 0.5, 1.0))


def test_paper_schedule_values() -> None:
    schedule = paper_reaching_schedule()
    np.testing.assert_allclose(schedule(0), GOAL_1)
    np.testing.assert_allclose(schedule(149), GOAL_1)
    np.testing.assert_allclose(schedule(150), GOAL_2)
    np.testing.assert_allclose(schedule(199), GOAL_2)
    np.testing.assert_allclose(schedule(200), GOAL_2)  # the sinusoid starts at g2 ...
    y = 0.375 - 0.125 * math.cos(3 * math.pi * 25 / 50)
    np.testing.assert_allclose(schedule(225), [0.0, y])
    np.testing.assert_allclose(schedule(250), GOAL_1)  # ... and ends at g1
    np.testing.assert_allclose(schedule(299), GOAL_1)
    assert schedule.values(300).shape == (300, 2)


def test_simple_schedules_and_round_trip() -> None:
    np.testing.assert_allclose(constant((1.0, 2.0))(7), [1.0, 2.0])
    abrupt = switch((0.0, 0.5), (0.0, 0.25), at=10)
    np.testing.assert_allclose(abrupt(9), [0.0, 0.5])
    np.testing.assert_allclose(abrupt(10), [0.0, 0.25])
    schedule = paper_reaching_schedule()
    again = type(schedule).from_dict(schedule.to_dict())
    np.testing.assert_array_equal(again.values(300), schedule.values(300))
    with pytest.raises(ValueError, match="starts"):
        type(schedule)("goal", (1,), schedule.pieces[:1])
