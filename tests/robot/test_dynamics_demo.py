"""The arm-circle example of thesis 2.1 (fig. 2.19, 2.20)."""

import numpy as np
import pytest

from hoap_drake.robot.dynamics_demo import arm_circle_trajectory, run_dynamics_demo
from hoap_drake.robot.hoap3 import complete_posture
from hoap_drake.robot.joints import joint


def test_trajectory_derivatives_and_limits():
    t = np.linspace(0, 2, 2001)
    for name, (q, qd, qdd) in arm_circle_trajectory(t).items():
        assert np.allclose(np.gradient(q, t)[5:-5], qd[5:-5], atol=1e-4)
        assert np.allclose(np.gradient(qd, t)[5:-5], qdd[5:-5], atol=1e-3)
        complete_posture({name: float(q.min())}), complete_posture({name: float(q.max())})


def test_crba_and_aba_recover_the_trajectory_acceleration(tmp_path):
    summary = run_dynamics_demo(tmp_path, duration=1.0, rate=50.0)
    assert summary["crba_aba_max_rel_diff"] < 1e-9
    assert summary["crba_max_abs_error_vs_reference"] < 1e-8
    assert summary["aba_max_abs_error_vs_reference"] < 1e-8
    for name, peak in summary["peak_arm_torque_n_m"].items():
        assert peak < joint(name).torque_peak, name
    # The moving shoulders carry the arms: a few tenths of a newton metre, not zero.
    assert summary["peak_arm_torque_n_m"]["RARM_JOINT1"] == pytest.approx(
        summary["peak_arm_torque_n_m"]["LARM_JOINT1"])
    assert summary["peak_arm_torque_n_m"]["RARM_JOINT1"] > 0.1
    for plot in summary["plots"]:
        assert (tmp_path / plot).stat().st_size > 1000
