"""GMM / GMR dynamical systems of the door behaviours (thesis 4.2.1, eq. 4.2-4.7).

``GmrDynamics``: a GMM of ``[xi; xi_dot]`` read as ``xi_dot = f(xi - goal)`` (eq. 4.6-4.7;
``predict``, ``reproduce``, ``is_stable``); ``fit_gmm`` (k-means + EM), ``stabilise`` (the
sufficient stability conditions), ``fit_gmr``; ``behaviour_data``, ``velocity_error``,
``reproduction_error``, ``convergence_rate``; ``synthetic_point_to_point`` test data.
Model selection: ``gmm_selection``.

Derivations and findings: docs/chapter4.md#gmr
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Sequence

import numpy as np

from hoap_drake.errors import ConfigError, DataError, SimulationError
from hoap_drake.learning.door.plan import STATE_NAMES

__all__ = [
    "GmrDynamics",
    "behaviour_data",
    "fit_gmm",
    "stabilise",
    "fit_gmr",
    "velocity_error",
    "reproduction_error",
    "convergence_rate",
    "synthetic_point_to_point",
]

_log = logging.getLogger(__name__)

#: Diagonal regularisation of every covariance (sklearn's ``reg_covar``), in the data's units^2.
REG_COVAR = 1e-6
_LOG_2PI = math.log(2.0 * math.pi)


# --------------------------------------------------------------------------- the model
class GmrDynamics:
    """A GMM of ``[x; xi_dot]`` read as the dynamical system ``xi_dot = f(xi - goal)`` (eq. 4.6).

    Args:
        priors: ``(K,)`` mixture weights, positive, summing to 1.
        means: ``(K, 2 d)`` joint means, state part first.
        covariances: ``(K, 2 d, 2 d)`` joint covariances, symmetric positive definite.
        dims: the state components modelled (indices into the demonstrations' ``xi`` columns).
        state_names: their names (e.g. from ``plan.STATE_NAMES``), for messages and files.
        method: how the model was made (``"bm"``, ``"bic"``, ``"fixed"``, ...), informative.
        info: JSON-able facts about the fit (errors, K tried, times), informative.

    ``predict`` takes states relative to the goal (the attractor is the origin).
    """

    def __init__(self, priors, means, covariances, dims: Sequence[int], *,
                 state_names: Sequence[str] | None = None, method: str = "fixed",
                 info: dict | None = None):
        priors = np.asarray(priors, dtype=float)
        means = np.asarray(means, dtype=float)
        covs = np.asarray(covariances, dtype=float)
        dims = tuple(int(i) for i in dims)
        d = len(dims)
        if d < 1:
            raise ConfigError("GmrDynamics.dims: expected at least one state component")
        K = priors.size
        if priors.ndim != 1 or K < 1:
            raise DataError(f"GmrDynamics.priors: expected (K,), got shape {priors.shape}")
        if means.shape != (K, 2 * d) or covs.shape != (K, 2 * d, 2 * d):
            raise DataError(
                f"GmrDynamics: means {means.shape} and covariances {covs.shape} do not match "
                f"K = {K} components of {2 * d} joint dimensions (2 x {d} dims)")
        if not (np.all(np.isfinite(priors)) and np.all(np.isfinite(means))
                and np.all(np.isfinite(covs))):
            raise DataError("GmrDynamics: non-finite priors, means or covariances")
        if np.any(priors <= 0) or abs(priors.sum() - 1.0) > 1e-6:
            raise DataError(f"GmrDynamics.priors: expected positive weights summing to 1, got "
                            f"{priors.tolist()}")
        if state_names is not None and len(state_names) != d:
            raise ConfigError(f"GmrDynamics.state_names: {len(state_names)} names for {d} dims")
        self.priors = priors / priors.sum()
        self.means = means
        self.covariances = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        self.dims = dims
        self.state_names = tuple(state_names) if state_names is not None else None
        self.method = str(method)
        self.info = dict(info or {})
        self._precompute()

    def _precompute(self):
        d = self.d
        Sxx = self.covariances[:, :d, :d]
        Svx = self.covariances[:, d:, :d]
        Svv = self.covariances[:, d:, d:]
        try:
            L = np.linalg.cholesky(Sxx)
        except np.linalg.LinAlgError as exc:
            raise DataError("GmrDynamics: a state covariance S_xx is not positive definite; "
                            "refit with more samples or a larger reg_covar") from exc
        eye = np.broadcast_to(np.eye(d), Sxx.shape)
        self._Linv = np.linalg.solve(L, eye)                     # (K, d, d), L^-1
        self._logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)
        Sxx_inv = np.swapaxes(self._Linv, 1, 2) @ self._Linv
        self._mu_x = self.means[:, :d]
        self._A = Svx @ Sxx_inv                                   # (K, d, d)
        self._b = self.means[:, d:] - np.einsum("kij,kj->ki", self._A, self._mu_x)
        self._C = Svv - self._A @ np.swapaxes(Svx, 1, 2)          # conditional covariances
        self._log_priors = np.log(self.priors)

    # -- facts
    @property
    def n_components(self) -> int:
        return int(self.priors.size)

    @property
    def d(self) -> int:
        """Number of modelled state components."""
        return len(self.dims)

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A (K, d, d), b (K, d))`` of the local linear systems ``A_k x + b_k``."""
        return self._A.copy(), self._b.copy()

    def stability(self) -> dict:
        """The sufficient conditions: largest eigenvalue of ``(A_k + A_k^T) / 2`` over k (1/s,
        must be < 0) and largest ``|b_k|`` (units of xi_dot, must be 0)."""
        sym = 0.5 * (self._A + np.swapaxes(self._A, 1, 2))
        return {"max_symmetric_eigenvalue": float(np.max(np.linalg.eigvalsh(sym))),
                "max_bias_norm": float(np.max(np.linalg.norm(self._b, axis=1)))}

    def is_stable(self, *, bias_tol: float = 1e-9) -> bool:
        """True if every component satisfies ``b_k = 0`` (within ``bias_tol``) and
        ``A_k + A_k^T < 0``."""
        s = self.stability()
        return s["max_symmetric_eigenvalue"] < 0.0 and s["max_bias_norm"] <= bias_tol

    # -- GMR
    def _x(self, x) -> tuple[np.ndarray, bool]:
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        x2 = x[None, :] if single else x
        if x2.ndim != 2 or x2.shape[1] != self.d:
            raise DataError(f"GmrDynamics: expected states of {self.d} components "
                            f"({self._names()}), got shape {x.shape}")
        return x2, single

    def _names(self) -> str:
        return ", ".join(self.state_names) if self.state_names else f"dims {self.dims}"

    def responsibilities(self, x) -> np.ndarray:
        """``h_k(x)`` of eq. 4.7 (with the priors): ``(n, K)``, rows sum to 1."""
        x2, single = self._x(x)
        h = self._h(x2).T
        return h[0] if single else h

    def _h(self, x2: np.ndarray) -> np.ndarray:
        diff = x2[None, :, :] - self._mu_x[:, None, :]                 # (K, n, d)
        z = np.einsum("kij,knj->kni", self._Linv, diff)
        logp = -0.5 * (np.sum(z * z, axis=2) + self._logdet[:, None] + self.d * _LOG_2PI)
        logw = self._log_priors[:, None] + logp
        h = np.exp(logw - logw.max(axis=0, keepdims=True))               # log-sum-exp
        return h / h.sum(axis=0, keepdims=True)                          # (K, n)

    def predict(self, x, *, return_cov: bool = False):
        """``xi_dot = f(x)`` (eq. 4.6) for ``x = xi - goal`` of shape ``(n, d)`` or ``(d,)``.

        Vectorised over the ``n`` queries. With ``return_cov``, also the conditional covariance
        of ``xi_dot`` given ``x``, ``(n, d, d)`` (or ``(d, d)``).
        """
        x2, single = self._x(x)
        h = self._h(x2)                                                 # (K, n)
        m = np.einsum("kij,nj->kni", self._A, x2) + self._b[:, None, :]  # (K, n, d)
        f = np.einsum("kn,kni->ni", h, m)
        if not return_cov:
            return f[0] if single else f
        second = np.einsum("kn,kij->nij", h, self._C) + np.einsum("kn,kni,knj->nij", h, m, m)
        cov = second - f[:, :, None] * f[:, None, :]
        return (f[0], cov[0]) if single else (f, cov)

    # -- reproduction
    def reproduce_batch(self, starts, goal, *, dt: float, t_max: float, tol: float,
                        divergence_radius: float | None = None):
        """RK4 of ``xi_dot = f(xi - goal)`` from several starts at once.

        Returns ``t (s,)``, ``xi (s, m, d)`` (rows frozen once a start has converged or
        diverged), ``converged (m,)`` and ``steps (m,)`` (the sample at which each start came
        within ``tol`` of the goal, or the last one). A start whose distance to the goal exceeds
        ``divergence_radius`` (default: 1e3 times its initial distance plus 1) stops as diverged.
        """
        dt, t_max, tol = float(dt), float(t_max), float(tol)
        if not (dt > 0 and t_max > dt and tol > 0):
            raise ConfigError(f"reproduce: expected 0 < dt < t_max and tol > 0, got dt = {dt}, "
                              f"t_max = {t_max}, tol = {tol}")
        goal = np.asarray(goal, dtype=float).reshape(-1)
        starts = np.atleast_2d(np.asarray(starts, dtype=float))
        if goal.size != self.d or starts.shape[1] != self.d:
            raise DataError(f"reproduce: start {starts.shape} and goal {goal.shape} must have the "
                            f"model's {self.d} components ({self._names()})")
        x = starts - goal
        r0 = np.linalg.norm(x, axis=1)
        radius = (1e3 * r0 + 1.0) if divergence_radius is None else np.full(r0.shape,
                                                                             divergence_radius)
        n_steps = int(math.ceil(t_max / dt))
        out = np.empty((n_steps + 1, *x.shape))
        out[0] = x
        active = r0 > tol
        converged = ~active
        steps = np.zeros(x.shape[0], dtype=int)
        last = 0
        for s in range(1, n_steps + 1):
            last = s
            xa = x[active]
            if xa.shape[0]:
                k1 = self.predict(xa)
                k2 = self.predict(xa + 0.5 * dt * k1)
                k3 = self.predict(xa + 0.5 * dt * k2)
                k4 = self.predict(xa + dt * k3)
                x[active] = xa + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[s] = x
            r = np.linalg.norm(x, axis=1)
            done = active & (r <= tol)
            converged |= done
            bad = active & ~(np.isfinite(r) & (r <= radius))
            steps[done | bad] = s
            active &= ~(done | bad)
            if not active.any():
                break
        steps[active] = last
        t = dt * np.arange(last + 1)
        return t, out[:last + 1] + goal, converged, steps

    def reproduce(self, xi0, goal, *, dt: float, t_max: float, tol: float,
                  require_convergence: bool = True):
        """Integrates ``xi_dot = f(xi - goal)`` from ``xi0`` (RK4, step ``dt``) until within
        ``tol`` of ``goal`` (or ``t_max``). Returns ``(t (n,), xi (n, d))``.

        Raises ``SimulationError`` if it does not converge and ``require_convergence``.
        """
        t, xi, conv, steps = self.reproduce_batch(np.reshape(xi0, (1, -1)), goal, dt=dt,
                                                  t_max=t_max, tol=tol)
        n = int(steps[0]) + 1
        if not conv[0] and require_convergence:
            left = float(np.linalg.norm(xi[n - 1, 0] - np.asarray(goal, dtype=float)))
            raise SimulationError(
                f"reproduce: from {np.round(np.asarray(xi0, float), 4).tolist()} the model "
                f"({self._names()}) did not come within {tol} of the goal in t_max = {t_max} s "
                f"(distance left {left:.4g}); increase t_max, or check model.stability()")
        return t[:n], xi[:n, 0]

    # -- files
    def to_dict(self) -> dict:
        return {"kind": "gmr_dynamics", "dims": list(self.dims),
                "state_names": list(self.state_names) if self.state_names else None,
                "method": self.method, "priors": self.priors.tolist(),
                "means": self.means.tolist(), "covariances": self.covariances.tolist(),
                "info": self.info}

    @classmethod
    def from_dict(cls, data: dict) -> "GmrDynamics":
        if not isinstance(data, dict) or data.get("kind") != "gmr_dynamics":
            raise DataError("GmrDynamics.from_dict: expected a dict with kind 'gmr_dynamics' "
                            "(as written by GmrDynamics.to_dict)")
        try:
            return cls(data["priors"], data["means"], data["covariances"], data["dims"],
                       state_names=data.get("state_names"), method=data.get("method", "fixed"),
                       info=data.get("info"))
        except KeyError as exc:
            raise DataError(f"GmrDynamics.from_dict: missing field {exc}") from exc


# --------------------------------------------------------------------------- data
def _resolve_dims(dims, n_cols: int) -> tuple[tuple[int, ...], tuple[str, ...] | None]:
    if dims is None or len(dims) == 0:
        raise ConfigError("dims: name the state components to model, e.g. ('x_com', 'y_com')")
    out = []
    for d in dims:
        if isinstance(d, str):
            if n_cols != len(STATE_NAMES) or d not in STATE_NAMES:
                raise ConfigError(f"dims: {d!r} is not one of {STATE_NAMES} (or the states have "
                                  f"{n_cols} columns, not {len(STATE_NAMES)})")
            out.append(STATE_NAMES.index(d))
        else:
            i = int(d)
            if not 0 <= i < n_cols:
                raise ConfigError(f"dims: index {d} outside the {n_cols} state columns")
            out.append(i)
    if len(set(out)) != len(out):
        raise ConfigError(f"dims: repeated component in {tuple(dims)}")
    names = tuple(STATE_NAMES[i] for i in out) if n_cols == len(STATE_NAMES) else None
    return tuple(out), names


def behaviour_data(trajectories, dims):
    """Validates trials ``[(t (n,), xi (n, D), xi_dot (n, D)), ...]`` and shifts each by its own
    final state. Returns ``(trials, dims, names)`` with ``trials`` a list of ``(x (n, d),
    v (n, d), goal (d,))`` in the modelled components."""
    trajectories = list(trajectories)
    if not trajectories:
        raise DataError("behaviour data: no trials given")
    n_cols = None
    trials = []
    for j, tr in enumerate(trajectories):
        try:
            t, xi, xi_dot = tr
        except (TypeError, ValueError) as exc:
            raise DataError(f"trial {j}: expected a (t, xi, xi_dot) triple") from exc
        t = np.asarray(t, dtype=float)
        xi = np.asarray(xi, dtype=float)
        xi_dot = np.asarray(xi_dot, dtype=float)
        if xi.ndim != 2 or t.shape != (xi.shape[0],) or xi_dot.shape != xi.shape:
            raise DataError(f"trial {j}: t {t.shape}, xi {xi.shape}, xi_dot {xi_dot.shape}; "
                            f"expected (n,), (n, D), (n, D)")
        if xi.shape[0] < 2:
            raise DataError(f"trial {j}: {xi.shape[0]} sample(s); a trial needs at least 2")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xi))
                and np.all(np.isfinite(xi_dot))):
            bad = int(np.flatnonzero(~(np.isfinite(xi).all(1) & np.isfinite(xi_dot).all(1)
                                       & np.isfinite(t)))[0])
            raise DataError(f"trial {j}: non-finite value at sample {bad} (t = {t[bad]}); "
                            f"fill or drop the gap first")
        if np.any(np.diff(t) <= 0):
            raise DataError(f"trial {j}: time stamps must increase strictly")
        if n_cols is None:
            n_cols = xi.shape[1]
        elif xi.shape[1] != n_cols:
            raise DataError(f"trial {j}: {xi.shape[1]} state columns, trial 0 has {n_cols}")
        trials.append((xi, xi_dot))
    idx, names = _resolve_dims(dims, n_cols)
    out = []
    for xi, xi_dot in trials:
        goal = xi[-1, idx]
        out.append((xi[:, idx] - goal, xi_dot[:, idx], goal.copy()))
    return out, idx, names


def _stack(trials) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([x for x, _, _ in trials]), np.concatenate([v for _, v, _ in trials]))


def _min_samples(K: int, d: int) -> int:
    return K * (2 * d + 1)


def _check_samples(n: int, K: int, d: int, where: str):
    need = _min_samples(K, d)
    if n < need:
        raise DataError(
            f"{where}: {n} samples cannot fit {K} Gaussian(s) of full covariance in {2 * d} "
            f"joint dimensions (need at least {need} = K x (2d + 1)); give more trials or fewer "
            f"components (max_components)")


# --------------------------------------------------------------------------- fitting
def _seed(seed) -> int:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ConfigError(f"seed: expected an integer seed, got {seed!r}")
    return int(seed)


def fit_gmm(Z: np.ndarray, n_components: int, *, seed: int, max_iter: int = 200,
            init: tuple | None = None, where: str = "GMM"):
    """scikit-learn ``GaussianMixture`` (full covariances, k-means initialisation unless ``init``
    = (weights, means, covariances) is given) on ``Z (N, 2 d)``. Returns ``(weights, means,
    covariances, fitted GaussianMixture)``.

    sklearn failures become ``DataError`` naming ``where``; convergence warnings are logged.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    K = int(n_components)
    if K < 1:
        raise ConfigError(f"{where}: n_components must be >= 1, got {n_components}")
    _check_samples(Z.shape[0], K, Z.shape[1] // 2, where)
    kw = dict(n_components=K, covariance_type="full", reg_covar=REG_COVAR, max_iter=max_iter,
              random_state=_seed(seed), init_params="kmeans")
    if init is not None:
        w, mu, S = init
        kw.update(weights_init=w, means_init=mu, precisions_init=np.linalg.inv(S))
    gm = GaussianMixture(**kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        try:
            gm.fit(Z)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise DataError(f"{where}: the EM fit of {K} Gaussian(s) to {Z.shape[0]} samples "
                            f"failed ({exc}); give more (or less degenerate) samples or fewer "
                            f"components") from exc
    for w in caught:
        if issubclass(w.category, ConvergenceWarning) and init is None:
            _log.info("%s: EM with K = %d stopped at max_iter = %d before converging",
                      where, K, max_iter)
    return gm.weights_.copy(), gm.means_.copy(), gm.covariances_.copy(), gm


def _project_stable(A: np.ndarray, margin: float) -> np.ndarray:
    """Frobenius projection of each ``A_k`` onto ``{A : (A + A^T)/2 <= -margin I}``."""
    S = 0.5 * (A + np.swapaxes(A, -1, -2))
    W = 0.5 * (A - np.swapaxes(A, -1, -2))
    e, Q = np.linalg.eigh(S)
    e = np.minimum(e, -margin)
    return (Q * e[..., None, :]) @ np.swapaxes(Q, -1, -2) + W


def stabilise(model: GmrDynamics, X: np.ndarray, V: np.ndarray, *, margin: float = 0.05,
              iters: int = 400, ridge: float = 1e-9) -> GmrDynamics:
    """Re-estimates the ``A_k`` of ``model`` on samples ``(X, V)`` under the stability conditions
    (``b_k = 0``, ``sym(A_k) <= -margin I``; module docstring), gating held fixed."""
    margin = float(margin)
    if not margin > 0:
        raise ConfigError(f"stabilise: margin must be > 0 (1/s), got {margin}")
    K, d = model.n_components, model.d
    N = X.shape[0]
    H = model.responsibilities(X)                                   # (N, K)
    Phi = (H[:, :, None] * X[:, None, :]).reshape(N, K * d)         # features h_k x
    G = Phi.T @ Phi / N + ridge * np.eye(K * d)
    C = V.T @ Phi / N                                               # (d, K d)
    theta = np.linalg.solve(G, C.T).T                               # unconstrained LS
    blocks = lambda th: th.reshape(d, K, d).transpose(1, 0, 2)      # -> (K, d, d)
    unblocks = lambda A: A.transpose(1, 0, 2).reshape(d, K * d)
    theta = unblocks(_project_stable(blocks(theta), margin))
    L = float(np.linalg.eigvalsh(G)[-1])
    y, tk = theta.copy(), 1.0
    for _ in range(int(iters)):
        grad = y @ G - C
        new = unblocks(_project_stable(blocks(y - grad / L), margin))
        tn = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * tk * tk))
        y = new + ((tk - 1.0) / tn) * (new - theta)
        step = np.max(np.abs(new - theta))
        theta, tk = new, tn
        if step < 1e-10 * (1.0 + np.max(np.abs(theta))):
            break
    A = blocks(theta)
    d2 = 2 * d
    means = np.empty((K, d2))
    covs = np.empty((K, d2, d2))
    wsum = H.sum(axis=0)
    for k in range(K):
        Sxx = model.covariances[k, :d, :d]
        mu_x = model.means[k, :d]
        r = V - X @ A[k].T
        R = (H[:, k, None] * r).T @ r / max(wsum[k], 1e-300) + REG_COVAR * np.eye(d)
        means[k] = np.concatenate([mu_x, A[k] @ mu_x])
        covs[k, :d, :d] = Sxx
        covs[k, d:, :d] = A[k] @ Sxx
        covs[k, :d, d:] = covs[k, d:, :d].T
        covs[k, d:, d:] = A[k] @ Sxx @ A[k].T + R
    return GmrDynamics(model.priors, means, covs, model.dims, state_names=model.state_names,
                       method=model.method, info={**model.info, "stability_margin": margin})


def velocity_error(model: GmrDynamics, X: np.ndarray, V: np.ndarray) -> float:
    """Normalised RMS velocity error ``sqrt(mean |v - f(x)|^2) / sqrt(mean |v|^2)``."""
    den = float(np.sqrt(np.mean(np.sum(V * V, axis=1))))
    if den == 0.0:
        raise DataError("velocity_error: every demonstrated velocity is zero; the behaviour "
                        "does not move in the modelled dims")
    res = V - model.predict(X)
    return float(np.sqrt(np.mean(np.sum(res * res, axis=1)))) / den


def _model(w, mu, S, dims, names, method, info=None) -> GmrDynamics:
    return GmrDynamics(w / w.sum(), mu, S, dims, state_names=names, method=method, info=info)


def fit_gmr(trajectories, dims, n_components: int, *, seed: int, stable: bool = True,
            stability_margin: float = 0.05) -> GmrDynamics:
    """GMR dynamics with a fixed number of Gaussians (k-means + EM, then ``stabilise``)."""
    trials, idx, names = behaviour_data(trajectories, dims)
    X, V = _stack(trials)
    w, mu, S, _ = fit_gmm(np.hstack([X, V]), n_components, seed=seed, where="fit_gmr")
    model = _model(w, mu, S, idx, names, "fixed")
    return stabilise(model, X, V, margin=stability_margin) if stable else model


# --------------------------------------------------------------------------- evaluation
def _chamfer(a: np.ndarray, b: np.ndarray) -> float:
    if b.shape[0] > 1000:
        b = b[np.linspace(0, b.shape[0] - 1, 1000).round().astype(int)]
    D = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return 0.5 * float(D.min(axis=1).mean() + D.min(axis=0).mean())


def reproduction_error(model: GmrDynamics, trajectories, *, dt: float = 0.02,
                       t_max: float = 30.0, tol: float = 0.01) -> dict:
    """Reproduces every demonstration from its own start (goal = its own end). Returns
    ``mean_path_error`` (symmetric mean closest-point distance, model units), ``max_path_error``,
    ``mean_end_error`` (distance of the reproduction's end to the goal) and ``converged`` (the
    fraction that reached ``tol``)."""
    trials, _, _ = behaviour_data(trajectories, model.dims)
    starts = np.array([x[0] for x, _, _ in trials])
    t, xs, conv, steps = model.reproduce_batch(starts, np.zeros(model.d), dt=dt, t_max=t_max,
                                               tol=tol)
    errs, ends = [], []
    for j, (x, _, _) in enumerate(trials):
        path = xs[:steps[j] + 1, j]
        errs.append(_chamfer(x, path))
        ends.append(float(np.linalg.norm(path[-1])))
    return {"mean_path_error": float(np.mean(errs)), "max_path_error": float(np.max(errs)),
            "mean_end_error": float(np.mean(ends)), "converged": float(np.mean(conv))}


def convergence_rate(model: GmrDynamics, trajectories, *, n_starts: int = 50, seed: int,
                     start_margin: float = 0.5, dt: float = 0.02, t_max: float = 30.0,
                     tol: float = 0.01) -> dict:
    """The fraction of ``n_starts`` new starts (uniform in the demonstrations' box inflated by
    ``start_margin`` of its size on each side, seeded) that reach the goal within ``tol``."""
    trials, _, _ = behaviour_data(trajectories, model.dims)
    X, _ = _stack(trials)
    lo, hi = X.min(axis=0), X.max(axis=0)
    span = np.maximum(hi - lo, 1e-3)
    lo, hi = lo - start_margin * span, hi + start_margin * span
    rng = np.random.default_rng(_seed(seed))
    starts = lo + rng.random((int(n_starts), model.d)) * (hi - lo)
    t, xs, conv, steps = model.reproduce_batch(starts, np.zeros(model.d), dt=dt, t_max=t_max,
                                               tol=tol)
    return {"rate": float(np.mean(conv)), "n_starts": int(n_starts),
            "mean_time_s": float(np.mean(t[steps[conv]])) if conv.any() else float("nan"),
            "box_low": lo.tolist(), "box_high": hi.tolist()}


# --------------------------------------------------------------------------- synthetic data
def synthetic_point_to_point(seed: int, *, n_trials: int = 10, n_samples: int = 120,
                             duration: float = 3.0, noise: float = 0.003):
    """SYNTHETIC curved point-to-point motions in 2-D (m), for benchmarks and examples only: a
    quadratic Bezier from a start near (1.0, 0.6) through a bend to a goal near (0, 0), timed by
    a minimum-jerk profile, with Gaussian noise of ``noise`` m. Returns ``[(t, xi, xi_dot)]``
    with ``xi`` (n, 2)."""
    rng = np.random.default_rng(_seed(seed))
    t = np.linspace(0.0, duration, int(n_samples))
    s = t / duration
    u = 10 * s**3 - 15 * s**4 + 6 * s**5
    out = []
    for _ in range(int(n_trials)):
        p0 = np.array([1.0, 0.6]) + rng.normal(0.0, 0.05, 2)
        p1 = np.array([0.7, -0.3]) + rng.normal(0.0, 0.05, 2)
        p2 = rng.normal(0.0, 0.02, 2)
        xi = ((1 - u) ** 2)[:, None] * p0 + (2 * u * (1 - u))[:, None] * p1 + (u**2)[:, None] * p2
        xi = xi + rng.normal(0.0, noise, xi.shape)
        out.append((t.copy(), xi, np.gradient(xi, t, axis=0)))
    return out
