"""Identification of HOAP-3's 3-link model from the real stand-up recording (thesis 3.4.1).

``identify_hoap3(folder)`` / ``identify_chain(t, q_abs, zmp)`` -> ``IdentificationResult``:
DE over (l1, l2, l3, m1, m2, m3) minimising the ZMP error (eq. 2.55) subject to the torque
limit (eq. 2.34), as a ``MathematicalProgram`` (``identification_program``; table 3.1,
fig. 3.4). The result says whether the fit can be used (``problems``, ``accepted``): not when a
length sits at its bound or two masses do (the box, not the data, set them), nor when the ZMP
error is above ``MAX_ERROR_RATIO`` of the best constant's (the model explains little of the
measured ZMP: random data fits to about 1.0).

Derivations and findings: docs/chapter3.md#identification-of-hoap-3s-3-link-model
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.solvers import MathematicalProgram

from hoap_drake.errors import ConfigError
from hoap_drake.learning.demos.chain import chain_torques, chain_zmp
from hoap_drake.optim.de import DeOptions, add_vectorized_constraint, add_vectorized_cost, solve_de
from hoap_drake.robot.recording import load_hoap3_standup, smooth_derivatives
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

__all__ = [
    "IDENTIFICATION_BOUNDS",
    "PARAMETER_NAMES",
    "MAX_ERROR_RATIO",
    "IdentificationResult",
    "identification_program",
    "identify_hoap3",
    "identify_chain",
    "fit_problems",
    "zmp_fit",
]

#: (lower, upper) for (l1, l2, l3) in m and (m1, m2, m3) in kg.
IDENTIFICATION_BOUNDS = (np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05]),
                         np.array([0.5, 0.5, 0.5, 8.8, 8.8, 8.8]))
PARAMETER_NAMES = ("l1", "l2", "l3", "m1", "m2", "m3")
#: Largest usable ZMP error as a fraction of the best constant ZMP's (the measured ZMP's mean
#: absolute deviation about its median). The real recording: 7.3 / 28.0 mm = 0.26.
MAX_ERROR_RATIO = 0.5
#: A parameter within this fraction of its box's width from a bound is "at the bound".
_AT_BOUND = 1e-3


@dataclasses.dataclass
class IdentificationResult:
    """Identified parameters and the fit's figures (SI units)."""

    params: TriplePendulumParams
    raw_masses: np.ndarray
    zmp_mae_m: float
    peak_torque_nm: np.ndarray
    thesis_zmp_mae_m: float
    thesis_peak_torque_nm: np.ndarray
    t: np.ndarray
    zmp_measured: np.ndarray
    zmp_model: np.ndarray
    zmp_thesis: np.ndarray
    de_generations: int
    de_evaluations: int
    wall_time_s: float
    zmp_constant_mae_m: float = float("nan")
    at_bounds: tuple[str, ...] = ()
    problems: tuple[str, ...] = ()

    @property
    def accepted(self) -> bool:
        """True when the fit has no ``problems`` (see the module docstring)."""
        return not self.problems


def fit_problems(x, bounds, zmp_mae_m: float, zmp_measured) -> tuple[tuple, float, tuple]:
    """``(at_bounds names, constant MAE m, problems)`` of a DE answer ``x = (l, m)``."""
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)
    x = np.asarray(x, dtype=float)
    tol = _AT_BOUND * (hi - lo)
    at = tuple(n for n, v, a, b, e in zip(PARAMETER_NAMES, x, lo, hi, tol)
               if v - a <= e or b - v <= e)
    z = np.asarray(zmp_measured, dtype=float)
    constant = float(np.mean(np.abs(z - np.median(z))))
    problems = []
    lengths = [n for n in at if n.startswith("l")]
    if lengths:
        problems.append(f"length(s) {', '.join(lengths)} at the bound of "
                        f"[{lo[0]:g}, {hi[0]:g}] m: the box, not the data, set them")
    masses = [n for n in at if n.startswith("m")]
    if len(masses) >= 2:
        problems.append(f"masses {', '.join(masses)} at their bounds: the box set the mass "
                        "ratios")
    ratio = zmp_mae_m / constant if constant > 0 else float("inf")
    if not ratio <= MAX_ERROR_RATIO:
        problems.append(f"ZMP error {1000 * zmp_mae_m:.1f} mm is {ratio:.2f} of a constant "
                        f"ZMP's {1000 * constant:.1f} mm (usable: <= {MAX_ERROR_RATIO:g}): the "
                        "model does not explain the measured ZMP; are these a stand-up's "
                        "angles and ZMP?")
    return at, constant, tuple(problems)


def zmp_fit(lengths, masses, q, qd, qdd, zmp_measured):
    """``(mae (S,), peak |tau| (S, 3), zmp (S, N))`` for parameter rows ``(S, 3)`` each."""
    l = np.atleast_2d(lengths)[:, None, :]
    m = np.atleast_2d(masses)[:, None, :]
    zmp = chain_zmp(l, m, q[None], qd[None], qdd[None])
    tau = chain_torques(l, m, q[None], qd[None], qdd[None])
    return np.abs(zmp - zmp_measured[None]).mean(axis=1), np.abs(tau).max(axis=1), zmp


def _fit_rows(data, X):
    """A worker's share of a population: ``(mae, peak)`` of the rows ``X`` (S, 6)."""
    mae, peak, _ = zmp_fit(X[:, :3], X[:, 3:], *data)
    return mae, peak


def _data(data):
    return data


def identification_program(q, qd, qdd, zmp_measured, *, torque_limit: float = 9.0,
                           bounds=IDENTIFICATION_BOUNDS, executor=None):
    """The identification as a ``MathematicalProgram``: ``(prog, x)`` with ``x = (l, m)``.
    ``executor`` (`hoap_drake.parallel`): a population's rows are fitted on its workers (the
    arrays sent with each chunk; the same numbers as here)."""
    from hoap_drake.parallel.population import map_rows, spec_key

    data = tuple(np.asarray(a, dtype=float) for a in (q, qd, qdd, zmp_measured))
    data_key = spec_key(data)
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(6, "lm")
    prog.AddBoundingBoxConstraint(bounds[0], bounds[1], x)
    cache = {}

    def fit(X):
        key = X.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = map_rows(executor, _data, data, _fit_rows, X, key=data_key)
        return cache[key]

    add_vectorized_cost(prog, lambda X: fit(X)[0], x, "ZMP mean absolute error (m)")
    add_vectorized_constraint(prog, lambda X: fit(X)[1], np.full(3, -np.inf),
                              np.full(3, torque_limit), x, f"|tau| <= {torque_limit:g} N m")
    return prog, x


def identify_hoap3(folder=None, *, seed: int = 0, population_size: int = 15,
                   max_generations: int = 300, torque_limit: float = 9.0,
                   progress: bool = False, executor=None,
                   checkpoint=None) -> IdentificationResult:
    """Identify the 3-link model from the recording in ``folder`` (see the module docstring)."""
    rec = load_hoap3_standup(folder)
    return identify_chain(rec.t, rec.q, rec.zmp_measured, seed=seed,
                          population_size=population_size, max_generations=max_generations,
                          torque_limit=torque_limit, progress=progress, executor=executor,
                          checkpoint=checkpoint)


def identify_chain(t, q_abs, zmp_measured, *, seed: int = 0, population_size: int = 15,
                   max_generations: int = 300, torque_limit: float = 9.0,
                   progress: bool = False, executor=None,
                   checkpoint=None) -> IdentificationResult:
    """Identify the 3-link model of any sampled stand-up: absolute link angles ``q_abs``
    (K, 3) rad at times ``t`` (K,) s, and the measured sagittal ZMP (K,) m from the ankle (the
    real recording's, or a simulated robot's CoP). Derivatives by ``smooth_derivatives``.
    ``executor``: see `identification_program`; ``checkpoint``: a folder for the DE's state
    (`DeOptions.checkpoint`: saved every generation, resumed from)."""
    if torque_limit <= 0:
        raise ConfigError(f"torque_limit must be positive, got {torque_limit}")
    start = time.perf_counter()
    zmp_measured = np.asarray(zmp_measured, dtype=float)
    q, qd, qdd = smooth_derivatives(t, q_abs)
    prog, x = identification_program(q, qd, qdd, zmp_measured, torque_limit=torque_limit,
                                     executor=executor)
    res = solve_de(prog, DeOptions(seed=seed, population_size=population_size,
                                   max_generations=max_generations, mutation=0.8,
                                   recombination=0.8, strategy="best1exp", progress=progress,
                                   description="identification", checkpoint=checkpoint))
    lengths, raw = res.x[:3], res.x[3:]
    _, peak, _ = zmp_fit(lengths, raw, q, qd, qdd, zmp_measured)
    masses = raw * (torque_limit / float(peak.max()))
    mae, peak, zmp = zmp_fit(lengths, masses, q, qd, qdd, zmp_measured)
    at_bounds, constant, problems = fit_problems(res.x, IDENTIFICATION_BOUNDS, float(mae[0]),
                                                 zmp_measured)
    th = HOAP3_TRIPLE_PENDULUM
    th_mae, th_peak, th_zmp = zmp_fit(np.asarray(th.lengths), np.asarray(th.masses), q, qd, qdd,
                                      zmp_measured)
    return IdentificationResult(
        params=TriplePendulumParams(lengths=tuple(lengths), masses=tuple(masses)),
        raw_masses=raw, zmp_mae_m=float(mae[0]), peak_torque_nm=peak[0],
        thesis_zmp_mae_m=float(th_mae[0]), thesis_peak_torque_nm=th_peak[0], t=np.asarray(t),
        zmp_measured=zmp_measured, zmp_model=zmp[0], zmp_thesis=th_zmp[0],
        de_generations=res.generations, de_evaluations=res.evaluations,
        wall_time_s=time.perf_counter() - start, zmp_constant_mae_m=constant,
        at_bounds=at_bounds, problems=problems,
    )
