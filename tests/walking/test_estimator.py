"""The walking state estimator (hoap_drake/walking/estimator.py) against the plant's true state
while HOAP-3 walks (the `walk` scenario's first steps, the sensors and estimator added but not
fed back, so the walk itself is today's)."""

import numpy as np
import pytest

from hoap_drake.scenarios.config import apply_overrides, load_scenario, shipped_scenarios
from hoap_drake.scenarios.metrics import collect_logs
from hoap_drake.scenarios.runner import simulate

#: The walk's initial hold (1 s) and its first two steps.
DURATION = 2.8


@pytest.fixture(scope="module")
def walk():
    scenario = apply_overrides(load_scenario(shipped_scenarios()["walk"]),
                               # shorter than the plan (not validated): the first steps only
                               [f"simulation_duration={DURATION}", "task.n_steps=2",
                                "task.stabiliser.estimate=true"])
    handles, simulator, _ = simulate(scenario)
    assert handles.monitor.failure is None
    logs = collect_logs(handles, simulator.get_context())
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    com, vcom = [], []
    for x in logs["state"]:
        plant.SetPositionsAndVelocities(context, x)
        com.append(plant.CalcCenterOfMassPositionInWorld(context, [model]))
        vcom.append(plant.CalcCenterOfMassTranslationalVelocityInWorld(context, [model]))
    return handles, logs, np.array(com), np.array(vcom)


def _lagged(logs, name, truth):
    """The estimate against the truth one log sample earlier (the estimator reads the
    sensors' previous samples: 10 ms of lag at the sensors' 5 ms)."""
    return logs[name][1:] - truth[:-1]


def test_com_estimate_tracks_the_plant_within_millimetres(walk):
    _, logs, com, vcom = walk
    e = np.linalg.norm(_lagged(logs, "com_estimate", com), axis=1)
    ev = np.linalg.norm(_lagged(logs, "com_velocity_estimate", vcom), axis=1)
    # Measured (docs/balance.md): about 3 mm rms, 5-6 mm at most; velocity about 5 mm/s rms.
    assert np.max(e) < 0.010
    assert np.sqrt(np.mean(e ** 2)) < 0.006
    assert np.sqrt(np.mean(ev ** 2)) < 0.012
    # Not a constant: the COM sways several cm while the estimate follows it.
    assert np.ptp(com[:, 1]) > 0.02


def test_measured_zmp_is_the_contact_cop(walk):
    _, logs, _, _ = walk
    z, cop = logs["zmp_measured"][1:], logs["cop_W"][:-1]
    ok = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(cop), axis=1)
    assert ok.mean() > 0.95
    e = np.linalg.norm(z - cop, axis=1)
    # The soles' CoPs placed by the *estimated* sole poses: off by the pose error.
    assert np.median(e[ok]) < 0.004
    # ... but for a touch-down or lift-off, where the load moves between the feet within one
    # 5 ms sample and the one-sample alignment of the sensors with the CoP cannot hold (a foot
    # crossing the sensors' 1 N load threshold at the sample or either next to it). Measured
    # on the box floor: one sample of 278, 16 mm at t = 1.84 s, a touch-down; the rest within
    # 5.6 mm (docs/balance.md).
    loaded = logs["foot_normal_forces"][:-1] > 1.0
    switch = np.flatnonzero(np.any(loaded[1:] != loaded[:-1], axis=1))
    near = np.zeros(len(e), dtype=bool)
    for k in switch:
        near[max(0, k - 1):k + 3] = True
    assert near.mean() < 0.1
    assert np.max(e[ok & ~near]) < 0.010
