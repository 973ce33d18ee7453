"""Linear MPC of the ZMP (Wieber 2006, thesis 2.3.3): a jerk QP with support half-planes.

Figures (zc = 0.30 m, T = 5 ms, 4 steps of 0.8 s, feet at +-0.039 m, 10 % double support):
- on a narrow sole (+-5 mm across) the unconstrained preview's ZMP leaves the support by
  3.5 mm; the MPC (T_mpc = 0.05 s, 32 periods = 1.6 s, ZMP constrained at every 5 ms sample)
  keeps a margin >= 0 (measured 4e-13 m, i.e. on the edge) at every sample.
- solve time per step (Clarabel, this machine; the full table is in the docstring of
  ``hoap_drake.walking.mpc``): 0.1 s x 16 constrained at the period ends about 0.5-0.9 ms;
  every 5 ms sample constrained about 7 ms (0.1 s x 16) to 18 ms (0.05 s x 32). Timing is
  reported, not asserted (speed targets live in benchmarks).
"""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from hoap_drake.errors import DataError, ModelError
from hoap_drake.walking.mpc import LinearMpc, MpcResult, mpc_com, support_margin
from hoap_drake.walking.preview import PreviewResult, cart_table_model, preview_com

ZC, T, G = 0.30, 0.005, 9.81
M = 8


def _rect(cx, cy, hx, hy):
    return np.array([(cx + sx * hx, cy + sy * hy) for sx in (-1, 1) for sy in (-1, 1)])


def _half_planes(points):
    """Convex hull of points as M rows (a_x, a_y, b), padded with (0, 0, 1)."""
    eq = ConvexHull(points).equations                   # a x + b y + c <= 0 inside
    rows = np.tile([0.0, 0.0, 1.0], (M, 1))
    rows[:len(eq)] = np.column_stack((eq[:, :2], -eq[:, 2]))
    return rows


def walking_case(*, n_steps=4, step_time=0.8, ds=0.1, width=0.039, length=0.035, hx=0.04,
                 hy=0.025, hold=1.0):
    """Feet side by side, then alternate steps; the support is one sole in single support
    and the hull of both soles in double support, where the reference ramps between feet."""
    feet = {"L": [0.0, width], "R": [0.0, -width]}
    phases = []                                           # (t0, t1, support rows, z0, z1)
    both = lambda: _half_planes(np.vstack([_rect(*feet["L"], hx, hy),  # noqa: E731
                                           _rect(*feet["R"], hx, hy)]))
    zmp, t, stance = np.zeros(2), hold, "L"
    phases.append((0.0, hold, both(), zmp, zmp))
    for i in range(n_steps):
        target = np.array(feet[stance])
        phases.append((t, t + ds * step_time, both(), zmp, target))
        t += ds * step_time
        phases.append((t, t + (1 - ds) * step_time, _half_planes(_rect(*feet[stance], hx, hy)),
                       target, target))
        t += (1 - ds) * step_time
        zmp = target
        stance = "R" if stance == "L" else "L"
        feet[stance][0] += length * (2 if i > 0 else 1)
    end = np.array([(feet["L"][0] + feet["R"][0]) / 2, 0.0])
    phases.append((t, t + ds * step_time, both(), zmp, end))
    t += ds * step_time
    phases.append((t, t + hold, both(), end, end))
    K = int(round((t + hold) / T)) + 1
    times = np.arange(K) * T
    ref, sup = np.empty((K, 2)), np.empty((K, M, 3))
    starts = np.array([p[0] for p in phases])
    for k, tk in enumerate(times):
        t0, t1, rows, z0, z1 = phases[int(np.searchsorted(starts, tk + 1e-12, "right")) - 1]
        a = min(max((tk - t0) / (t1 - t0), 0.0), 1.0)
        ref[k] = (1 - a) * z0 + a * z1
        sup[k] = rows
    return times, ref, sup


def _simulate(x0, jerk, dt, substeps):
    """ZMP at every substep of a jerk sequence, by stepping the model at dt / substeps."""
    A, B, C = cart_table_model(ZC, dt / substeps)
    x, out = x0.copy(), []
    for u in jerk:
        for _ in range(substeps):
            x = A @ x + np.outer(B, u)
            out.append(C @ x)
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# The QP
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dt, horizon, substeps", [(0.005, 40, 1), (0.05, 16, 10)])
def test_predicted_zmp_matches_the_model(dt, horizon, substeps):
    t, ref, sup = walking_case()
    mpc = LinearMpc(ZC, dt, horizon, substeps=substeps)
    stride = int(round(dt / T)) // substeps
    idx = np.minimum(300 + stride * np.arange(1, horizon * substeps + 1), len(t) - 1)
    x0 = np.array([[0.001, 0.002], [0.01, -0.02], [0.05, 0.1]])
    x0[0] += ref[300]
    jerk, zmp = mpc.solve(x0, ref[idx], sup[idx])
    assert jerk.shape == (horizon, 2) and zmp.shape == (horizon * substeps, 2)
    np.testing.assert_allclose(zmp, _simulate(x0, jerk, dt, substeps), atol=1e-12)
    assert support_margin(zmp, sup[idx]).min() >= -1e-6


def test_unconstrained_solution_is_the_least_squares_optimum():
    # Wide supports: the QP optimum is the least-squares solution of the weighted cost, built
    # here from impulse responses of the simulated model.
    H, wj, wz = 30, 1e-6, 1.0
    rng = np.random.default_rng(3)
    ref = np.cumsum(rng.normal(0, 2e-3, (H, 2)), axis=0)
    wide = np.tile([[1, 0, 10], [-1, 0, 10], [0, 1, 10], [0, -1, 10]], (H, 1, 1)).astype(float)
    x0 = np.array([[0.0, 0.01], [0.02, 0.0], [0.0, -0.1]])
    mpc = LinearMpc(ZC, T, H, weight_jerk=wj, weight_zmp=wz, M=4)
    jerk, _ = mpc.solve(x0, ref, wide)
    free = _simulate(x0, np.zeros((H, 2)), T, 1)
    P = np.column_stack([_simulate(np.zeros((3, 2)), np.eye(H)[j][:, None] * [1, 0], T, 1)[:, 0]
                         for j in range(H)])
    A = np.vstack([np.sqrt(wz) * P, np.sqrt(wj) * np.eye(H)])
    for d in range(2):
        b = np.concatenate([np.sqrt(wz) * (ref[:, d] - free[:, d]), np.zeros(H)])
        u = np.linalg.lstsq(A, b, rcond=None)[0]
        np.testing.assert_allclose(jerk[:, d], u, rtol=1e-4, atol=1e-3 * np.abs(u).max())


def test_program_is_built_once():
    t, ref, sup = walking_case(n_steps=2)
    mpc = LinearMpc(ZC, 0.05, 16, substeps=10)
    prog = mpc.prog
    counts = (prog.num_vars(), len(prog.GetAllConstraints()), len(prog.GetAllCosts()))
    idx = np.arange(1, 161)
    x0 = np.zeros((3, 2))
    for k0 in (0, 200, 300):
        x0[0] = ref[k0]
        mpc.solve(x0, ref[np.minimum(k0 + idx, len(t) - 1)], sup[np.minimum(k0 + idx, len(t) - 1)])
        assert mpc.prog is prog
        assert (prog.num_vars(), len(prog.GetAllConstraints()), len(prog.GetAllCosts())) == counts
    assert counts == (32, 1, 1)
    assert len(mpc.solve_times) == 3


# ---------------------------------------------------------------------------------------------
# Receding horizon
# ---------------------------------------------------------------------------------------------
def test_mpc_keeps_zmp_inside_where_the_preview_leaves():
    # A narrow sole (+-5 mm across) and quick 80 ms double support: the preview servo's ZMP
    # overshoots the support; the MPC keeps it inside at every 5 ms sample.
    t, ref, sup = walking_case(hy=0.005, ds=0.1, n_steps=3)
    pre = preview_com(ref, ZC, T, 300, R=1e-5)
    assert support_margin(pre.zmp, sup).min() < -2e-3          # measured -3.5 mm
    res = mpc_com(ref, sup, ZC, T, 32, mpc_period=0.05)
    assert isinstance(res, MpcResult) and isinstance(res, PreviewResult)
    assert res.com.shape == (len(t), 2)
    assert support_margin(res.zmp, sup).min() >= -1e-6
    np.testing.assert_allclose(res.zmp, res.com - ZC / G * res.com_acc, atol=1e-15)
    assert res.solve_time_s.shape == (int(np.ceil(len(t) / 10)),)
    # The COM ends near the final reference (the jerk is held at most 0.05 s).
    np.testing.assert_allclose(res.com[-1], ref[-1], atol=2e-3)


def test_wieber_setting_tracks_a_walk_and_constrains_its_instants():
    # Wieber (2006): T_mpc = 0.1 s, 16 periods (1.6 s), ZMP constrained at the period ends only.
    t, ref, sup = walking_case(n_steps=4, ds=0.2)
    res = mpc_com(ref, sup, ZC, T, 16, mpc_period=0.1, substeps=1)
    coarse = np.arange(0, len(t), 20)
    assert support_margin(res.zmp[coarse], sup[coarse]).min() >= -1e-6
    assert support_margin(res.zmp, sup).min() > 0.0        # 12 mm here, not guaranteed
    err = np.abs(res.zmp - ref).max(axis=0)
    assert err[0] < 0.01 and err[1] < 0.02                  # measured 5.8 / 12.8 mm
    np.testing.assert_allclose(res.com[-1], ref[-1], atol=1e-4)
    # The same walk at 5 ms: a jerk per sample tracks better.
    assert np.abs(preview_com(ref, ZC, T, 300, R=1e-5).zmp - ref).max() < err.max()


def test_osqp_agrees_with_clarabel():
    t, ref, sup = walking_case(n_steps=2)
    idx = np.minimum(400 + 10 * np.arange(1, 17), len(t) - 1)
    x0 = np.zeros((3, 2))
    x0[0] = ref[400]
    ja, za = LinearMpc(ZC, 0.05, 16, solver="clarabel").solve(x0, ref[idx], sup[idx])
    jb, zb = LinearMpc(ZC, 0.05, 16, solver="OSQP").solve(x0, ref[idx], sup[idx])
    np.testing.assert_allclose(zb, za, atol=1e-7)
    np.testing.assert_allclose(jb, ja, atol=1e-4)
    assert support_margin(zb, sup[idx]).min() >= -1e-6


# ---------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------
def test_reference_outside_support_names_sample_and_time():
    t, ref, sup = walking_case(n_steps=2)
    ref = ref.copy()
    ref[250, 1] += 0.2
    with pytest.raises(DataError,
                       match=r"outside the support polygon at sample 250 \(t = 1.250 s\)"):
        mpc_com(ref, sup, ZC, T, 16, mpc_period=0.05)


def test_infeasible_qp_names_the_time():
    mpc = LinearMpc(ZC, 0.05, 4, M=4)
    empty = np.tile([[1, 0, -1], [-1, 0, -1], [0, 1, 1], [0, -1, 1]], (4, 1, 1)).astype(float)
    with pytest.raises(DataError, match=r"t = 1.250 s"):
        mpc.solve(np.zeros((3, 2)), np.zeros((4, 2)), empty, t0=1.25)


def test_bad_arrays_raise_data_error():
    t, ref, sup = walking_case(n_steps=2)
    bad = sup.copy()
    bad[40, 2, 0] = np.nan
    with pytest.raises(DataError, match=r"sample 40 \(t = 0.200 s\)"):
        mpc_com(ref, bad, ZC, T, 16, mpc_period=0.05)
    bad = ref.copy()
    bad[7] = np.inf
    with pytest.raises(DataError, match=r"sample 7 \(t = 0.035 s\)"):
        mpc_com(bad, sup, ZC, T, 16, mpc_period=0.05)
    with pytest.raises(DataError, match="shape"):
        mpc_com(ref, sup[:-1], ZC, T, 16)
    with pytest.raises(DataError, match="shape"):
        mpc_com(ref[:, :1], sup, ZC, T, 16)
    pad = sup.copy()
    pad[3, -1] = (0.0, 0.0, -1.0)
    with pytest.raises(DataError, match=r"sample 3 .*\(0, 0, 1\)"):
        mpc_com(ref, pad, ZC, T, 16)
    mpc = LinearMpc(ZC, 0.05, 4)
    with pytest.raises(DataError, match=r"\(4, 8, 3\)"):
        mpc.solve(np.zeros((3, 2)), np.zeros((4, 2)), np.zeros((4, 4, 3)))
    with pytest.raises(DataError, match="x0"):
        mpc.solve(np.zeros((2, 2)), np.zeros((4, 2)), sup[:4])
    x0 = np.zeros((3, 2))
    x0[0] = (0.0, 0.5)
    with pytest.raises(DataError, match=r"x0.*sample 0"):
        mpc_com(ref, sup, ZC, T, 16, mpc_period=0.05, x0=x0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(zc=0.0), "zc"), (dict(zc=-1.0), "zc"), (dict(T=0.0), "T"), (dict(T=-0.1), "T"),
    (dict(horizon=0), "horizon"), (dict(horizon=1.5), "horizon"), (dict(substeps=0), "substeps"),
    (dict(solver="snopt"), "solver"), (dict(weight_jerk=0.0), "weight_jerk"),
    (dict(weight_vel=-1.0), "weight_vel"), (dict(M=0), "M"),
])
def test_bad_parameters_raise_model_error(kwargs, field):
    args = dict(zc=ZC, T=0.05, horizon=16)
    args.update(kwargs)
    with pytest.raises(ModelError, match=field):
        LinearMpc(args.pop("zc"), args.pop("T"), args.pop("horizon"), **args)


def test_mpc_period_must_be_a_multiple_of_t():
    t, ref, sup = walking_case(n_steps=1)
    with pytest.raises(ModelError, match="mpc_period"):
        mpc_com(ref, sup, ZC, T, 16, mpc_period=0.0123)
    with pytest.raises(ModelError, match="substeps"):
        mpc_com(ref, sup, ZC, T, 16, mpc_period=0.05, substeps=3)
    with pytest.raises(ModelError, match="T"):
        mpc_com(ref, sup, ZC, 0.0, 16)
