"""Identification of HOAP-3's 3-link model from the real recording (thesis 3.4.1, table 3.1)."""

import numpy as np
import pytest

from hoap_drake.learning.standup.identification import identify_hoap3
from hoap_drake.robot.recording import shared_standup_dir

pytestmark = pytest.mark.skipif(
    not shared_standup_dir().is_dir(),
    reason=f"the HOAP-3 stand-up recording is not at {shared_standup_dir()} (see "
           f"../shared/data/hoap3-standup/README.md)",
)


@pytest.fixture(scope="module")
def result():
    return identify_hoap3(seed=0)  # the recording's own settings: 15 members, 300 generations


def test_table_3_1_gives_about_8_mm(result):
    # README of the recording: about 8 mm with the thesis' parameters, peaks about 4.5 / 9 / 5.
    assert 7.5e-3 < result.thesis_zmp_mae_m < 8.1e-3
    np.testing.assert_allclose(result.thesis_peak_torque_nm, [4.5, 9.0, 5.0], atol=0.05)


def test_the_fit_does_at_least_as_well_as_table_3_1(result):
    assert result.zmp_mae_m <= result.thesis_zmp_mae_m
    assert np.all(result.peak_torque_nm <= 9.0 + 1e-9)
    assert max(result.peak_torque_nm) == pytest.approx(9.0)  # masses scaled onto the bound
    assert np.all(np.asarray(result.params.lengths) > 0)
