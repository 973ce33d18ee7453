"""GMM / GMR dynamics (thesis eq. 4.2-4.7), stabilisation, Binary Merging and BIC."""

import json

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from hoap_drake.errors import ConfigError, DataError, SimulationError
from hoap_drake.learning.door import gmm_selection as gs
from hoap_drake.learning.door import gmr
from hoap_drake.learning.door.plan import STATE_NAMES


def _random_spd(rng, n, scale=1.0):
    M = rng.normal(size=(n, n))
    return scale * (M @ M.T + n * np.eye(n))


def _random_model(rng, K=3, d=2):
    means = rng.normal(0.0, 1.0, (K, 2 * d))
    covs = np.stack([_random_spd(rng, 2 * d, 0.2) for _ in range(K)])
    w = rng.random(K) + 0.2
    return gmr.GmrDynamics(w / w.sum(), means, covs, tuple(range(d)))


def _approach_trials(seed, n_trials=12, n=90, noise=0.002):
    """Test-own synthetic 'approach': the COM walks ~2 m towards the door along a bent path and
    turns; the hand rides along. xi has the 6 door.plan columns, frame D."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_trials):
        T = rng.uniform(2.5, 3.5)
        t = np.linspace(0.0, T, n)
        s = t / T
        u = 10 * s**3 - 15 * s**4 + 6 * s**5
        start = np.array([0.6, 2.6, -np.pi / 2 + 0.35]) + rng.normal(0, [0.08, 0.08, 0.05])
        goal = np.array([0.75, 0.55, -np.pi / 2]) + rng.normal(0, [0.03, 0.03, 0.03])
        com = start + u[:, None] * (goal - start)
        com[:, 0] += 0.25 * np.sin(np.pi * u)            # the bend
        hand = com[:, :2] + np.array([0.2, -0.1])
        xi = np.column_stack([com, hand, np.full(n, 0.8)])
        xi = xi + rng.normal(0.0, noise, xi.shape)
        out.append((t, xi, np.gradient(xi, t, axis=0)))
    return out


def _linear_trials(A, seed, n_trials=8, n=200, dt=0.05):
    """Exact samples of x_dot = A x (matrix exponential) over 10 s (|x| decays to ~1e-4 of its
    start, so each trial's own end is the attractor), shifted to random goals."""
    from scipy.linalg import expm

    rng = np.random.default_rng(seed)
    d = A.shape[0]
    Phi = expm(A * dt)
    out = []
    for _ in range(n_trials):
        x = np.empty((n, d))
        x[0] = rng.uniform(-1, 1, d)
        for i in range(1, n):
            x[i] = Phi @ x[i - 1]
        goal = rng.normal(0, 1, d)
        t = dt * np.arange(n)
        out.append((t, x + goal, x @ A.T))
    return out


# ---------------------------------------------------------------- GMR against references
def test_single_gaussian_gmr_is_the_linear_regression_of_velocity_on_state():
    data = _approach_trials(0)
    model = gmr.fit_gmr(data, (0, 1, 2), 1, seed=0, stable=False)
    trials, _, _ = gmr.behaviour_data(data, (0, 1, 2))
    X = np.concatenate([x for x, _, _ in trials])
    V = np.concatenate([v for _, v, _ in trials])
    design = np.column_stack([X, np.ones(len(X))])
    coef, *_ = np.linalg.lstsq(design, V, rcond=None)
    q = np.random.default_rng(1).uniform(X.min(0), X.max(0), (20, 3))
    ref = np.column_stack([q, np.ones(20)]) @ coef
    # only sklearn's reg_covar (1e-6 on the diagonal) separates the two
    np.testing.assert_allclose(model.predict(q), ref, rtol=0, atol=2e-4 * np.abs(ref).max())


def test_gmr_matches_a_direct_bayes_computation_with_scipy():
    rng = np.random.default_rng(3)
    model = _random_model(rng, K=3, d=2)
    pts = rng.normal(0.0, 1.0, (6, 2))
    d = 2
    dens = np.array([[model.priors[k] * multivariate_normal(model.means[k, :d],
                                                            model.covariances[k, :d, :d]).pdf(p)
                      for k in range(3)] for p in pts])
    h_ref = dens / dens.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(model.responsibilities(pts), h_ref, rtol=1e-10)
    cond = []
    for p in pts:
        m = 0.0
        for k in range(3):
            S = model.covariances[k]
            mk = model.means[k, d:] + S[d:, :d] @ np.linalg.solve(S[:d, :d], p - model.means[k, :d])
            m = m + h_ref[len(cond), k] * mk
        cond.append(m)
    np.testing.assert_allclose(model.predict(pts), np.array(cond), rtol=1e-10, atol=1e-12)
    # single query = the batch's row; responsibilities sum to 1
    np.testing.assert_allclose(model.predict(pts[2]), model.predict(pts)[2])
    np.testing.assert_allclose(model.responsibilities(pts).sum(axis=1), 1.0)


def test_far_apart_components_give_each_its_own_conditional_mean_and_covariance():
    rng = np.random.default_rng(5)
    d = 2
    covs = np.stack([_random_spd(rng, 4, 0.05), _random_spd(rng, 4, 0.05)])
    means = np.array([[0.0, 0.0, 0.3, -0.2], [50.0, 50.0, -1.0, 2.0]])
    model = gmr.GmrDynamics([0.4, 0.6], means, covs, (0, 1))
    for k, p in ((0, np.array([0.1, -0.2])), (1, np.array([50.2, 49.9]))):
        S = covs[k]
        ref = means[k, d:] + S[d:, :d] @ np.linalg.solve(S[:d, :d], p - means[k, :d])
        f, cov = model.predict(p, return_cov=True)
        np.testing.assert_allclose(f, ref, rtol=1e-9)
        # Schur complement, computed independently as the inverse of the precision's vv block
        np.testing.assert_allclose(cov, np.linalg.inv(np.linalg.inv(S)[d:, d:]), rtol=1e-7)


def test_far_queries_keep_finite_weights():
    model = _random_model(np.random.default_rng(8))
    f = model.predict(np.array([[1e3, -1e3], [0.0, 1e4]]))
    assert np.all(np.isfinite(f))


# ---------------------------------------------------------------- stability
def test_projection_lands_in_the_stable_set_and_keeps_stable_matrices():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(5, 3, 3)) * 2.0
    P = gmr._project_stable(A, 0.1)
    sym = 0.5 * (P + np.swapaxes(P, 1, 2))
    assert np.all(np.linalg.eigvalsh(sym) <= -0.1 + 1e-12)
    np.testing.assert_allclose(P - np.swapaxes(P, 1, 2), A - np.swapaxes(A, 1, 2))
    np.testing.assert_allclose(gmr._project_stable(P, 0.1), P, atol=1e-12)


def test_stabilised_fit_recovers_a_known_stable_linear_system():
    A_true = np.array([[-1.2, 0.8], [-0.8, -0.6]])    # sym part eigenvalues -0.6, -1.2
    data = _linear_trials(A_true, seed=4)
    for K in (1, 3):
        model = gmr.fit_gmr(data, (0, 1), K, seed=0, stable=True, stability_margin=0.05)
        assert model.is_stable()
        A, b = model.gains()
        np.testing.assert_allclose(b, 0.0, atol=1e-12)
        x = np.random.default_rng(0).uniform(-1, 1, (30, 2))
        np.testing.assert_allclose(model.predict(x), x @ A_true.T, atol=2e-3)


def test_unstable_model_fails_to_reproduce_with_a_clear_error():
    # one component with A = +0.5 I: the origin repels
    S = np.block([[np.eye(2), 0.5 * np.eye(2)], [0.5 * np.eye(2), 0.26 * np.eye(2)]])
    model = gmr.GmrDynamics([1.0], np.zeros((1, 4)), S[None], (0, 1))
    assert not model.is_stable()
    with pytest.raises(SimulationError, match="did not come within"):
        model.reproduce([0.3, 0.1], [0.0, 0.0], dt=0.05, t_max=2.0, tol=0.01)


# ---------------------------------------------------------------- BM and BIC
@pytest.fixture(scope="module")
def approach():
    return _approach_trials(0)


@pytest.fixture(scope="module")
def bm_model(approach):
    return gs.fit_behaviour_dynamics(approach, ("x_com", "y_com", "theta_com"), method="bm",
                                      seed=0, max_components=8)


def test_bm_model_is_stable_accurate_and_smaller(bm_model, approach):
    assert bm_model.dims == (0, 1, 2) and bm_model.state_names == STATE_NAMES[:3]
    assert bm_model.is_stable()
    info = bm_model.info
    assert 1 <= bm_model.n_components < 8 and info["K_start"] == 8
    assert info["error"] <= info["error_threshold"] + 1e-12
    rep = gmr.reproduction_error(bm_model, approach)
    assert rep["converged"] == 1.0
    # ~2 m walks reproduced to within a few cm of the demonstrated paths (measured ~0.01 m)
    assert rep["mean_path_error"] < 0.03


def test_bm_reproductions_from_new_starts_converge(bm_model, approach):
    res = gmr.convergence_rate(bm_model, approach, n_starts=30, seed=1, start_margin=0.5)
    assert res["rate"] == 1.0
    goal = np.array([0.7, 0.6, -1.5])
    start = goal + np.array([-1.0, 2.8, 0.6])      # beyond the demonstrations' spread
    t, xi = bm_model.reproduce(start, goal, dt=0.02, t_max=60.0, tol=0.01)
    assert np.linalg.norm(xi[-1] - goal) <= 0.01 and t[-1] < 60.0
    assert np.allclose(xi[0], start)


def test_bic_picks_the_least_bic(approach):
    model = gs.fit_behaviour_dynamics(approach, (0, 1), method="bic", seed=0, max_components=5)
    bics = model.info["bic"]
    assert len(bics) == 5 and model.n_components == int(np.argmin(bics)) + 1
    assert model.is_stable()


def test_compare_reports_both_methods(approach):
    rep = gs.compare_bm_bic(approach, (0, 1), seed=0, max_components=6, n_new_starts=20)
    assert set(rep) == {"bm", "bic", "bic_unconstrained"}
    for name in ("bm", "bic"):
        assert rep[name]["stable"] and rep[name]["new_starts"]["rate"] == 1.0
        assert rep[name]["fit_wall_time_s"] > 0 and 1 <= rep[name]["K"] <= 6
    json.dumps(rep)


def test_fit_is_deterministic_for_a_seed(approach):
    a = gmr.fit_gmr(approach, (0, 1), 4, seed=7)
    b = gmr.fit_gmr(approach, (0, 1), 4, seed=7)
    np.testing.assert_array_equal(a.means, b.means)


def test_round_trip_through_json(bm_model):
    back = gmr.GmrDynamics.from_dict(json.loads(json.dumps(bm_model.to_dict())))
    x = np.random.default_rng(0).normal(0, 0.5, (10, 3))
    np.testing.assert_allclose(back.predict(x), bm_model.predict(x), rtol=1e-12)
    assert back.dims == bm_model.dims and back.n_components == bm_model.n_components


# ---------------------------------------------------------------- bad input
def test_too_few_samples_for_the_components_is_a_clear_error():
    data = _approach_trials(0, n_trials=1, n=20)
    with pytest.raises(DataError, match=r"20 samples cannot fit 8 Gaussian.*need at least 56"):
        gs.fit_behaviour_dynamics(data, (0, 1, 2), method="bm", seed=0, max_components=8)
    with pytest.raises(DataError, match="20 samples"):
        gs.fit_behaviour_dynamics(data, (0, 1, 2), method="bic", seed=0, max_components=8)


def test_bad_arguments_are_named():
    data = _approach_trials(0, n_trials=2)
    with pytest.raises(ConfigError, match="method"):
        gs.fit_behaviour_dynamics(data, (0,), method="em", seed=0)
    with pytest.raises(ConfigError, match="z_com"):
        gs.fit_behaviour_dynamics(data, ("z_com",), seed=0)
    bad = [(data[0][0], data[0][1][:, :5], data[0][2])]
    with pytest.raises(DataError, match="trial 0"):
        gmr.fit_gmr(bad, (0,), 1, seed=0)
    nan = data[0][1].copy()
    nan[4, 1] = np.nan
    with pytest.raises(DataError, match="trial 1: non-finite value at sample 4"):
        gmr.fit_gmr([data[0], (data[0][0], nan, data[0][2])], (0,), 1, seed=0)
    with pytest.raises(ConfigError, match="seed"):
        gmr.fit_gmr(data, (0,), 1, seed=None)


def test_prediction_equals_the_gmr_package():
    """The `gmr` PyPI package (extra [bench]) as an independent GMR on the same mixture."""
    gmr_pkg = pytest.importorskip("gmr")
    from hoap_drake.learning.door.gmm_selection import binary_merging
    from hoap_drake.learning.door.gmr import synthetic_point_to_point

    model = binary_merging(synthetic_point_to_point(1), (0, 1), seed=1, max_components=6)
    peer = gmr_pkg.GMM(n_components=model.n_components, priors=model.priors,
                       means=model.means, covariances=model.covariances)
    X = np.random.default_rng(1).uniform([-0.2, -0.5], [1.2, 0.8], (500, 2))
    np.testing.assert_allclose(model.predict(X), peer.predict(np.arange(model.d), X),
                               rtol=1e-9, atol=1e-12)
