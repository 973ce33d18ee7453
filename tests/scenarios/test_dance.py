"""The dance task (thesis 2.4): the prepared motion, refusals, and a short run in contact.

The prepared motion is checked against the plan's own validation and the joint table; a short
simulation on the diagram's logs (no fall, the CoP in the support, the torques and limits, the
human skeleton registered beside the robot in the scene graph).
"""

import json
import math

import numpy as np
import pytest

from hoap_drake.cli import main
from hoap_drake.errors import ConfigError, SimulationError
from hoap_drake.mimic.clip import DATA_DIR, TAG_NAMES
from hoap_drake.mimic.primitives import PRIMITIVES, choreography
from hoap_drake.robot.joints import joint
from hoap_drake.scenarios.config import (
    apply_overrides, load_scenario, shipped_scenarios, validate_scenario)
from hoap_drake.scenarios.dance import DanceTask
from hoap_drake.scenarios.dance_motion import dance_motion
from hoap_drake.scenarios.prepare import PrepareContext
from hoap_drake.scenarios.runner import run_scenario
from hoap_drake.walking.footsteps import validate_plan


def _scenario(*overrides):
    s = load_scenario(shipped_scenarios()["dance"])
    s = apply_overrides(s, list(overrides), where="test")
    validate_scenario(s, "test")
    return s


def test_choreography_is_seeded_nine_of_twelve_in_seventeen():
    assert len(PRIMITIVES) == 12 and len({p.name for p in PRIMITIVES}) == 12
    a = choreography(np.random.default_rng(5))
    assert len(a) == 17 and len(set(a)) == 9
    assert all(x != y for x, y in zip(a[:-1], a[1:]))
    assert a == choreography(np.random.default_rng(5))
    assert a != choreography(np.random.default_rng(6))
    # Every steps primitive is free of flights on the clean forward kinematics.
    from hoap_drake.mimic.clip import read_clip, read_skeleton, tag_positions
    from hoap_drake.mimic.retarget import flights, foot_contacts

    s = read_skeleton()
    for p in PRIMITIVES:
        c = read_clip(DATA_DIR / p.clip)
        P = tag_positions(c, s)[:, [TAG_NAMES.index("r_foot"), TAG_NAMES.index("l_foot")]]
        k = (c.t >= p.t0) & (c.t <= p.t1)
        air = flights(c.t[k], foot_contacts(c.t, P)[k])
        assert (p.mode == "arms") or not air, (p.name, air)


@pytest.fixture(scope="module")
def motion():
    return dance_motion(_scenario().task, seed=11)


def test_the_prepared_show_is_a_valid_plan_within_the_joint_table(motion):
    assert motion.refusal is None
    assert len(motion.periods) == 17 and len(set(motion.names)) == 9
    for p in motion.plan.plans:
        validate_plan(p)
    assert motion.plan.duration == pytest.approx(motion.t[-1], abs=1e-6)
    starts = [p.start for p in motion.periods]
    ends = [p.start + p.duration for p in motion.periods]
    assert starts[0] == 0 and np.allclose(starts[1:], ends[:-1])
    for p in motion.periods:
        assert 1.0 <= p.time_scale <= 3.0
        assert p.start_posture.shape == p.end_posture.shape == (28,)
        assert len(p.clipped_m) == p.n_steps
    # The upper body the controller gets stays inside the joint limits and under the rates.
    names = motion.joint_names
    U = motion.upper_body
    lo = np.array([joint(n).lower for n in names])
    hi = np.array([joint(n).upper for n in names])
    up = np.array(["LEG" not in n for n in names])
    assert np.all(U[:, up] >= lo[up] - 1e-9) and np.all(U[:, up] <= hi[up] + 1e-9)
    rates = np.abs(np.diff(U[:, up], axis=0)) / np.diff(motion.t)[:, None]
    vmax = np.array([joint(n).velocity_limit for n in names])[up]
    assert np.all(rates <= vmax * 1.05)
    # Both retargeters on every tag; the filtered tracks beat the raw tracker on the walk.
    for key in ("pinv", "qp"):
        assert set(motion.retargeting[key]) == set(TAG_NAMES)
    walk = motion.tracking["humanoid3d_walk.txt"]
    assert walk["kalman"]["mean"] < walk["tracker"]["mean"]


def test_refusals_name_the_period_and_the_time(tmp_path):
    # Dance B leaps: in steps mode, refused; in arms mode, prepared.
    task = DanceTask(clip="humanoid3d_dance_b.txt")
    m = dance_motion(task, seed=0)
    assert m.refusal is not None and "a flight" in m.refusal
    assert "humanoid3d_dance_b.txt" in m.refusal
    assert dance_motion(DanceTask(clip="humanoid3d_dance_b.txt", lower_body="arms"),
                        seed=0).refusal is None
    # A giant stride (the walk's travel and foot offsets times 4): a step out of reach.
    data = json.loads((DATA_DIR / "humanoid3d_walk.txt").read_text())
    F = np.array(data["Frames"])
    x0 = F[:, 1].copy()
    F[:, 1] = x0 * 4.0
    big = tmp_path / "stride.txt"
    big.write_text(json.dumps({"Loop": "none", "Frames": F.tolist()}))
    m = dance_motion(DanceTask(clip=str(big)), seed=0)
    assert m.refusal is not None and "beyond" in m.refusal and "step at t =" in m.refusal
    # The task's prepare raises it as a one-line SimulationError; the CLI exits 2.
    scenario = _scenario(f"task.clip={big}")
    with pytest.raises(SimulationError, match="dance refused"):
        from hoap_drake.scenarios import dance

        dance.prepare(scenario, PrepareContext(simulate=None, cache_dir=None))
    assert main(["run", "dance", "--set", f"task.clip={big}", "--out", str(tmp_path / "o"),
                 "--no-record", "--no-cache", "--quiet"]) == 2


def test_bad_task_fields_are_config_errors():
    with pytest.raises(ConfigError, match="unknown dance primitive 'twirl'"):
        _scenario("task.primitive=twirl")
    with pytest.raises(ConfigError, match="task.clip = 'absent.txt': no such file"):
        _scenario("task.clip=absent.txt")
    with pytest.raises(ConfigError, match="lower_body"):
        _scenario("task.clip=humanoid3d_walk.txt", "task.lower_body=fly")
    with pytest.raises(ConfigError, match="n_periods"):
        _scenario("task.n_periods=5")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    s = _scenario("task.primitive=walk_arm_swing", "simulation_duration=1.5")
    out = tmp_path_factory.mktemp("dance_short")
    summary = run_scenario(s, "dance", out, record=False)
    return summary, dict(np.load(out / "logs.npz")), out


def test_a_short_dance_in_contact(short_run):
    summary, logs, out = short_run
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert not m["fell"] and m["fraction_cop_inside"] == 1.0
    assert m["joint_limit_violations"] == 0
    assert m["peak_torque_ratio_max"] <= 1.0 and m["rnea_peak_torque_ratio_upper_body_max"] <= 1.0
    # CRBA and ABA agree on the simulated motion, and with the plant's own accelerations.
    assert m["crba_aba_max_rel_diff"] < 1e-8
    assert m["crba_max_abs_error_vs_simulated"] < 1e-6
    for key in ("tag_error_simulated_m", "tag_error_pinv_m", "tag_error_qp_m"):
        assert set(m[key]) == set(TAG_NAMES)
        assert all(math.isfinite(v["mean"]) and v["max"] >= v["mean"] for v in m[key].values())
    # The arms follow the retargeted reference (the in-plant PD): within 3 degrees mostly.
    names = list(logs["joint_names"])
    ref = logs["upper_body_reference"]
    k = [names.index(n) for n in names if "ARM_JOINT" in n and n[-1] in "1234"]
    des = logs["desired_state"][:, :28]
    assert np.median(np.abs(des[:, k] - ref[:, k])) < math.radians(3.0)
    for f in ("dance_arm_angles.png", "dance_arm_torques.png", "dance_forward_dynamics.png"):
        assert (out / "plots" / f).is_file()


def test_the_human_skeleton_is_in_the_scene_graph():
    from hoap_drake.scenarios.runner import BuildScenarioDiagram
    from hoap_drake.scenarios.station import make_meshcat

    s = _scenario("task.primitive=walk_arm_swing")
    meshcat = make_meshcat()
    handles = BuildScenarioDiagram(s, meshcat, context=PrepareContext(simulate=None,
                                                                      cache_dir=None))
    sg = handles.scene_graph
    context = sg.GetMyContextFromRoot(handles.diagram.CreateDefaultContext())
    inspector = sg.model_inspector()
    names = [inspector.GetName(g) for g in inspector.GetAllGeometryIds()]
    assert sum(n.startswith("tag_") for n in names) == 12
    assert sum(n.startswith("bone_") for n in names) == 11
    # The tags sit beside the robot: offset by skeleton_offset from the scaled targets.
    q = sg.get_query_output_port().Eval(context)
    ids = [g for g in inspector.GetAllGeometryIds()
           if inspector.GetName(g) == "tag_r_hand"]
    p = q.GetPoseInWorld(inspector.GetFrameId(ids[0])).translation()
    target = handles.task.motion.targets[0, TAG_NAMES.index("r_hand")]
    assert np.allclose(p, target + s.task.skeleton_offset, atol=1e-9)
    # Drake's visualizer draws it into Meshcat (and so into the recording) with the robot.
    handles.diagram.ForcedPublish(handles.diagram.CreateDefaultContext())
    assert meshcat.HasPath("/drake/illustration/tag_r_hand")
    assert meshcat.HasPath("/drake/illustration/bone_trunk")
