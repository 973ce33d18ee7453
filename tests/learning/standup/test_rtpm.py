"""Algorithm 1, prediction (eq. 3.10-3.13) and the RTPM comparison (eq. 3.30-3.31)."""

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.learning.standup.rtpm import (
    bin_index,
    predict_distribution,
    predict_reward,
    reward_bins,
    rtpm_error,
    transition_matrix,
)


def test_algorithm_1_counts_transitions_and_normalises_rows():
    # 4 bins on [0, 1]: 0.1 -> bin 0, 0.3 -> 1, 0.6 -> 2, 0.9 -> 3.
    trials = [np.array([0.1, 0.3, 0.3, 0.6]), np.array([0.3, 0.6, 0.9, 0.9])]
    T, counts = transition_matrix(trials, 4, return_counts=True)
    expected = np.zeros((4, 4))
    expected[0, 1] = 1
    expected[1, 1] = 1
    expected[1, 2] = 2
    expected[2, 3] = 1
    expected[3, 3] = 1
    np.testing.assert_array_equal(counts, expected)
    np.testing.assert_allclose(T.sum(axis=1), 1.0)
    np.testing.assert_allclose(T[1], [0, 1 / 3, 2 / 3, 0])


def test_unvisited_rows_become_self_loops():
    T = transition_matrix([np.array([0.9, 0.95, 0.99])], 5)
    assert T[0, 0] == 1 and T[1, 1] == 1 and T[4, 4] == 1
    np.testing.assert_allclose(T.sum(axis=1), 1.0)


def test_bins_and_edges():
    edges, centres = reward_bins(35)
    assert edges.size == 36 and centres[0] == pytest.approx(0.5 / 35)
    np.testing.assert_array_equal(bin_index([0.0, 0.999, 1.0, 1.2, -0.1], edges), [0, 34, 34, 34, 0])


def test_prediction_is_the_expected_value_of_p_t_n():
    rng = np.random.default_rng(0)
    T = rng.random((6, 6))
    T /= T.sum(axis=1, keepdims=True)
    edges, centres = reward_bins(6)
    r = np.array([0.05, 0.5, 0.95, 0.3])
    for n in (1, 2):
        pred = predict_reward(T, r, steps=n)
        assert np.all(np.isnan(pred[:n]))
        for k in range(len(r) - n):
            p0 = np.eye(6)[bin_index(r[k], edges)]
            expected = predict_distribution(T, p0, n) @ centres
            assert pred[k + n] == pytest.approx(expected)


def test_rtpm_error_is_rms_and_pe_is_e_over_n():
    T1 = np.eye(4)
    T2 = np.full((4, 4), 0.25)
    e, pe = rtpm_error(T1, T2)
    assert e == pytest.approx(np.sqrt(np.mean((T1 - T2) ** 2)))
    assert pe == pytest.approx(e / 4)
    assert rtpm_error(T1, T1) == (0.0, 0.0)
    rows = np.array([True, False, False, True])
    e_rows, pe_rows = rtpm_error(T1, T2, rows=rows)
    assert e_rows == pytest.approx(np.sqrt(np.mean((T1 - T2)[rows] ** 2))) and pe_rows == e_rows / 4
    # The thesis' own pair: e = 0.0395 with 35 states gives 0.112857 %, printed (truncated) 0.1128 %.
    assert 0.1128 <= 100 * 0.0395 / 35 < 0.1129


def test_bad_rtpm_inputs():
    with pytest.raises(DataError, match="rows must be probability"):
        rtpm_error(np.ones((3, 3)), np.eye(3))
    with pytest.raises(DataError, match="differ in size"):
        rtpm_error(np.eye(3), np.eye(4))
    with pytest.raises(DataError, match="non-finite"):
        transition_matrix([np.array([0.1, np.nan])])
    with pytest.raises(DataError, match="no reward profiles"):
        transition_matrix([])
