"""Section 5.1 sensitivity analysis, checked against closed-form trigonometry."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2cma.analysis.sensitivity import (
    PAPER_PERTURBATION,
    PAPER_TARGET,
    SensitivityResult,
    SensitivityStudy,
    paper_sensitivity,
    reachable_targets,
    sensitivity,
    sensitivity_order,
)
from pi2cma.tasks.reaching import ReachingArm

ARM = ReachingArm()


def paper_lengths(n_joints: int = 10, ratio: float = 0.6) -> list[float]:
    """l_m = ratio^{m-1} l_1 with Σ l_m = 1, written out independently of the package."""
    raw = [ratio**m for m in range(n_joints)]
    total = sum(raw)
    return [value / total for value in raw]


def closed_form_distance(
    lengths: list[float], joint: int, delta: float, target: tuple[float, float]
) -> float:
    """Stretched arm with joint ``joint`` (0-based) at δ: the links from that joint on rotate
    rigidly about it, so the hand lies on a circle of radius R = Σ_{j >= joint} l_j centred at
    the joint, which sits at (Σ_{j < joint} l_j, 0)."""
    pivot = sum(lengths[:joint])
    radius = sum(lengths[joint:])
    hand_x = pivot + radius * math.cos(delta)
    hand_y = radius * math.sin(delta)
    return math.hypot(hand_x - target[0], hand_y - target[1])


def test_paper_target_closed_form() -> None:
    result = sensitivity(ARM, np.array([PAPER_TARGET]))
    lengths = paper_lengths()
    assert result.default_distance[0] == pytest.approx(math.hypot(1.0, 0.5), abs=1e-12)
    for m in range(10):
        expected = closed_form_distance(lengths, m, math.pi / 10, PAPER_TARGET)
        assert result.perturbed_distance[0, m] == pytest.approx(expected, abs=1e-12)
    # Joint 1: the whole (unit) arm turns by 18° about the base.
    joint1 = math.hypot(math.cos(math.pi / 10), math.sin(math.pi / 10) - 0.5)
    assert result.signed[0, 0] == pytest.approx(math.sqrt(1.25) - joint1, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-1.5, 1.5),
    y=st.floats(-1.5, 1.5),
    delta=st.floats(-3.0, 3.0).filter(lambda d: abs(d) > 1e-3),
    n_joints=st.integers(1, 12),
    ratio=st.floats(0.3, 1.5),
)
def test_every_joint_matches_the_circle(
    x: float, y: float, delta: float, n_joints: int, ratio: float
) -> None:
    arm = ReachingArm(n_joints=n_joints, link_ratio=ratio)
    result = sensitivity(arm, np.array([[x, y]]), perturbation=delta)
    lengths = paper_lengths(n_joints, ratio)
    for m in range(n_joints):
        expected = closed_form_distance(lengths, m, delta, (x, y))
        assert result.perturbed_distance[0, m] == pytest.approx(expected, abs=1e-10)
    assert np.allclose(result.difference, np.abs(result.signed))
    assert result.default_distance[0] == pytest.approx(math.hypot(sum(lengths) - x, y), abs=1e-12)


def test_proximal_joints_matter_more_on_the_paper_target() -> None:
    result = sensitivity(ARM, PAPER_TARGET)  # a single (2,) target is accepted
    assert result.difference.shape == (1, 10)
    assert np.all(np.diff(result.difference[0]) < 0)
    # Bending any joint counter-clockwise brings the hand closer to (0, 0.5): signed > 0.
    assert np.all(result.signed > 0)
    order = sensitivity_order(result)
    assert order.decreasing and order.n_violations == 0
    assert order.order == tuple(range(1, 11))
    assert order.fraction_targets_decreasing == 1.0


def test_order_detects_a_violation() -> None:
    # At the base, turning joint 1 keeps |x| = 1: no change at all, so the order breaks.
    result = sensitivity(ARM, np.array([[0.0, 0.0]]))
    assert result.difference[0, 0] == pytest.approx(0.0, abs=1e-12)
    order = sensitivity_order(result)
    assert not order.decreasing
    assert order.n_violations >= 1
    assert order.fraction_targets_decreasing == 0.0
    assert order.order[-1] == 1  # joint 1 has the smallest response


def test_grid_targets_are_reachable_and_deterministic() -> None:
    targets = reachable_targets(ARM, 5, 16)
    assert targets.shape == (80, 2)
    radii = np.linalg.norm(targets, axis=1)
    assert np.all(radii < ARM.lengths.sum())
    assert np.all(radii > 0)
    assert np.allclose(np.unique(np.round(radii, 12)), [0.1, 0.3, 0.5, 0.7, 0.9])
    assert len(np.unique(np.round(targets, 12), axis=0)) == 80
    assert np.array_equal(targets, reachable_targets(ARM, 5, 16))
    assert np.any(np.all(np.isclose(targets, PAPER_TARGET, atol=1e-12), axis=1))


def test_grid_mean_decreases_proximal_to_distal() -> None:
    study = paper_sensitivity()
    order = sensitivity_order(study.grid)
    assert order.decreasing
    assert order.per_joint.shape == (10,)
    assert 0.5 < order.fraction_targets_decreasing < 1.0  # near-base targets break the order


def test_postures_and_shapes() -> None:
    result = sensitivity(ARM, reachable_targets(ARM, 2, 3))
    assert isinstance(result, SensitivityResult)
    assert result.perturbation == PAPER_PERTURBATION
    assert result.n_targets == 6 and result.n_joints == 10
    assert result.default_posture.shape == (11, 2)
    assert result.perturbed_postures.shape == (10, 11, 2)
    assert result.default_distance.shape == (6,)
    assert result.perturbed_distance.shape == (6, 10)
    assert np.allclose(result.default_posture[:, 1], 0.0)
    assert np.allclose(result.default_posture[:, 0], np.concatenate([[0], np.cumsum(ARM.lengths)]))
    for m in range(10):
        # Points up to joint m (base = index 0) stay where the stretched arm has them.
        assert np.allclose(result.perturbed_postures[m, : m + 1], result.default_posture[: m + 1])
        assert not np.allclose(result.perturbed_postures[m, -1], result.default_posture[-1])


def test_to_dict_is_json() -> None:
    study = paper_sensitivity(n_radii=2, n_angles=4)
    data = json.loads(json.dumps(study.to_dict()))
    assert data["paper_target"]["targets"] == [[0.0, 0.5]]
    assert len(data["grid"]["abs_difference"]) == 8
    assert data["paper_target_order"]["decreasing"] is True
    assert data["paper_target"]["perturbation_rad"] == pytest.approx(math.pi / 10)


@pytest.mark.parametrize(
    ("targets", "match"),
    [
        (np.zeros(3), "targets"),
        (np.zeros((2, 3)), "targets"),
        (np.zeros((0, 2)), "targets"),
        (np.array([[np.nan, 0.0]]), "targets"),
    ],
)
def test_bad_targets(targets: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        sensitivity(ARM, targets)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="perturbation"):
        sensitivity(ARM, PAPER_TARGET, perturbation=0.0)
    with pytest.raises(ValueError, match="perturbation"):
        sensitivity(ARM, PAPER_TARGET, perturbation=float("inf"))
    with pytest.raises(TypeError, match="task"):
        sensitivity("arm", PAPER_TARGET)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_radii"):
        reachable_targets(ARM, 0, 4)
    with pytest.raises(ValueError, match="n_angles"):
        reachable_targets(ARM, 3, 2.5)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="result"):
        sensitivity_order({"difference": [1, 2]})  # type: ignore[arg-type]


def test_unreachable_inner_disc_is_refused() -> None:
    # ratio 0.2: l1 ≈ 0.8 > the rest ≈ 0.2, so targets closer than ≈ 0.6 m are unreachable.
    arm = ReachingArm(n_joints=4, link_ratio=0.2)
    with pytest.raises(ValueError, match="unreachable"):
        reachable_targets(arm, 5, 4)


def test_study_from_one_stacked_result() -> None:
    grid = reachable_targets(ARM, 2, 4)
    stacked = sensitivity(ARM, np.vstack([grid[:3], [PAPER_TARGET], grid[3:]]))
    study = SensitivityStudy.from_result(stacked)
    assert np.allclose(study.paper.targets, [PAPER_TARGET])
    assert np.allclose(study.paper.difference, sensitivity(ARM, PAPER_TARGET).difference)
    assert np.allclose(study.grid.targets, grid)
    assert np.allclose(study.grid.perturbed_distance, sensitivity(ARM, grid).perturbed_distance)
    # No row equals the reference: row 0 stands in for it.
    fallback = SensitivityStudy.from_result(sensitivity(ARM, grid))
    assert np.allclose(fallback.paper.targets, grid[:1]) and fallback.grid.n_targets == 7
    with pytest.raises(ValueError, match="rows"):
        stacked.subset([])


def test_order_is_truthy_when_decreasing() -> None:
    assert bool(sensitivity_order(sensitivity(ARM, PAPER_TARGET)))
    assert not bool(sensitivity_order(sensitivity(ARM, [0.0, 0.0])))
