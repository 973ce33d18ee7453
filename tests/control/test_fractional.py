"""Fractional operators (thesis 5.2): Grünwald-Letnikov, Oustaloup, least-squares fits, Tustin,
cascade realisations; against exact values and the exact (j w)^alpha."""

import math

import numpy as np
import pytest
import scipy.signal
from scipy.special import binom, gamma

from hoap_drake.control import fractional as fr
from hoap_drake.errors import DataError, ModelError


# --------------------------------------------------------------------------------------------
# Grünwald-Letnikov (eq. 5.1)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.5, -0.5, 0.3, 1.7])
def test_gl_weights_are_signed_binomials(alpha):
    w = fr.gl_weights(alpha, 12)
    j = np.arange(12)
    np.testing.assert_allclose(w, (-1.0) ** j * binom(alpha, j), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("signal, alpha, exact", [
    ("t", 0.5, 1.0 / gamma(1.5)),            # D^0.5 t = t^0.5 / Gamma(1.5) = 1.128379 at t = 1
    ("one", 0.5, 1.0 / math.sqrt(math.pi)),  # D^0.5 1 = t^-0.5 / Gamma(0.5)
    ("one", -0.5, 2.0 / math.sqrt(math.pi)),  # D^-0.5 1 = t^0.5 / Gamma(1.5)
])
def test_gl_derivative_exact_values_with_first_order_error(signal, alpha, exact):
    errors = []
    for h in (2e-3, 1e-3):
        t = np.arange(0.0, 1.0 + h / 2, h)
        f = t if signal == "t" else np.ones_like(t)
        errors.append(abs(fr.gl_derivative(f, alpha, h)[-1] - exact))
    assert errors[1] < 1e-3
    # O(h): halving the step halves the error.
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.05)


def test_gl_short_memory_and_columns():
    h = 1e-3
    t = np.arange(0.0, 2.0, h)
    f = np.stack([np.sin(t), t ** 2], axis=1)
    full = fr.gl_derivative(f, 0.5, h)
    np.testing.assert_allclose(full[:, 0], fr.gl_derivative(f[:, 0], 0.5, h))
    np.testing.assert_allclose(fr.gl_derivative(f, 0.5, h, memory=10.0), full)
    memory = 0.5
    short = fr.gl_derivative(f, 0.5, h, memory=memory)
    np.testing.assert_allclose(short[:500], full[:500])  # the first 0.5 s see all their history
    # Podlubny's short-memory bound: |error| <= max|f| memory^-alpha / |Gamma(1 - alpha)|.
    bound = 1.0 * memory ** -0.5 / abs(gamma(0.5))
    gap = np.max(np.abs(short[:, 0] - full[:, 0]))
    assert 0.0 < gap <= bound
    # The long sum path (FFT convolution) agrees with the direct one.
    long_f = np.sin(np.arange(0.0, 5.0, h))
    np.testing.assert_allclose(fr.gl_derivative(long_f, -0.3, h),
                               scipy.signal.lfilter(fr.gl_weights(-0.3, long_f.size), [1.0],
                                                    long_f) * h ** 0.3, rtol=1e-9, atol=1e-9)


def test_gl_bad_input():
    with pytest.raises(ModelError, match="supported range"):
        fr.gl_derivative(np.ones(10), 2.5, 1e-3)
    with pytest.raises(ModelError, match="sample period"):
        fr.gl_derivative(np.ones(10), 0.5, 0.0)
    with pytest.raises(ModelError, match="memory"):
        fr.gl_derivative(np.ones(10), 0.5, 1e-3, memory=-1.0)
    with pytest.raises(DataError, match="non-finite"):
        fr.gl_derivative(np.array([1.0, np.nan]), 0.5, 1e-3)


# --------------------------------------------------------------------------------------------
# Rational approximations against (j w)^alpha
# --------------------------------------------------------------------------------------------
ORDERS = [0.5, -0.5, 0.432, -0.595, 0.9, -0.1]


@pytest.mark.parametrize("alpha", ORDERS)
def test_fit_matches_the_exact_operator_inside_the_band(alpha):
    zpk = fr.fit_frequency_response(alpha, 0.1, 1000.0, 8)
    err = fr.approximation_error(zpk, alpha, 0.1, 1000.0)
    assert err.max_magnitude_db < 0.05
    assert err.max_phase_deg < 0.5
    assert err.slope_db_per_decade == pytest.approx(20 * alpha, abs=0.1)
    assert err.mean_phase_deg == pytest.approx(90 * alpha, abs=0.5)
    assert np.all(zpk.poles < 0) and np.all(zpk.zeros < 0)  # stable, minimum phase


@pytest.mark.parametrize("alpha", ORDERS)
def test_oustaloup_slope_and_phase(alpha):
    # The filter's own band: flat slope and phase in the middle, up to 45|alpha| deg off at
    # its edges ...
    zpk = fr.oustaloup(alpha, 0.1, 1000.0, 8)
    edge = fr.approximation_error(zpk, alpha, 0.1, 1000.0)
    assert edge.max_phase_deg == pytest.approx(45 * abs(alpha), rel=0.1)
    inner = fr.approximation_error(zpk, alpha, 1.0, 100.0)  # a decade inside each edge
    assert inner.max_phase_deg < 0.15 * edge.max_phase_deg and inner.max_magnitude_db < 0.05
    # ... so `approximate` widens it by a decade each side: under 6 deg over the whole band.
    ap = fr.approximate(alpha, 0.1, 1000.0, 8, method="oustaloup")
    assert ap.error.max_phase_deg < 6.0 and ap.error.max_magnitude_db < 0.1
    assert ap.error.slope_db_per_decade == pytest.approx(20 * alpha, abs=0.2)
    assert np.all(ap.zpk.poles < 0) and np.all(ap.zpk.zeros < 0)


def test_levy_equation_error_is_ill_conditioned_at_order_8_over_4_decades():
    # invfreqs' linear step works for a small problem ...
    zpk, info = fr.levy_fit(0.5, 1.0, 10.0, 2)
    assert info["stable"] and fr.approximation_error(zpk, 0.5, 1.0, 10.0).max_phase_deg < 3.0
    # ... and fails at the thesis' order and band, which is why the log fit exists.
    zpk, info = fr.levy_fit(0.5, 0.1, 1000.0, 8)
    assert info["condition"] > 1e12
    assert fr.approximation_error(zpk, 0.5, 0.1, 1000.0).max_magnitude_db > 5.0


def test_approximation_bad_input():
    with pytest.raises(ModelError, match="supported range"):
        fr.oustaloup(1.5, 0.1, 10.0)
    with pytest.raises(ModelError, match="supported range"):
        fr.fit_frequency_response(0.0, 0.1, 10.0)
    with pytest.raises(ModelError, match="supported range"):
        fr.approximate(-1.0, 0.1, 10.0)
    with pytest.raises(ModelError, match="w_lo < w_hi"):
        fr.oustaloup(0.5, 10.0, 10.0)
    with pytest.raises(ModelError, match="w_lo < w_hi"):
        fr.approximate(0.5, 100.0, 1.0)
    with pytest.raises(ModelError, match="order"):
        fr.oustaloup(0.5, 0.1, 10.0, order=2.5)
    # A poor approximation is measured and refused, its error in the message.
    with pytest.raises(ModelError, match=r"poor: magnitude error \d+\.\d+ dB .* phase error"):
        fr.approximate(0.5, 1e-3, 1e3, 1, method="oustaloup", margin_decades=0.0)


# --------------------------------------------------------------------------------------------
# Discretisation and realisations
# --------------------------------------------------------------------------------------------
def test_cascade_realises_the_zpk_exactly():
    zpk = fr.fit_frequency_response(-0.6, 0.1, 1000.0, 8)
    ss = fr.zpk_to_cascade(zpk)
    w = np.logspace(-2, 4, 50)
    h_ss = np.array([ss.C[0] @ np.linalg.solve(1j * wi * np.eye(8) - ss.A, ss.B[:, 0])
                     + ss.D[0, 0] for wi in w])
    np.testing.assert_allclose(h_ss, fr.frequency_response(zpk, w), rtol=1e-9)
    np.testing.assert_allclose(np.sort(np.diag(ss.A)), np.sort(zpk.poles))  # exact poles


def test_tustin_keeps_the_band_and_prewarp_matches_one_frequency():
    zpk = fr.fit_frequency_response(0.5, 0.1, 1000.0, 8)
    dt = 1e-3
    disc = fr.zpk_to_cascade(fr.tustin(zpk, dt))
    assert np.all(np.abs(np.diag(disc.A)) < 1.0)
    err = fr.approximation_error(lambda w: fr.discrete_frequency_response(disc, w), 0.5, 0.1, 1000.0)
    assert err.max_magnitude_db < 0.5 and err.max_phase_deg < 0.6
    w_p = 300.0
    warped = fr.zpk_to_cascade(fr.tustin(zpk, dt, prewarp=w_p))
    h = fr.discrete_frequency_response(warped, np.array([w_p]))[0]
    assert h == pytest.approx(fr.frequency_response(zpk, np.array([w_p]))[0], rel=1e-9)
    # An integrator: Tustin maps s = 0 to z = 1 and adds the zero at z = -1.
    integ = fr.tustin(scipy.signal.ZerosPolesGain([], [0.0], 1.0), dt)
    assert integ.poles[0] == pytest.approx(1.0) and integ.zeros[0] == pytest.approx(-1.0)
    assert integ.gain == pytest.approx(dt / 2)
    with pytest.raises(ModelError, match="prewarp"):
        fr.tustin(zpk, dt, prewarp=4000.0)


def test_drake_linear_systems_continuous_and_discrete():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    zpk = fr.fit_frequency_response(-0.5, 0.1, 1000.0, 8)
    cont = fr.ApproximationSystem(zpk)
    assert cont.time_period() == 0.0 and cont.num_continuous_states() == 8
    dt = 1e-3
    disc = fr.ApproximationSystem(zpk, time_period=dt)
    assert disc.time_period() == dt and disc.num_discrete_state_groups() == 1
    # Both integrate a unit step like I^0.5: t^0.5 / Gamma(1.5) (2/sqrt(pi) at 1 s), within
    # the band's accuracy (the fit's DC gain is finite below 0.1 rad/s).
    for system in (cont, disc):
        builder = DiagramBuilder()
        sys = builder.AddSystem(system)
        one = builder.AddSystem(ConstantVectorSource([1.0]))
        builder.Connect(one.get_output_port(), sys.get_input_port())
        logger = LogVectorOutput(sys.get_output_port(), builder, dt)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.AdvanceTo(1.0)
        y = logger.FindLog(simulator.get_context()).data()[0, -1]
        assert y == pytest.approx(2 / math.sqrt(math.pi), rel=0.02)


def test_gl_fir_state_space_equals_short_memory_gl():
    dt, taps = 1e-3, 64
    ss = fr.gl_fir_state_space(0.5, dt, taps)
    u = np.sin(np.arange(0.0, 0.5, dt) * 7.0)
    x = np.zeros(ss.n_states)
    y = []
    for uk in u:
        y.append(ss.C[0] @ x + ss.D[0, 0] * uk)
        x = ss.A @ x + ss.B[:, 0] * uk
    np.testing.assert_allclose(y, fr.gl_derivative(u, 0.5, dt, memory=(taps - 1) * dt),
                               rtol=1e-10, atol=1e-10)
