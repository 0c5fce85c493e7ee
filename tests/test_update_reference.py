"""The vectorised ``pi2cma.update`` against the loop twin ``reference_update``, and a hand-worked
K = 3, N = 2, B = 2 example whose numbers are computed by hand in the comments."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2cma import UpdateConfig, update
from pi2cma.core.paths import PathState
from pi2cma.core.reference import probabilities_of, reference_bound, reference_update

TOL = 1e-12


def _problem(seed: int, n_samples: int, n_steps: int, n_dims: int, n_params: int,
             n_sessions: int | None) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    batch = () if n_sessions is None else (n_sessions,)
    basis = rng.random((n_steps, n_params)) + 0.05
    mean = rng.normal(size=(*batch, n_dims, n_params))
    factor = rng.normal(size=(*batch, n_dims, n_params, n_params))
    covar = factor @ np.swapaxes(factor, -1, -2) + 0.05 * np.eye(n_params)
    samples = mean[..., None, :, :] + rng.normal(size=(*batch, n_samples, n_dims, n_params))
    costs = rng.exponential(size=(*batch, n_samples, n_steps))
    if rng.random() < 0.2:  # ties in the costs (rank weightings break them by index)
        costs[..., 1, :] = costs[..., 0, :]
    return {"mean": mean, "covar": covar, "samples": samples, "costs": costs, "basis": basis}


def _assert_matches(problem: dict[str, np.ndarray], config: UpdateConfig,
                    episodic_vector: bool = False, n_updates: int = 1) -> None:
    """Run ``n_updates`` chained updates both ways (same samples/costs) and compare each."""
    mean, covar = problem["mean"], problem["covar"]
    costs = problem["costs"].sum(axis=-1) if episodic_vector else problem["costs"]
    samples, basis = problem["samples"], problem["basis"]
    batched = mean.ndim == 3
    paths = None
    ref_mean, ref_covar = mean, covar
    ref_paths: list[PathState | None] = [None] * (mean.shape[0] if batched else 1)
    for _ in range(n_updates):
        new_mean, new_covar, info = update(mean, covar, samples, costs, basis, config, paths)
        sessions = range(mean.shape[0]) if batched else [None]
        for s in sessions:
            pick = (lambda a: a) if s is None else (lambda a, s=s: a[s])
            ref = reference_update(pick(ref_mean), pick(ref_covar), pick(samples), pick(costs),
                                   basis, config, ref_paths[0 if s is None else s])
            scale = max(1.0, float(np.abs(ref.covar).max()))
            np.testing.assert_allclose(pick(new_mean), ref.mean, rtol=0, atol=TOL)
            np.testing.assert_allclose(pick(new_covar), ref.covar, rtol=0, atol=TOL * scale)
            np.testing.assert_allclose(
                pick(info.probabilities), ref.probabilities, rtol=0, atol=TOL
            )
            ref_paths[0 if s is None else s] = ref.paths
            if config.evolution_paths and config.covar_update == "adapt":
                assert info.paths is not None and ref.paths is not None
                np.testing.assert_allclose(pick(info.paths.sigma), ref.paths.sigma, atol=TOL)
                np.testing.assert_allclose(pick(info.paths.path_c), ref.paths.path_c, atol=TOL)
                np.testing.assert_allclose(
                    pick(info.paths.path_sigma), ref.paths.path_sigma, atol=TOL
                )
        if np.linalg.eigvalsh(new_covar).min() <= 1e-9 * max(1.0, np.abs(new_covar).max()):
            break  # unbounded estimate from K < B samples is singular: cannot continue
        mean, covar, paths = new_mean, new_covar, info.paths
        ref_mean, ref_covar = new_mean, new_covar  # continue from the same point


CATEGORICAL = list(itertools.product(
    ["pi2", "cma-es", "cem"],
    ["covar", "identity", "none"],
    ["per_step", "after_averaging"],
    ["linear", "activation"],
    ["adapt", "fixed", "decay"],
    [False, True],  # episodic
    [False, True],  # evolution paths
))
BOUND_PATTERNS = [
    {"covar_min": 0.3},
    {"covar_min": 0.2, "covar_max": 2.0},
    {"covar_min_relative": 0.3, "diagonal": True},
    {"covar_max": 1.5, "learning_rate": 0.4},
    {},
    {"covar_min": 0.5, "covar_min_relative": 0.1, "learning_rate": 0.7, "covar_center": "new"},
]


@pytest.mark.parametrize("index", range(len(CATEGORICAL)))
def test_every_option_combination_matches_loop_twin(index: int) -> None:
    weighting, projection, bound, temporal, covar_update, episodic, paths = CATEGORICAL[index]
    config = UpdateConfig(
        weighting=weighting, projection=projection, bound=bound, temporal=temporal,
        covar_update=covar_update, episodic=episodic, evolution_paths=paths,
        **BOUND_PATTERNS[index % len(BOUND_PATTERNS)],  # type: ignore[arg-type]
    )
    problem = _problem(index, n_samples=5, n_steps=4, n_dims=2, n_params=3, n_sessions=None)
    _assert_matches(problem, config, n_updates=2 if paths else 1)


OPTIONAL_FLOAT = st.one_of(st.none(), st.floats(0.05, 1.0))


@st.composite
def configs(draw: st.DrawFn) -> UpdateConfig:
    weighting = draw(st.sampled_from(["pi2", "cma-es", "cem"]))
    eliteness = draw(st.one_of(st.none(), st.floats(1.0, 20.0)))
    covar_min = draw(OPTIONAL_FLOAT)
    covar_max = draw(st.one_of(st.none(), st.floats(1.0, 5.0)))
    return UpdateConfig(
        weighting=weighting,
        eliteness=eliteness,
        projection=draw(st.sampled_from(["covar", "identity", "none"])),
        bound=draw(st.sampled_from(["per_step", "after_averaging"])),
        temporal=draw(st.sampled_from(["linear", "activation"])),
        covar_update=draw(st.sampled_from(["adapt", "adapt", "fixed", "decay"])),
        decay=draw(st.floats(0.5, 1.0)),
        covar_min=covar_min,
        covar_max=covar_max,
        covar_min_relative=draw(st.one_of(st.none(), st.floats(0.01, 1.0))),
        diagonal=draw(st.booleans()),
        learning_rate=draw(st.sampled_from([1.0, 0.5, 0.1])),
        evolution_paths=draw(st.booleans()),
        episodic=draw(st.booleans()),
        covar_center=draw(st.sampled_from(["old", "new"])),
    )


@settings(max_examples=150, deadline=None)
@given(
    config=configs(),
    seed=st.integers(0, 2**32 - 1),
    n_samples=st.integers(2, 6),
    n_steps=st.integers(1, 5),
    n_dims=st.integers(1, 3),
    n_params=st.integers(1, 4),
    n_sessions=st.sampled_from([None, 1, 3]),
    episodic_vector=st.booleans(),
)
def test_random_updates_match_loop_twin(
    config: UpdateConfig, seed: int, n_samples: int, n_steps: int, n_dims: int, n_params: int,
    n_sessions: int | None, episodic_vector: bool,
) -> None:
    problem = _problem(seed, n_samples, n_steps, n_dims, n_params, n_sessions)
    _assert_matches(problem, config, episodic_vector=episodic_vector, n_updates=2)


def test_loop_twin_catches_a_wrong_update() -> None:
    """The comparison is sensitive: a different option gives a different answer."""
    problem = _problem(1, 5, 4, 2, 3, None)
    base = UpdateConfig(covar_min=0.3)
    ref = reference_update(problem["mean"], problem["covar"], problem["samples"],
                           problem["costs"], problem["basis"], base)
    for changed in (base.replace(bound="after_averaging"), base.replace(projection="identity"),
                    base.replace(temporal="activation"), base.replace(eliteness=5.0)):
        mean, covar, _ = update(problem["mean"], problem["covar"], problem["samples"],
                                problem["costs"], problem["basis"], changed)
        assert max(np.abs(mean - ref.mean).max(), np.abs(covar - ref.covar).max()) > 1e-6


# ------------------------------------------------------------------------ hand-worked example
# K = 3 samples, N = 2 time steps, M = 1 dimension, B = 2 parameters.
#   θ_μ = (0, 0), Σ = diag(2, 1), basis g_0 = (½, ½), g_1 = (0, 1).
#   ε_1 = (1, 0), ε_2 = (0, 1), ε_3 = (−1, 1)       (samples = mean + ε)
#   immediate costs r_1 = (1, 0), r_2 = (0, 1), r_3 = (0, 2)  (terminal cost in the last step)
#   eliteness h = ln 4, so that exp(−h · ½) = ½ and exp(−h) = ¼.
#
# Cost-to-go S_k,i = Σ_{j ≥ i} r_k,j:  S_·0 = (1, 1, 2),  S_·1 = (0, 1, 2).
# Normalised (S − min)/(max − min):   i = 0: (0, 0, 1)  → E = (1, 1, ¼),  ΣE = 9/4
#                                     i = 1: (0, ½, 1)  → E = (1, ½, ¼),  ΣE = 7/4
#   P_·0 = (4/9, 4/9, 1/9),  P_·1 = (4/7, 2/7, 1/7).
# Temporal weights T_i = (N − i)/Σ(N − j): T = (2/3, 1/3).
#
# Mean, projection "covar": M_i ε = Σ g (gᵀ ε) / (gᵀ Σ g)   (scale of g cancels; use g_0 = (1, 1))
#   i = 0: Σ_k P ε_k = 4/9 (1,0) + 4/9 (0,1) + 1/9 (−1,1) = (1/3, 5/9);  Σ g_0 = (2, 1),
#          gᵀ Σ g = 3, gᵀ(1/3, 5/9) = 8/9  →  δθ_0 = (2, 1) · 8/27 = (16/27, 8/27)
#   i = 1: Σ_k P ε_k = 4/7 (1,0) + 2/7 (0,1) + 1/7 (−1,1) = (3/7, 3/7);  Σ g_1 = (0, 1),
#          gᵀ Σ g = 1  →  δθ_1 = (0, 3/7)
#   linear:     θ_new = ⅔ (16/27, 8/27) + ⅓ (0, 3/7) = (32/81, 16/81 + 1/7) = (32/81, 193/567)
#   activation: w_{i,b} ∝ (N − i) g_{i,b}: b = 0: (2·½, 1·0) → (1, 0); b = 1: (2·½, 1·1) → (½, ½)
#               θ_new = (16/27, ½ · 8/27 + ½ · 3/7) = (16/27, 137/378)
#
# Covariance: ε_1ε_1ᵀ = [[1,0],[0,0]], ε_2ε_2ᵀ = [[0,0],[0,1]], ε_3ε_3ᵀ = [[1,−1],[−1,1]]
#   Σ_0 = [[5/9, −1/9], [−1/9, 5/9]],   Σ_1 = [[5/7, −1/7], [−1/7, 3/7]]
#   unbounded: Σ_new = ⅔ Σ_0 + ⅓ Σ_1 = [[115, −23], [−23, 97]] / 189
#
# Per-step boundcovar with λ_min = ½:
#   Σ_0 has eigenvalues 5/9 ∓ 1/9 = 4/9 (vector (1,1)/√2) and 2/3 (vector (1,−1)/√2);
#   4/9 → ½ adds (½ − 4/9) · ½ [[1,1],[1,1]] = [[1,1],[1,1]]/36:  Σ_0' = [[7/12, −1/12], [·, 7/12]]
#   Σ_1: trace 8/7, det 2/7 → eigenvalues (4 ∓ √2)/7 ≈ 0.3694, 0.7735; the small one has
#   eigenvector v = (1, 1 + √2), |v|² = 4 + 2√2; it rises by ½ − (4 − √2)/7 = (2√2 − 1)/14:
#   α = (2√2 − 1) / (14 (4 + 2√2)) = (5√2 − 6)/56, α(1 + √2) = (4 − √2)/56,
#   α(3 + 2√2) = (2 + 3√2)/56, so Σ_1' = [[34 + 5√2, −4 − √2], [·, 26 + 3√2]] / 56
#   (trace (15 + 2√2)/14 = ½ + (4 + √2)/7 ✓).
#   Σ_new = ⅔ Σ_0' + ⅓ Σ_1' = [[7/18 + (34 + 5√2)/168, −1/18 − (4 + √2)/168],
#                              [·, 7/18 + (26 + 3√2)/168]]
#
# Episodic (total costs (1, 1, 2) → P = (4/9, 4/9, 1/9)):
#   θ_new = (1/3, 5/9);  Σ around the old mean = Σ_0 = [[5/9, −1/9], [−1/9, 5/9]];
#   around the new mean ("cem" centre) = Σ_0 − δδᵀ = [[5/9 − 1/9, −1/9 − 5/27], [·, 5/9 − 25/81]]
#   = [[4/9, −8/27], [−8/27, 20/81]].
R2 = math.sqrt(2.0)
HAND = {
    "mean": np.zeros((1, 2)),
    "covar": np.diag([2.0, 1.0])[None],
    "samples": np.array([[[1.0, 0.0]], [[0.0, 1.0]], [[-1.0, 1.0]]]),
    "costs": np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 2.0]]),
    "basis": np.array([[0.5, 0.5], [0.0, 1.0]]),
}
H = math.log(4.0)


def _hand(config: UpdateConfig, costs: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    c = HAND["costs"] if costs is None else costs
    mean, covar, info = update(HAND["mean"], HAND["covar"], HAND["samples"], c, HAND["basis"],
                               config)
    return mean[0], covar[0], info.probabilities


def test_hand_worked_probabilities_and_unbounded_update() -> None:
    mean, covar, probabilities = _hand(UpdateConfig(eliteness=H))
    np.testing.assert_allclose(probabilities[:, 0], [4 / 9, 4 / 9, 1 / 9], atol=1e-15)
    np.testing.assert_allclose(probabilities[:, 1], [4 / 7, 2 / 7, 1 / 7], atol=1e-15)
    np.testing.assert_allclose(mean, [32 / 81, 193 / 567], atol=1e-15)
    np.testing.assert_allclose(covar, np.array([[115, -23], [-23, 97]]) / 189, atol=1e-15)


def test_hand_worked_activation_temporal_weights() -> None:
    mean, _, _ = _hand(UpdateConfig(eliteness=H, temporal="activation"))
    np.testing.assert_allclose(mean, [16 / 27, 137 / 378], atol=1e-15)


def test_hand_worked_per_step_bound() -> None:
    _, covar, _ = _hand(UpdateConfig(eliteness=H, covar_min=0.5))
    expected = np.array([
        [7 / 18 + (34 + 5 * R2) / 168, -1 / 18 - (4 + R2) / 168],
        [-1 / 18 - (4 + R2) / 168, 7 / 18 + (26 + 3 * R2) / 168],
    ])
    np.testing.assert_allclose(covar, expected, atol=1e-14)
    # bounding after averaging gives a different matrix (eigenvalue exactly ½)
    _, after, _ = _hand(UpdateConfig(eliteness=H, covar_min=0.5, bound="after_averaging"))
    assert np.abs(after - expected).max() > 1e-3
    assert np.linalg.eigvalsh(after)[0] == pytest.approx(0.5, abs=1e-14)


def test_hand_worked_episodic_update() -> None:
    totals = HAND["costs"].sum(axis=1)
    mean, covar, probabilities = _hand(UpdateConfig(eliteness=H), totals)
    np.testing.assert_allclose(probabilities, [4 / 9, 4 / 9, 1 / 9], atol=1e-15)
    np.testing.assert_allclose(mean, [1 / 3, 5 / 9], atol=1e-15)
    np.testing.assert_allclose(covar, [[5 / 9, -1 / 9], [-1 / 9, 5 / 9]], atol=1e-15)
    _, covar_new, _ = _hand(UpdateConfig(eliteness=H, covar_center="new"), totals)
    np.testing.assert_allclose(covar_new, [[4 / 9, -8 / 27], [-8 / 27, 20 / 81]], atol=1e-15)


def test_hand_worked_learning_rate_and_fixed() -> None:
    # η = ¼: Σ = ¾ diag(2, 1) + ¼ [[115, −23], [−23, 97]]/189
    _, covar, _ = _hand(UpdateConfig(eliteness=H, learning_rate=0.25))
    expected = 0.75 * np.diag([2.0, 1.0]) + 0.25 * np.array([[115, -23], [-23, 97]]) / 189
    np.testing.assert_allclose(covar, expected, atol=1e-15)
    _, fixed, _ = _hand(UpdateConfig(eliteness=H, covar_update="fixed"))
    np.testing.assert_array_equal(fixed, np.diag([2.0, 1.0]))
    _, decayed, _ = _hand(UpdateConfig(eliteness=H, covar_update="decay", decay=0.5))
    np.testing.assert_allclose(decayed, np.diag([0.5, 0.25]), atol=1e-15)


def test_hand_worked_loop_twin_agrees() -> None:
    ref = reference_update(HAND["mean"], HAND["covar"], HAND["samples"], HAND["costs"],
                           HAND["basis"], UpdateConfig(eliteness=H))
    np.testing.assert_allclose(ref.mean[0], [32 / 81, 193 / 567], atol=1e-15)


def test_reference_rank_weights_by_hand() -> None:
    # cma-es, μ = 2 of K = 4: w ∝ (ln 2.5 − ln 1, ln 2.5 − ln 2) = (0.91629, 0.22314)
    w1, w2 = math.log(2.5), math.log(2.5) - math.log(2.0)
    probs = probabilities_of([3.0, 1.0, 4.0, 2.0], "cma-es", 2.0)
    np.testing.assert_allclose(probs, [0.0, w1 / (w1 + w2), 0.0, w2 / (w1 + w2)], atol=1e-15)
    assert probabilities_of([3.0, 1.0, 1.0, 2.0], "cem", 2.0) == [0.0, 0.5, 0.5, 0.0]
    assert probabilities_of([5.0, 5.0, 5.0], "pi2", 10.0) == [1 / 3, 1 / 3, 1 / 3]


def test_reference_bound_by_hand() -> None:
    # [[2, 1], [1, 2]] has eigenvalues 1 (vector (1,−1)/√2) and 3 ((1,1)/√2); clamping into
    # [1.5, 2.5] gives 1.5·½[[1,−1],[−1,1]] + 2.5·½[[1,1],[1,1]] = [[2, 0.5], [0.5, 2]]
    out = reference_bound(np.array([[2.0, 1.0], [1.0, 2.0]]),
                          UpdateConfig(covar_min=1.5, covar_max=2.5))
    np.testing.assert_allclose(out, [[2.0, 0.5], [0.5, 2.0]], atol=1e-15)
