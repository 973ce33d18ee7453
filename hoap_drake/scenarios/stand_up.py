"""The stand-up task (thesis ch. 3): HOAP-3 rises from a chair in contact, tracking a 3-link motion.

HOAP-3 sits on `models/standup_chair.sdf` in the `seated` posture and tracks a 3-link sagittal
trajectory mapped to both legs' hip, knee and ankle pitch and the waist (`sagittal_posture`)
under the in-plant PD; the seat and the floor are real contacts. The trajectory
(`StandUpTask.trajectory`) is the real HOAP-3's recorded stand-up, or the imitation / innovation
learned from the human reward template (algorithms 2, 3) on the 3-link model
``learning_model``. The prepare step (cached) identifies the simulated robot's 3-link model by
replaying the recording (thesis 3.4.1; `identify_simulated_hoap3`) and learns the trajectories.
Metrics (`standup_metrics`): ``stood_up``, seat-off time, final torso height and tilt, CoP
margin after seat-off, the model's and the real robot's ZMP against the simulated CoP (fig.
3.13), the learning model, the reward (eq. 3.26) of the commanded and the simulated motion.
Derivations and findings: docs/chapter3.md#the-stand-up-in-contact
"""


import copy
import dataclasses
import math

import numpy as np
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import ConfigError, HoapDrakeError, SimulationError, require_number
from hoap_drake.learning.standup.identification import IdentificationResult
from hoap_drake.learning.standup.rewards import reward_profile
from hoap_drake.robot.hoap3 import TRUNK_BODY, posture, resolve_package_file, sagittal_posture
from hoap_drake.robot.recording import load_hoap3_standup, shared_standup_dir, smooth_derivatives
from hoap_drake.robot.reduced import (
    HOAP3_TRIPLE_PENDULUM,
    TriplePendulumParams,
    triple_pendulum_zmp,
)
from hoap_drake.scenarios.metrics import GRAVITY, robot_mass, trunk_heights
from hoap_drake.scenarios.prepare import hash_files
from hoap_drake.scenarios.station import Station, TaskHandles
from hoap_drake.scenarios.task_defaults import no_references as references  # noqa: F401
from hoap_drake.seeds import derive_seeds

NAME = "stand_up"
USES_ROBOT = True
STANDALONE = False
TRAJECTORIES = ("recording", "imitation", "innovation")
LEARNING_MODELS = ("table_3_1", "simulated", "robust")


@dataclasses.dataclass
class StandUpTask:
    """Standing up from a chair: which 3-link trajectory HOAP-3 tracks.

    Attributes:
      trajectory: ``recording`` (the real HOAP-3's own stand-up, ../shared/data/hoap3-standup),
        ``imitation`` or ``innovation`` (learned from the human reward template, thesis ch. 3).
      recording_dir: the recording's folder; empty: the shared one
        (`hoap_drake.robot.recording.shared_standup_dir`).
      learned_dir: a `hoap-drake standup learn` output for imitation / innovation; empty: learn
        them in the prepare step from the synthetic demonstrations of the scenario's seed.
      learning_model: the 3-link model learned on: ``table_3_1`` (fitted to the real HOAP-3),
        ``simulated`` (identified on this simulated HOAP-3, `identify_simulated_hoap3`) or
        ``robust`` (the identified model's reward, with the ZMP, torque and joint constraints
        holding on it and on table 3.1's model at once).
      identified_model: with ``simulated`` / ``robust``, a file of the simulated HOAP-3's
        identified 3-link model (`IdentifiedModel`; the shipped
        ``package://hoap_drake/standup_identified.yaml`` is written by
        ``scripts/identify_simulated_hoap3.py`` from the real recording) used instead of
        replaying the recording, so the run does not need it; empty: identify in the prepare
        step (needs the recording).
      zmp_margin: metres the learning's ZMP constraint keeps inside both edges of the sole.
      start_hold: seconds seated before the motion starts.
      end_hold: seconds standing after it ends.
      cutoff_hz: the smoothing of the recorded angles (`smooth_derivatives`).
    """

    trajectory: str = "recording"
    recording_dir: str = ""
    learned_dir: str = ""
    learning_model: str = "table_3_1"
    identified_model: str = ""
    zmp_margin: float = 0.0
    start_hold: float = 1.0
    end_hold: float = 3.0
    cutoff_hz: float = 5.0


@dataclasses.dataclass
class IdentifiedModel:
    """The simulated HOAP-3's identified 3-link model, as shipped (SI units).

    Attributes:
      lengths, masses: `TriplePendulumParams` (m, kg).
      zmp_mae_m: the fit's ZMP error on the replay; table_3_1_zmp_mae_m: table 3.1's on it.
      source: how it was made (the scenario replayed, the recording's file hashes).
      problems: what the identification's checks flagged (`fit_problems`: a length at its
        bound, masses at theirs, a ZMP error a constant would match), kept with the numbers.
    """

    lengths: list[float] = dataclasses.field(default_factory=list)
    masses: list[float] = dataclasses.field(default_factory=list)
    zmp_mae_m: float = math.nan
    table_3_1_zmp_mae_m: float = math.nan
    source: str = ""
    problems: list[str] = dataclasses.field(default_factory=list)


def load_identified_model(path: str, where: str) -> IdentifiedModel:
    """The `IdentifiedModel` file at `path` (``package://hoap_drake/...`` or a path);
    ConfigError naming `where` and the file when it is missing or malformed."""
    from pydrake.common.yaml import yaml_load_typed

    try:
        file = resolve_package_file(path, where)
    except HoapDrakeError as e:
        raise ConfigError(str(e)) from e
    try:
        model = yaml_load_typed(schema=IdentifiedModel, filename=str(file))
        TriplePendulumParams(tuple(model.lengths), tuple(model.masses))
    except (RuntimeError, ValueError, TypeError, HoapDrakeError) as e:
        raise ConfigError(f"{where}: {file} is not an identified 3-link model: "
                          f"{' '.join(str(e).split())}") from e
    return model


@dataclasses.dataclass
class StandUpPrepared:
    """The commanded 3-link trajectory, t from 0 at the motion's start, and its model."""

    t: np.ndarray  # (K,) s
    q: np.ndarray  # (K, 3) absolute link angles, rad
    qd: np.ndarray
    qdd: np.ndarray
    recorded_zmp: np.ndarray | None  # (K,) m from the ankle, the real robot's, when recorded
    params: TriplePendulumParams  # the 3-link model the motion was learned on
    identification: IdentificationResult | None  # with learning_model simulated / robust


@dataclasses.dataclass
class StandUpHandles(TaskHandles):
    """The stand-up's commanded 3-link trajectory (in simulation time), for the metrics."""

    t: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    recorded_zmp: np.ndarray | None = None
    params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM
    identification: IdentificationResult | None = None
    setup: str = "table_3_1"  # StandUpTask.learning_model
    zmp_margin: float = 0.0  # StandUpTask.zmp_margin, m


def validate(scenario, where: str) -> None:
    u = scenario.task
    if u.trajectory not in TRAJECTORIES:
        raise ConfigError(f"{where}.trajectory {u.trajectory!r} must be one of "
                          f"{', '.join(TRAJECTORIES)}")
    if u.learning_model not in LEARNING_MODELS:
        raise ConfigError(f"{where}.learning_model {u.learning_model!r} must be one of "
                          f"{', '.join(LEARNING_MODELS)}")
    if u.identified_model:
        if u.learning_model not in ("simulated", "robust"):
            raise ConfigError(f"{where}.identified_model is only used with learning_model "
                              f"simulated or robust, not {u.learning_model!r}; remove it")
        load_identified_model(u.identified_model, f"{where}.identified_model")
    require_number(u.zmp_margin, f"{where}.zmp_margin", 0.0, 0.054, hi_open=True, unit="m",
                   why="half of HOAP-3's 108 mm sole")
    require_number(u.start_hold, f"{where}.start_hold", 0.0, 60.0, unit="s")
    require_number(u.end_hold, f"{where}.end_hold", 0.0, 60.0, unit="s")
    require_number(u.cutoff_hz, f"{where}.cutoff_hz", 0.0, 100.0, lo_open=True, unit="Hz")
    try:
        needed = standup_duration(scenario)
    except HoapDrakeError as e:
        raise ConfigError(f"{where}: {e}") from e
    if scenario.simulation_duration < needed - 1e-9:
        raise ConfigError(f"{where}: simulation_duration {scenario.simulation_duration} s is "
                          f"shorter than the stand-up with its holds ({needed:.2f} s)")


def describe(scenario) -> str:
    return scenario.description or f"HOAP-3 stands up from a chair ({scenario.task.trajectory})"


def needs(scenario) -> str | None:
    """The real stand-up recording, which the replay and the identification read."""
    u = scenario.task
    if u.trajectory == "recording" or (u.learning_model in ("simulated", "robust")
                                       and not u.identified_model):
        folder = u.recording_dir or shared_standup_dir()
        try:
            load_hoap3_standup(folder)
        except HoapDrakeError as e:
            return f"needs the HOAP-3 stand-up recording: {e}"
    return None


def standup_duration(scenario) -> float:
    """The motion's end plus the holds, s (without learning anything)."""
    cfg = scenario.task
    if cfg.trajectory == "recording":
        rec = load_hoap3_standup(cfg.recording_dir or None)
        motion = rec.t[-1] - rec.t[0]
    else:
        from hoap_drake.learning.standup.simulation import StandupTiming

        motion = StandupTiming().t_end
    return cfg.start_hold + motion + cfg.end_hold


def prepare(scenario, context) -> StandUpPrepared:
    """The identification (when the learning model needs it) and the trajectory."""
    cfg = scenario.task
    if cfg.trajectory == "recording":
        rec = load_hoap3_standup(cfg.recording_dir or None)
        q, qd, qdd = smooth_derivatives(rec.t, rec.q, cutoff_hz=cfg.cutoff_hz)
        return StandUpPrepared(rec.t - rec.t[0], q, qd, qdd, rec.zmp_measured,
                               HOAP3_TRIPLE_PENDULUM, None)
    identification = None
    params = HOAP3_TRIPLE_PENDULUM
    if cfg.learning_model in ("simulated", "robust"):
        if cfg.identified_model:
            m = load_identified_model(cfg.identified_model, "task.identified_model")
            params = TriplePendulumParams(tuple(m.lengths), tuple(m.masses))
        else:
            identification = identify_simulated_hoap3(scenario, context)
            params = identification.params
    constraint_params = (HOAP3_TRIPLE_PENDULUM,) if cfg.learning_model == "robust" else ()
    seed = derive_seeds(scenario.random_seed).standup_learning
    inputs = {"learned_dir": hash_files(cfg.learned_dir or None), "seed": seed,
              "params": repr(params), "constraint_params": repr(constraint_params),
              "zmp_margin": cfg.zmp_margin}

    def learn():
        from hoap_drake.learning.standup.standup import standup_trajectories

        return standup_trajectories(cfg.learned_dir or None, seed=seed,
                                    params=None if params is HOAP3_TRIPLE_PENDULUM else params,
                                    constraint_params=constraint_params,
                                    zmp_margin=cfg.zmp_margin)

    t, q = context.cached("standup_learning", inputs, learn)[cfg.trajectory]
    qd = np.gradient(q, t, axis=0)
    return StandUpPrepared(t, q, qd, np.gradient(qd, t, axis=0), None, params, identification)


def identify_simulated_hoap3(scenario, context):
    """The 3-link model of the simulated HOAP-3 (thesis 3.4.1 applied to the simulation).

    Replays the real recorded stand-up on the scenario's chair and robot (the ``recording``
    source), and fits (l, m) by `identify_chain` to the simulated sagittal angles (shank,
    thigh, trunk, measured) and floor CoP (from the ankles) between seat-off + 0.1 s and the
    end of the motion. Cached on disk by the replayed scenario, the recording and the seed.
    """
    from pydrake.common.yaml import yaml_dump_typed

    replay = copy.deepcopy(scenario)
    replay.task.trajectory = "recording"
    replay.task.learned_dir = ""
    replay.description = ""
    replay.record = False
    replay.simulation_duration = standup_duration(replay)
    folder = replay.task.recording_dir or shared_standup_dir()
    inputs = {"replay": yaml_dump_typed(replay), "recording": hash_files(folder),
              "seed": derive_seeds(scenario.random_seed).standup_identification}

    def identify():
        from hoap_drake.learning.standup.identification import identify_chain

        handles, logs, failure = context.simulate(replay)
        if failure:
            raise SimulationError(f"identify_simulated_hoap3: the replay of the recording "
                                  f"failed: {failure}")
        t = logs["t"]
        mg = robot_mass(handles) * GRAVITY
        seated = np.flatnonzero(logs["other_normal_force"][:, 0] > 0.01 * mg)
        t_off = t[seated[-1]] if seated.size else 0.0
        window = (t >= t_off + 0.1) & (t <= handles.task.t[-1])
        q = _sagittal_angles(handles, logs["state"][window])
        cop_x = logs["cop_W"][window, 0] - _ankle_x(handles, logs["state"][window])
        return identify_chain(t[window], q, cop_x, seed=inputs["seed"])

    return context.cached("standup_identification", inputs, identify)


def before_finalize(scenario, prepared):
    return None


def joint_trajectory(names: list[str], t: np.ndarray, q3: np.ndarray, hold: float,
                     end_hold: float) -> PiecewisePolynomial:
    """The desired state [q; v] (actuator order) of the 3-link trajectory q3 (K x 3) starting
    at `hold` s after the seated posture, held `end_hold` s at its last sample."""
    seated = posture("seated")
    rows = []
    for a in q3:
        angles = {**seated, **sagittal_posture(*a)}
        rows.append([angles[n] for n in names])
    Q = np.array(rows)
    tt = np.r_[0.0, hold + t, hold + t[-1] + end_hold]
    Q = np.vstack([[seated[n] for n in names], Q, Q[-1]])
    V = np.gradient(Q, tt, axis=0)
    V[0] = V[-1] = 0.0
    return PiecewisePolynomial.FirstOrderHold(tt, np.hstack([Q, V]).T)


def build(station: Station, scenario, prepared: StandUpPrepared) -> StandUpHandles:
    """The trajectory source on the plant's desired-state input; logs ``desired_state``."""
    cfg = scenario.task
    builder, plant, model = station.builder, station.plant, station.model
    names = station.joint_names
    p = prepared
    traj = joint_trajectory(names, p.t, p.q, cfg.start_hold, cfg.end_hold)
    source = builder.AddSystem(TrajectorySource(traj))
    source.set_name("hoap3.standup_source")
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    seated = posture("seated")
    return StandUpHandles(np.array([seated[n] for n in names]),
                          {"desired_state": source.get_output_port()}, desired_state_traj=traj,
                          t=cfg.start_hold + p.t, q=p.q, qd=p.qd, qdd=p.qdd,
                          recorded_zmp=p.recorded_zmp, params=p.params,
                          identification=p.identification, setup=cfg.learning_model,
                          zmp_margin=cfg.zmp_margin)


def metrics(handles, logs: dict) -> dict:
    return standup_metrics(handles, logs)


def failure(handles, metrics: dict) -> str | None:
    if metrics["stood_up"]:
        return None
    return (f"did not stand up: torso at {metrics['final_torso_height_m']:.3f} m (posture: "
            f"{metrics['final_posture_torso_height_m']:.3f} m), tilted "
            f"{metrics['final_torso_tilt_deg']:.1f} deg, seat-off at "
            f"{metrics['seat_off_time_s']} s")


def plots(handles, logs: dict, plots_dir) -> list:
    return standup_plots(handles, logs, plots_dir)


def standup_metrics(handles, logs: dict) -> dict:
    """The stand-up metrics of the module docstring."""
    s = handles.task
    t = logs["t"]
    mg = robot_mass(handles) * GRAVITY
    seat = logs["other_normal_force"][:, 0]
    loaded = np.flatnonzero(seat > 0.01 * mg)
    seat_off = float(t[loaded[-1] + 1]) if loaded.size and loaded[-1] + 1 < len(t) else None
    z = trunk_heights(handles, logs["state"])
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, logs["state"][-1])
    R = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(TRUNK_BODY, model)).rotation()
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, R.matrix()[2, 2]))))
    # The final posture's own trunk height, from the last commanded state.
    plant.SetPositions(context, model, _positions_on_floor(handles, logs))
    z_target = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(TRUNK_BODY, model)).translation()[2]
    fz_end = logs["normal_force"][-1, 0]
    stood = (abs(z[-1] - z_target) < 0.010 and tilt < 10.0 and seat[-1] < 0.01 * mg
             and abs(fz_end / mg - 1.0) < 0.05)
    out = {
        "stood_up": bool(stood),
        "seat_off_time_s": seat_off,
        "final_torso_height_m": float(z[-1]),
        "final_posture_torso_height_m": float(z_target),
        "final_torso_tilt_deg": tilt,
    }
    if seat_off is None:
        out.update(cop_margin_min_after_seat_off_m=None, model_zmp_vs_cop_mae_m=None,
                   recorded_zmp_vs_cop_mae_m=None)
        return out
    after = t >= seat_off
    out["cop_margin_min_after_seat_off_m"] = float(np.nanmin(logs["support_margin"][after, 0]))
    # CoP x relative to the ankles (the soles' frames), against the 3-link ZMP in the motion.
    ankle_x = _ankle_x(handles, logs["state"][after])
    cop_x = logs["cop_W"][after, 0] - ankle_x
    in_motion = (t[after] >= s.t[0]) & (t[after] <= s.t[-1])
    if np.any(in_motion):
        model_zmp = triple_pendulum_zmp(s.params, s.q, s.qd, s.qdd)
        tt = t[after][in_motion]
        out["model_zmp_vs_cop_mae_m"] = float(np.mean(np.abs(
            np.interp(tt, s.t, model_zmp) - cop_x[in_motion])))
        out["recorded_zmp_vs_cop_mae_m"] = (float(np.mean(np.abs(
            np.interp(tt, s.t, s.recorded_zmp) - cop_x[in_motion])))
            if s.recorded_zmp is not None else None)
    else:
        out["model_zmp_vs_cop_mae_m"] = out["recorded_zmp_vs_cop_mae_m"] = None
    out.update(_reward_means(handles, logs))
    ident = s.identification
    out["learning_model"] = None if ident is None else {
        "lengths_m": list(ident.params.lengths), "masses_kg": list(ident.params.masses),
        "zmp_mae_m": ident.zmp_mae_m, "table_3_1_zmp_mae_m": ident.thesis_zmp_mae_m,
        "setup": s.setup, "zmp_margin_m": s.zmp_margin}
    return out


def _reward_means(handles, logs) -> dict:
    """The learning's reward (eq. 3.26) of the commanded and of the simulated motion."""
    from hoap_drake.learning.standup.problems import RobotStandup
    from hoap_drake.robot.reduced import triple_pendulum_inverse_dynamics

    s = handles.task
    spec = RobotStandup().reward_spec()
    model_zmp = triple_pendulum_zmp(s.params, s.q, s.qd, s.qdd)
    tau = triple_pendulum_inverse_dynamics(s.params, s.q, s.qd, s.qdd)
    commanded = float(reward_profile(spec, s.t - s.t[0], model_zmp, tau).mean)
    t = logs["t"]
    window = (t >= s.t[0]) & (t <= s.t[-1])
    q_sim = _sagittal_angles(handles, logs["state"][window])
    q_sim, qd_sim, qdd_sim = smooth_derivatives(t[window], q_sim, cutoff_hz=5.0)
    tau_sim = triple_pendulum_inverse_dynamics(s.params, q_sim, qd_sim, qdd_sim)
    cop_x = logs["cop_W"][window, 0] - _ankle_x(handles, logs["state"][window])
    # Seated, the floor's CoP is the feet's only; the reward's ZMP weight starts near zero there.
    cop_x = np.nan_to_num(cop_x, nan=0.0)
    simulated = float(reward_profile(spec, t[window] - s.t[0], cop_x, tau_sim).mean)
    return {"reward_mean_commanded": commanded, "reward_mean_simulated": simulated}


def _sagittal_angles(handles, states) -> np.ndarray:
    """The right leg's shank and thigh and the trunk's angles from the vertical, (K, 3) rad."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    bodies = [plant.GetBodyByName(n, model) for n in ("RLEG_LINK6", "RLEG_LINK4", "RLEG_LINK3")]
    trunk = plant.GetBodyByName(TRUNK_BODY, model)
    out = np.empty((len(states), 3))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, x)
        ankle, knee, hip = (plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies)
        R = plant.EvalBodyPoseInWorld(context, trunk).rotation().matrix()
        out[k] = (math.atan2(knee[0] - ankle[0], knee[2] - ankle[2]),
                  math.atan2(hip[0] - knee[0], hip[2] - knee[2]),
                  math.atan2(R[0, 2], R[2, 2]))
    return out


def _positions_on_floor(handles, logs):
    from hoap_drake.robot.hoap3 import standing_base_pose

    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    angles = dict(zip(handles.joint_names, logs["desired_state"][-1, :len(handles.joint_names)]))
    X_WB = standing_base_pose(plant, context, model, angles)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("WAIST_LINK", model), X_WB)
    return plant.GetPositions(context, model)


def _ankle_x(handles, states):
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    frames = [plant.GetFrameByName(n, model) for n in ("RLEG_SOLE", "LLEG_SOLE")]
    out = np.empty(len(states))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, x)
        out[k] = np.mean([f.CalcPoseInWorld(context).translation()[0] for f in frames])
    return out


def standup_plots(handles, logs: dict, plots_dir) -> list:
    """Fig. 3.13 style: the 3-link model's ZMP, the real robot's measured ZMP and the simulated
    CoP (x from the ankles), with the seat's share of the weight."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hoap_drake.io import save_figure_atomic

    s = handles.task
    t = logs["t"]
    mg = robot_mass(handles) * GRAVITY
    loaded = logs["normal_force"][:, 0] > 0.05 * mg
    cop_x = np.where(loaded, logs["cop_W"][:, 0] - _ankle_x(handles, logs["state"]), np.nan)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax = axes[0]
    ax.axhspan(-0.040 * 1e3, 0.068 * 1e3, color="0.92", lw=0, label="sole (heel to toe)")
    model_zmp = triple_pendulum_zmp(s.params, s.q, s.qd, s.qdd)
    ax.plot(s.t, model_zmp * 1e3, "C0", label="3-link model ZMP (the learning model)")
    if s.recorded_zmp is not None:
        ax.plot(s.t, s.recorded_zmp * 1e3, "C1", lw=0.8, label="real HOAP-3, measured ZMP")
    ax.plot(t, cop_x * 1e3, "C2", label="simulated CoP (floor)")
    ax.set_ylabel("x from the ankle (mm)")
    ax.set_ylim(-120, 120)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, alpha=0.3)
    axes[1].plot(t, logs["other_normal_force"][:, 0] / mg, label="seat")
    axes[1].plot(t, logs["normal_force"][:, 0] / mg, label="floor")
    axes[1].set_ylabel("force / m g")
    axes[1].set_xlabel("time (s)")
    axes[1].legend(fontsize=7)
    axes[1].grid(True, alpha=0.3)
    fig.suptitle("standing up from the chair: model, real robot and simulation (fig. 3.13)")
    path = save_figure_atomic(fig, Path(plots_dir) / "standup_zmp.png")
    plt.close(fig)
    return [path]
