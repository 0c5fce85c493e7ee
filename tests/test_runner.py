"""The session runner: history contract, determinism, session independence."""

from __future__ import annotations

import numpy as np

from pi2cma import PI2CMA
from pi2cma.runner import run_sessions, session_seeds
from pi2cma.tasks.reaching import ReachingArm
from pi2cma.tasks.schedules import paper_reaching_schedule

TASK = ReachingArm()


def make(mean: np.ndarray, seeds: list[np.random.SeedSequence]) -> PI2CMA:
    return PI2CMA(mean, 0.1, basis=TASK.basis, covar_min=0.1, evolution_paths=True, rng=seeds)


def test_history_contract_shapes_and_meaning() -> None:
    history = run_sessions(TASK, make, paper_reaching_schedule(), 3, 12, seed=4)
    assert history["cost"].shape == (3, 12)
    assert history["exploration"].shape == (3, 12, 10)
    assert history["mean"].shape == (3, 12, 10, 3)
    assert history["rollout_costs"].shape == (3, 12, 10)
    assert history["goal"].shape == (12, 2)
    # index 0 is the initial distribution: θ = 0 (stretched arm, cost 1e4 · ‖(1, 0) − g1‖²)
    np.testing.assert_array_equal(history["mean"][:, 0], 0.0)
    np.testing.assert_allclose(history["cost"][:, 0], 1e4 * 1.25)
    np.testing.assert_allclose(history["exploration"][:, 0], 0.1)
    # the recorded cost is the cost of the recorded mean
    again = TASK.rollout(history["mean"][:, 7][:, None], history["goal"][7]).costs.sum(-1)[:, 0]
    np.testing.assert_allclose(history["cost"][:, 7], again, rtol=1e-14)
    assert np.all(np.isfinite(history["rollout_costs"]))


def test_same_seed_same_history_and_different_seed_differs() -> None:
    a = run_sessions(TASK, make, paper_reaching_schedule(), 2, 15, seed=1)
    b = run_sessions(TASK, make, paper_reaching_schedule(), 2, 15, seed=1)
    c = run_sessions(TASK, make, paper_reaching_schedule(), 2, 15, seed=2)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.allclose(a["mean"][:, -1], c["mean"][:, -1])


def test_a_session_does_not_depend_on_its_neighbours() -> None:
    together = run_sessions(TASK, make, paper_reaching_schedule(), 3, 15, seed=9)
    child = session_seeds(9, 3)[2]
    alone_opt = make(np.zeros((1, 10, 3)), [child])
    schedule = paper_reaching_schedule()
    for update in range(15):
        samples = alone_opt.ask()
        np.testing.assert_allclose(
            alone_opt.mean[0], together["mean"][2, update], rtol=1e-10, atol=1e-12
        )
        alone_opt.tell(samples, TASK.rollout(samples, schedule(update)).costs)
