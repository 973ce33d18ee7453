"""The fractional_full task (issue 16, thesis 7.3): PID and PI^lambda D^mu on the full HOAP-3.

HOAP-3 stands up from the chair in contact (the ``stand_up`` scenario's station, world and
recorded motion) with its six sagittal leg joints (hip, knee, ankle pitch of both legs) under
a torque-level controller instead of their in-plant PD (`full_robot.zero_driven_pd_gains`):
the decentralised PID or PI^lambda D^mu of `robust_tuning.decentralised_gains` (one discrete
``LinearSystem`` at 1 kHz, pendulum errors ``e = q_ref - q`` from the ``pendulum_angles``
map, torques ``tau = -u / 2`` per leg), or chapter 5's gain-scheduled full-matrix controller.
The other joints keep their PD.

The experiment (`run`): tune four ways, {PID, PI^lambda D^mu} x {on the 3-link model (linear
region loops, worst case over the regions and seeded mismatches), on the full plant (the
chair stand-up simulated, worst case over nominal and the mismatch loads, the torque limits
a DE constraint)}; rerun chapter 5's per-region tuning with the robust fitness (mass margins,
sweep); run every controller and the in-plant PD on the full robot nominal, +1 kg per
pendulum link (0.5 kg at each knee and hip, 1 kg on the trunk) and +1 kg on the trunk only;
and the full-robot mismatch sweep (added mass per link x the trunk mass's height), all
through the project's executor. Metrics per run (`run_metrics`): stood up or failed (when),
RMS and peak tracking error per driven joint (100 Hz log), peak commanded and applied torque
over the manual's peak (every 1 ms step), CoP margin after seat-off. A controller whose commanded torque grows past
``divergence_torque_ratio`` times the manual's peak fails the run as "controller unstable at
t = ... s" (a named failure, not a hang).
Derivations and findings: docs/fractional_full.md

No ``from __future__ import annotations`` here: the config dataclasses are loaded by
``yaml_load_typed``.
"""

import copy
import dataclasses
import functools
import logging
import math
import time
import typing
from pathlib import Path

import numpy as np

from hoap_drake.control.controllers import ApproximationConfig, FopidGains, FractionalPidController
from hoap_drake.control.full_robot import (
    DRIVEN_JOINTS,
    AddPendulumStateMap,
    ConnectLegPitchController,
    desired_pendulum_map,
    zero_driven_pd_gains,
)
from hoap_drake.control.robust_tuning import (
    RobustFitnessConfig,
    check_band_for_period,
    check_controller_orders,
    decentralised_bounds,
    decentralised_gains,
    mismatch_cases,
    solve_batch_de,
    tune_decentralised_reduced,
    tune_region_robust,
)
from hoap_drake.control.scheduling import GainScheduledController, Schedule
from hoap_drake.errors import ConfigError, HoapDrakeError, require_number
from hoap_drake.robot.hoap3 import TRUNK_BODY
from hoap_drake.robot.joints import joint as joint_spec
from hoap_drake.scenarios import stand_up
from hoap_drake.scenarios.task_defaults import no_preparation as prepare  # noqa: F401
from hoap_drake.seeds import derive_seeds

__all__ = ["FractionalFullTask", "ControllerSpec", "Load", "RunCase", "run_case", "run"]

NAME = "fractional_full"
USES_ROBOT = False
STANDALONE = True
log = logging.getLogger(__name__)
KINDS = ("pid", "fopid")


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class DeBudget:
    """One DE run's size and box (the decentralised gains per joint, in the pendulum's
    generalised-force units: each leg's joint gets half).

    Attributes:
      population: members; generations: after the initial population (the thesis: 50).
      kp_max, ki_max, kd_max: upper bounds (lower: 0), N m/rad, N m/(rad s^lambda), N m s^mu/rad.
      lam_range, mu_range: the orders' box, within (0, 1).
    """

    population: int = 8
    generations: int = 3
    kp_max: float = 1500.0
    ki_max: float = 3000.0
    kd_max: float = 40.0
    lam_range: list[float] = dataclasses.field(default_factory=lambda: [0.3, 0.99])
    mu_range: list[float] = dataclasses.field(default_factory=lambda: [0.3, 0.99])


@dataclasses.dataclass
class Chapter5Rerun:
    """Chapter 5's per-region full-matrix tuning rerun with the robust fitness.

    Attributes:
      enabled: run it. scenario: the ``FractionalTask`` scenario whose config it reuses.
      population, generations: the DE budget per region; null: chapter 5's own (its
        ``tuning.popsize`` x the parameter count, ``tuning.maxiter``; the thesis: 50), so the
        rerun differs from chapter 5 in the fitness alone (and chapter 5's nominal-fitness
        tuning is rerun beside it, same seeds, for the comparison).
      sweep: run that scenario's mismatch sweep on the tuned gains.
    """

    enabled: bool = True
    scenario: str = "fractional"
    population: typing.Optional[int] = None
    generations: typing.Optional[int] = None
    sweep: bool = True

    def budget_is_chapter5(self) -> bool:
        """Chapter 5's own budget: its nominal-fitness tuning is rerun beside for comparison."""
        return self.population is None and self.generations is None


@dataclasses.dataclass
class FullSweep:
    """The mismatch sweep on the full robot: kg added per pendulum link x the height of the
    trunk's share above the waist axis (m; the trunk's own COM is 0.084 m above it)."""

    enabled: bool = True
    added_mass: list[float] = dataclasses.field(default_factory=lambda: [0.0, 1.0, 2.0])
    payload_height: list[float] = dataclasses.field(default_factory=lambda: [0.084, 0.2])


@dataclasses.dataclass
class FractionalFullTask:
    """The experiment of the module docstring; a scenario's ``task: !FractionalFullTask``.

    Attributes:
      stand_up: the chair stand-up scenario (a ``sims/`` name or a path) giving the world,
        the robot and the recorded motion.
      time_step: controller period, s.
      approximation: the fractional operators' approximation.
      start_gains: DE's start, ``[kp (ankle, knee, hip), ki (3), kd (3)]``; the default is the
        in-plant PD's equivalent (200 N m/rad, 5 N m s/rad per joint and leg) plus an integral.
      start_orders: ``[lambda, mu]`` of the fractional start.
      reduced_tuning, full_tuning: DE budgets on the 3-link model and on the full plant.
      robust: the 3-link fitness' mismatch cases.
      full_cases: kg added per pendulum link in the full-plant fitness' cases (worst case).
      tuning_start_hold, tuning_end_hold: the seated and standing holds of the full-plant
        tuning runs, s (shorter than the benchmark's).
      divergence_torque_ratio: a commanded torque beyond this times the manual's peak fails
        the run as an unstable controller.
      chapter5: the reduced-model rerun; sweep: the full-robot sweep.
      executor, workers: the executor of the full-plant runs (``serial``, ``processes``,
        ``dask``).
      record: a Meshcat recording of the nominal run of the full-plant-tuned fractional
        controller.
    """

    stand_up: str = "stand_up"
    time_step: float = 0.001
    approximation: ApproximationConfig = dataclasses.field(
        default_factory=lambda: ApproximationConfig(method="oustaloup"))
    start_gains: list[float] = dataclasses.field(default_factory=lambda: [
        400.0, 400.0, 400.0, 800.0, 800.0, 800.0, 10.0, 10.0, 10.0])
    start_orders: list[float] = dataclasses.field(default_factory=lambda: [0.9, 0.9])
    reduced_tuning: DeBudget = dataclasses.field(
        default_factory=lambda: DeBudget(population=30, generations=30))
    full_tuning: DeBudget = dataclasses.field(default_factory=DeBudget)
    robust: RobustFitnessConfig = dataclasses.field(default_factory=RobustFitnessConfig)
    full_cases: list[float] = dataclasses.field(default_factory=lambda: [0.0, 1.0])
    tuning_start_hold: float = 0.3
    tuning_end_hold: float = 1.0
    divergence_torque_ratio: float = 20.0
    chapter5: Chapter5Rerun = dataclasses.field(default_factory=Chapter5Rerun)
    sweep: FullSweep = dataclasses.field(default_factory=FullSweep)
    executor: str = "processes"
    workers: int = 2
    record: bool = True


def _check_budget(b: DeBudget, where: str) -> None:
    require_number(b.population, f"{where}.population", 5, 1000, integer=True,
                   why="DE needs 5 members to mutate")
    require_number(b.generations, f"{where}.generations", 1, 1000, integer=True)
    for name in ("kp_max", "ki_max", "kd_max"):
        require_number(getattr(b, name), f"{where}.{name}", 0.0, 1e6, lo_open=True)
    for name in ("lam_range", "mu_range"):
        r = getattr(b, name)
        if len(r) != 2:
            raise ConfigError(f"{where}.{name}: expected [min, max], got {r!r}")
        for v in r:
            check_controller_orders(v, 1.0, f"{where}.{name}")
        if r[0] > r[1]:
            raise ConfigError(f"{where}.{name}: min {r[0]} above max {r[1]}")


def validate_task(c: FractionalFullTask, where: str = "task") -> None:
    """ConfigError naming the field for what the typed loader cannot check."""
    require_number(c.time_step, f"{where}.time_step", 1e-4, 0.01, unit="s")
    try:
        c.approximation.validate(f"{where}.approximation")
    except HoapDrakeError as e:
        raise ConfigError(str(e)) from e
    check_band_for_period(c.approximation, c.time_step, f"{where}.approximation")
    if len(c.start_gains) != 9:
        raise ConfigError(f"{where}.start_gains: expected 9 numbers (kp, ki, kd of ankle, knee, "
                          f"hip), got {len(c.start_gains)}")
    for k, v in enumerate(c.start_gains):
        require_number(v, f"{where}.start_gains[{k}]", 0.0, 1e6)
    if len(c.start_orders) != 2:
        raise ConfigError(f"{where}.start_orders: expected [lambda, mu]")
    check_controller_orders(*c.start_orders, where=f"{where}.start_orders")
    _check_budget(c.reduced_tuning, f"{where}.reduced_tuning")
    _check_budget(c.full_tuning, f"{where}.full_tuning")
    c.robust.validate(f"{where}.robust")
    if not c.full_cases:
        raise ConfigError(f"{where}.full_cases: give at least one load (0.0: nominal)")
    for k, v in enumerate(c.full_cases):
        require_number(v, f"{where}.full_cases[{k}]", 0.0, 5.0, unit="kg")
    require_number(c.tuning_start_hold, f"{where}.tuning_start_hold", 0.0, 10.0, unit="s")
    require_number(c.tuning_end_hold, f"{where}.tuning_end_hold", 0.0, 10.0, unit="s")
    require_number(c.divergence_torque_ratio, f"{where}.divergence_torque_ratio", 1.0, 1e6,
                   lo_open=True)
    if c.chapter5.population is not None:
        require_number(c.chapter5.population, f"{where}.chapter5.population", 5, 1000,
                       integer=True)
    if c.chapter5.generations is not None:
        require_number(c.chapter5.generations, f"{where}.chapter5.generations", 1, 1000,
                       integer=True)
    for k, v in enumerate(c.sweep.added_mass):
        require_number(v, f"{where}.sweep.added_mass[{k}]", 0.0, 5.0, unit="kg")
    for k, v in enumerate(c.sweep.payload_height):
        require_number(v, f"{where}.sweep.payload_height[{k}]", -0.1, 0.5, unit="m")
    if c.executor not in ("serial", "processes", "dask"):
        raise ConfigError(f"{where}.executor {c.executor!r}: expected serial, processes or dask")
    require_number(c.workers, f"{where}.workers", 1, 256, integer=True)


# --------------------------------------------------------------------------------------------
# One run on the full robot
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """What drives the six leg pitch joints: ``pd`` (the in-plant PD, the baseline), one
    ``FopidGains`` for the whole run (``gains`` of length 1), or one per region of the motion
    (``region_times``: the regions' boundaries in s from the motion's start), with its own
    ``approximation`` (None: the run's)."""

    label: str
    gains: tuple = ()
    region_times: tuple = ()
    approximation: typing.Optional[ApproximationConfig] = None

    @property
    def driven(self) -> bool:
        return bool(self.gains)


@dataclasses.dataclass(frozen=True)
class Load:
    """Mass added to the full robot: ``per_link`` kg per pendulum link (half at each knee and
    each hip joint, all of it on the trunk) and ``trunk`` kg more on the trunk, at
    ``height`` m above the waist axis."""

    label: str = "nominal"
    per_link: float = 0.0
    trunk: float = 0.0
    height: float = 0.084


@dataclasses.dataclass(frozen=True)
class RunCase:
    """One picklable full-robot run (for the executor)."""

    scenario: str
    controller: ControllerSpec
    load: Load
    approximation: ApproximationConfig
    time_step: float
    divergence_torque_ratio: float
    start_hold: float | None = None
    end_hold: float | None = None
    record: bool = False


@functools.lru_cache(maxsize=8)
def _load_scenario(name_or_path: str):
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario

    return load_scenario(resolve_scenario(name_or_path)[1])


def chair_scenario(case: RunCase):
    """The chair scenario of ``case`` with its holds (``simulation_duration`` to match)."""
    scenario = copy.deepcopy(_load_scenario(case.scenario))
    if not isinstance(scenario.task, stand_up.StandUpTask):
        raise ConfigError(f"stand_up: {case.scenario!r} is not a stand-up scenario "
                          f"(task {type(scenario.task).__name__})")
    if case.start_hold is not None:
        scenario.task.start_hold = case.start_hold
    if case.end_hold is not None:
        scenario.task.end_hold = case.end_hold
    scenario.simulation_duration = stand_up.standup_duration(scenario)
    scenario.record = case.record
    return scenario


class _ControlledStandUp:
    """The stand-up task module with the six leg pitch joints under ``case.controller``
    (the task interface of `hoap_drake.scenarios.tasks` that `BuildStation` uses)."""

    NAME = NAME

    def __init__(self, case: RunCase):
        self.case = case
        self.peaks = None

    def prepare(self, scenario, context):
        return stand_up.prepare(scenario, context)

    def before_finalize(self, scenario, prepared):
        case = self.case

        def hook(plant):
            _add_load(plant, plant.GetModelInstanceByName(scenario.robot.model_instance),
                      case.load)
            if case.controller.driven:
                zero_driven_pd_gains(plant)

        return hook

    def build(self, station, scenario, prepared):
        handles = stand_up.build(station, scenario, prepared)
        case = self.case
        builder, plant, model = station.builder, station.plant, station.model
        self.peaks = _TorquePeaks(plant, model, station.joint_names, case.divergence_torque_ratio)
        handles.monitors.append(self.peaks.monitor)
        if not case.controller.driven:
            return handles
        from pydrake.systems.primitives import MatrixGain

        reference = builder.AddSystem(MatrixGain(desired_pendulum_map(plant, model)))
        reference.set_name("pendulum_reference")
        builder.Connect(handles.log_ports["desired_state"], reference.get_input_port())
        gains = list(case.controller.gains)
        approximation = case.controller.approximation or case.approximation
        check_band_for_period(approximation, case.time_step, f"{case.controller.label}")
        if len(gains) == 1:
            controller = FractionalPidController(gains[0], approximation, case.time_step)
        else:
            hold = scenario.task.start_hold
            times = [0.0] + [hold + t for t in case.controller.region_times[1:-1]] + [
                scenario.simulation_duration]
            controller = GainScheduledController(gains, Schedule(tuple(times)),
                                                 approximation, case.time_step)
        builder.AddSystem(controller)
        controller.set_name("hoap3.leg_pitch_controller")
        builder.Connect(reference.get_output_port(), controller.GetInputPort("reference"))
        state_map = AddPendulumStateMap(builder, plant, model)
        torque_map = ConnectLegPitchController(builder, plant, model, controller, state_map)
        handles.log_ports["commanded_torque"] = torque_map.get_output_port()
        handles.log_ports["pendulum_reference"] = reference.get_output_port()
        self.peaks.torque_map = torque_map
        return handles


def _add_load(plant, model, load: Load) -> None:
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import SpatialInertia

    def weld(body_name, mass, z, tag):
        if mass <= 0:
            return
        # In the robot's own instance: the stand-up metrics weigh the robot with its load.
        body = plant.AddRigidBody(f"load_{tag}", model,
                                  SpatialInertia.SolidBoxWithMass(mass, 0.03, 0.03, 0.03))
        plant.WeldFrames(plant.GetBodyByName(body_name, model).body_frame(), body.body_frame(),
                         RigidTransform([0.0, 0.0, z]))

    for side in ("R", "L"):
        weld(f"{side}LEG_LINK4", 0.5 * load.per_link, 0.0, f"{side}_knee")
        weld(f"{side}LEG_LINK3", 0.5 * load.per_link, 0.0, f"{side}_hip")
    weld(TRUNK_BODY, load.per_link + load.trunk, load.height, "trunk")


class _TorquePeaks:
    """A monitor (checked at every 1 ms step, not at the 100 Hz log) keeping each driven
    joint's peak |torque| over the manual's peak, commanded (the ``joint_torques`` output; the
    in-plant PD's own torque when there is none) and applied (the plant's net actuation); and
    failing the run as "controller unstable at t = ..." when a command exceeds ``ratio``
    times the peak or stops being finite."""

    def __init__(self, plant, model, names, ratio: float):
        self.plant, self.model, self.ratio = plant, model, float(ratio)
        self.names = list(names)
        self.idx = [self.names.index(n) for n in DRIVEN_JOINTS]
        self.limit = np.array([joint_spec(n).torque_peak for n in self.names])
        self.torque_map = None
        self.commanded = np.zeros(len(DRIVEN_JOINTS))
        self.applied = np.zeros(len(DRIVEN_JOINTS))

    def monitor(self, root_context):
        ctx = self.plant.GetMyContextFromRoot(root_context)
        applied = self.plant.get_net_actuation_output_port(self.model).Eval(ctx)
        self.applied = np.maximum(self.applied, np.abs(applied[self.idx]) / self.limit[self.idx])
        if self.torque_map is None:
            self.commanded = self.applied
            return None
        tau = self.torque_map.get_output_port().Eval(
            self.torque_map.GetMyContextFromRoot(root_context))
        r = np.abs(tau) / self.limit
        if np.all(np.isfinite(tau)):
            self.commanded = np.maximum(self.commanded, r[self.idx])
        if not np.all(np.isfinite(tau)) or np.max(r) > self.ratio:
            k = int(np.nanargmax(np.where(np.isfinite(r), r, np.inf)))
            return (f"controller unstable at t = {root_context.get_time():.3f} s: commanded "
                    f"{tau[k]:.3g} N m on {self.names[k]}, more than {self.ratio:g} times its "
                    f"{self.limit[k]:g} N m peak")
        return None


def run_metrics(handles, logs: dict, monitor, peaks: _TorquePeaks, sim_time: float) -> dict:
    """The metrics of the module docstring for one run (tracking errors from the 100 Hz log,
    torque peaks from every 1 ms step)."""
    names = list(handles.joint_names)
    idx = [names.index(n) for n in DRIVEN_JOINTS]
    plant, model = handles.plant, handles.model
    q_pos = [plant.GetJointByName(n, model).position_start() for n in DRIVEN_JOINTS]
    t = logs["t"]
    q = logs["state"][:, q_pos]
    q_des = logs["desired_state"][:, idx]
    err = q_des - q
    try:
        su = stand_up.standup_metrics(handles, logs)
    except (ValueError, IndexError, HoapDrakeError):
        if monitor.failure is None:
            raise
        # A failed run stopped before the samples the stand-up metrics need.
        su = {"stood_up": False, "seat_off_time_s": None, "cop_margin_min_after_seat_off_m": None}
    dt = float(np.mean(np.diff(t))) if t.size > 1 else 0.0
    return {
        "stood_up": bool(su["stood_up"]) and monitor.failure is None,
        "failure": monitor.failure,
        "failure_time_s": monitor.failure_time,
        "seat_off_time_s": su["seat_off_time_s"],
        "sim_time_s": float(sim_time),
        "rms_error_rad": dict(zip(DRIVEN_JOINTS, np.sqrt(np.mean(err ** 2, axis=0)).tolist())),
        "peak_error_rad": dict(zip(DRIVEN_JOINTS, np.max(np.abs(err), axis=0).tolist())),
        "ise_rad2s": float(np.sum(err ** 2) * dt),
        "peak_commanded_torque_ratio": float(np.max(peaks.commanded)),
        "peak_applied_torque_ratio": float(np.max(peaks.applied)),
        "peak_commanded_torque_ratio_by_joint": dict(zip(DRIVEN_JOINTS,
                                                         peaks.commanded.tolist())),
        "cop_margin_min_after_seat_off_m": su.get("cop_margin_min_after_seat_off_m"),
    }


def run_case(case: RunCase) -> dict:
    """Simulate one `RunCase`; its metrics (and ``wall_time_s``, ``realtime_factor``); with
    ``record``, the Meshcat HTML under ``recording_html``."""
    from hoap_drake.scenarios import metrics as metrics_module
    from hoap_drake.scenarios.runner import RunOptions, prepare_context, simulate
    from hoap_drake.scenarios.station import make_meshcat

    scenario = chair_scenario(case)
    module = _ControlledStandUp(case)
    meshcat = make_meshcat() if case.record else None
    context = prepare_context(RunOptions(cache_dir=None))
    handles, simulator, wall = simulate(scenario, meshcat=meshcat, context=context,
                                        module=module, phase=f"{case.controller.label} "
                                        f"{case.load.label}")
    logs = metrics_module.collect_logs(handles, simulator.get_context())
    out = run_metrics(handles, logs, handles.monitor, module.peaks,
                      simulator.get_context().get_time())
    out.update(controller=case.controller.label, load=case.load.label, wall_time_s=wall,
               realtime_factor=out["sim_time_s"] / wall if wall > 0 else None,
               planned_duration_s=scenario.simulation_duration)
    if meshcat is not None:
        out["recording_html"] = meshcat.StaticHtml()
    return out


def tuning_cost(metrics: dict, duration: float) -> float:
    """The full-plant fitness of one run: the ISE of the six driven joints (rad^2 s), plus
    10 (1 + the unfinished fraction) for a failure and 5 for not standing up."""
    cost = metrics["ise_rad2s"]
    if metrics["failure"] is not None:
        t = metrics["failure_time_s"] or 0.0
        cost += 10.0 * (1.0 + max(0.0, duration - t) / duration)
    elif not metrics["stood_up"]:
        cost += 5.0
    return float(cost)


# --------------------------------------------------------------------------------------------
# The experiment
# --------------------------------------------------------------------------------------------
def _executor(c: FractionalFullTask):
    from hoap_drake.parallel.executor import make_executor

    return make_executor(c.executor, c.workers if c.executor != "serial" else None)


def _case(c: FractionalFullTask, scenario: str, controller, load, tuning=False, record=False):
    return RunCase(scenario, controller, load, c.approximation, c.time_step,
                   c.divergence_torque_ratio,
                   c.tuning_start_hold if tuning else None, c.tuning_end_hold if tuning else None,
                   record)


def _bounds(c: FractionalFullTask, kind: str, budget: DeBudget):
    return decentralised_bounds(kind, budget.kp_max, budget.ki_max, budget.kd_max,
                                budget.lam_range, budget.mu_range)


def _x0(c: FractionalFullTask, kind: str):
    return list(c.start_gains) + (list(c.start_orders) if kind == "fopid" else [])


def reduced_setup(c: FractionalFullTask, scenario_name: str, seed: int):
    """The chapter-5 ``Setup`` of the chair motion: the recorded stand-up's smoothed 3-link
    angles every 0.1 s as knots, three equal regions, table 3.1's model."""
    from hoap_drake.control.experiment import FractionalTask, ReferenceConfig, prepare as prep
    from hoap_drake.scenarios.runner import RunOptions, prepare_context

    scenario = _load_scenario(scenario_name)
    prepared = stand_up.prepare(scenario, prepare_context(RunOptions(cache_dir=None)))
    t_end = float(prepared.t[-1])
    times = np.linspace(0.0, t_end, max(4, int(round(t_end / 0.1)) + 1))
    knots = np.array([np.interp(times, prepared.t, prepared.q[:, k]) for k in range(3)]).T
    task = FractionalTask(time_step=c.time_step, approximation=c.approximation,
                          reference=ReferenceConfig(duration=t_end, n_regions=3,
                                                    knot_times=times.tolist(),
                                                    knots_deg=np.degrees(knots).tolist()))
    return prep(task, seed)


def tune_full_plant(c: FractionalFullTask, kind: str, executor, seed: int,
                    scenario: str, quiet: bool = True) -> dict:
    """DE of the decentralised controller on the full plant (the chair stand-up): fitness
    the worst `tuning_cost` over ``full_cases``; the peak commanded torque over the manual's
    peak, worst case, constrained to <= 1."""
    budget = c.full_tuning
    loads = [Load(f"+{m:g} kg per link", per_link=m) for m in c.full_cases]
    timing = {"candidates": 0, "wall_s": 0.0}

    def batch(X):
        start = time.perf_counter()
        cases = [_case(c, scenario, ControllerSpec(kind, (decentralised_gains(x, kind),)),
                       load, tuning=True) for x in X for load in loads]
        results = executor(run_case, cases)
        timing["candidates"] += len(X)
        timing["wall_s"] += time.perf_counter() - start
        cost = np.empty(len(X))
        ratio = np.empty(len(X))
        for i in range(len(X)):
            rs = results[i * len(loads):(i + 1) * len(loads)]
            cost[i] = max(tuning_cost(r, r["planned_duration_s"]) for r in rs)
            ratio[i] = max(r["peak_commanded_torque_ratio"] for r in rs)
        return {"cost": cost, "torque_ratio": ratio}

    result = solve_batch_de(batch, _bounds(c, kind, budget), seed=seed,
                            population_size=budget.population, generations=budget.generations,
                            x0=_x0(c, kind), torque_limited=True,
                            description=f"{kind} on the full plant", progress=not quiet)
    gains = decentralised_gains(result.x, kind)
    return {"gains": gains, "x": result.x.tolist(), "cost": result.cost,
            "feasible": result.feasible, "history": result.history,
            "evaluations": result.evaluations, "generations": result.generations,
            "wall_time_s": result.wall_time_s,
            "candidates_simulated": timing["candidates"],
            "wall_per_candidate_s": timing["wall_s"] / max(1, timing["candidates"]),
            "runs_per_candidate": len(loads)}


def tune_reduced(c: FractionalFullTask, kind: str, setup, seed: int) -> dict:
    """The decentralised controller tuned on the 3-link model (robust fitness)."""
    budget = c.reduced_tuning
    cases = mismatch_cases(setup.nominal, c.robust, seed)
    start = time.perf_counter()
    gains, result = tune_decentralised_reduced(setup, kind, cases, seed, _bounds(c, kind, budget),
                                               _x0(c, kind), population_size=budget.population,
                                               generations=budget.generations)
    return {"gains": gains, "cost": result.cost, "history": result.history,
            "evaluations": result.evaluations, "wall_time_s": time.perf_counter() - start,
            "cases": [label for label, _ in cases]}


@functools.lru_cache(maxsize=2)
def _chapter5_setup(scenario: str, seed: int):
    from hoap_drake.control.experiment import prepare as prep

    return prep(_load_scenario(scenario).task, seed)


def _robust_region(args):
    """One region's robust DE, a picklable task for the map (the worker rebuilds the setup):
    ``(scenario, seed, region, kind, robust config, cases seed, DE seed, population,
    generations)`` -> ``(FopidGains, worst-case cost)``."""
    scenario, seed, i, kind, robust, cases_seed, de_seed, population, generations = args
    setup = _chapter5_setup(scenario, seed)
    cases = mismatch_cases(setup.nominal, robust, cases_seed)
    g, result = tune_region_robust(setup, i, kind, cases, de_seed, population_size=population,
                                   generations=generations)
    return g, float(result.cost)


def rerun_chapter5(c: FractionalFullTask, seed: int, cases_seed: int, mapper,
                   quiet: bool = True) -> dict:
    """Chapter 5's experiment (its scenario, its DE seeds from ``seed``, its budget unless
    ``chapter5`` sets one) tuned twice per region: with chapter 5's nominal fitness and with the
    robust one (worst case over `mismatch_cases` seeded by ``cases_seed``); per fitness and
    kind the mass margins per region and (``chapter5.sweep``) the mismatch sweep's stable
    fraction. Returns ``(metrics, robust gains, setup)``."""
    from hoap_drake.control.experiment import mass_margin, run_sweep, tune_all, tuning_seeds
    from hoap_drake.control.parallel import progress_map

    ch5 = _load_scenario(c.chapter5.scenario).task
    setup = _chapter5_setup(c.chapter5.scenario, int(seed))
    cases = mismatch_cases(setup.nominal, c.robust, cases_seed)
    n = len(setup.points)
    seeds = tuning_seeds(setup.seed, n)
    tasks = [(c.chapter5.scenario, int(seed), i, kind, c.robust, cases_seed, seeds[(kind, i)],
              c.chapter5.population, c.chapter5.generations) for kind in KINDS for i in range(n)]
    start = time.perf_counter()
    robust = progress_map(mapper, _robust_region, tasks, desc="chapter 5, robust DE",
                          quiet=quiet)
    robust_wall = time.perf_counter() - start
    start = time.perf_counter()
    nominal = tune_all(setup, mapper, quiet) if c.chapter5.budget_is_chapter5() else None
    nominal_wall = time.perf_counter() - start
    fits = {"robust": {kind: [robust[k * n + i][0] for i in range(n)]
                       for k, kind in enumerate(KINDS)}}
    if nominal is not None:
        fits["nominal"] = {kind: [r.gains for r in nominal[kind]] for kind in KINDS}
    st = ch5.stability
    out = {"cases": [label for label, _ in cases], "boundaries_s": list(setup.boundaries),
           "tuning_seed": int(setup.seed),
           "wall_time_s": {"robust": robust_wall, "nominal": nominal_wall}}
    for fitness, gains in fits.items():
        out[fitness] = {}
        for kind in KINDS:
            out[fitness][kind] = {
                "gains": [g.as_dict() for g in gains[kind]],
                "mass_margin_kg": [mass_margin(setup, g, p, st.mass_margin_step,
                                               st.mass_margin_max)
                                   for g, p in zip(gains[kind], setup.points)],
            }
        if c.chapter5.sweep:
            sweep = run_sweep(setup, gains, mapper=mapper, quiet=quiet)
            for kind in KINDS:
                out[fitness][kind]["sweep_stable_fraction"] = sweep[kind]["success_rate"]
                out[fitness][kind]["sweep_stable"] = sweep[kind]["stable"]
            out[fitness]["sweep_wall_time_s"] = sweep["wall_time_s"]
    for k, kind in enumerate(KINDS):
        out["robust"][kind]["worst_case_cost"] = [robust[k * n + i][1] for i in range(n)]
        if nominal is not None:
            out["nominal"][kind]["fitness"] = [r.fitness for r in nominal[kind]]
    return out, fits["robust"], setup


BENCH_LOADS = (Load("nominal"), Load("+1 kg per link", per_link=1.0),
               Load("+1 kg on the trunk", trunk=1.0))


def benchmark(c: FractionalFullTask, controllers: list, executor, scenario: str) -> dict:
    """Every controller x `BENCH_LOADS` on the full chair stand-up; then the sweep's stable
    fraction per controller. Returns {label: {load label: metrics}, "sweep": ...}."""
    cases = [_case(c, scenario, ctl, load) for ctl in controllers for load in BENCH_LOADS]
    results = executor(run_case, cases)
    out = {}
    for case, r in zip(cases, results):
        out.setdefault(case.controller.label, {})[case.load.label] = r
    if c.sweep.enabled:
        grid = [Load(f"+{m:g} kg/link @ {h:g} m", per_link=m, height=h)
                for m in c.sweep.added_mass for h in c.sweep.payload_height]
        cases = [_case(c, scenario, ctl, load) for ctl in controllers for load in grid]
        start = time.perf_counter()
        results = executor(run_case, cases)
        wall = time.perf_counter() - start
        sweep = {"added_mass_kg": list(c.sweep.added_mass),
                 "payload_height_m": list(c.sweep.payload_height), "wall_time_s": wall,
                 "n_runs": len(cases)}
        for k, ctl in enumerate(controllers):
            rs = results[k * len(grid):(k + 1) * len(grid)]
            sweep[ctl.label] = {"stood_up": [r["stood_up"] for r in rs],
                                "failure": [r["failure"] for r in rs],
                                "stable_fraction": float(np.mean([r["stood_up"] for r in rs]))}
        out["sweep"] = sweep
    return out


# --------------------------------------------------------------------------------------------
# The task interface
# --------------------------------------------------------------------------------------------
def validate(scenario, where: str) -> None:
    validate_task(scenario.task, where)


def references(scenario) -> list[str]:
    c = scenario.task
    return [c.stand_up] + ([c.chapter5.scenario] if c.chapter5.enabled else [])


def describe(scenario) -> str:
    return scenario.description or ("PID vs PI^lambda D^mu on the full HOAP-3 standing up from "
                                    "the chair, tuned on the 3-link model and on the full plant")


def needs(scenario) -> str | None:
    """The stand-up recording (the chair motion and the 3-link reference)."""
    from hoap_drake.robot.recording import load_hoap3_standup

    try:
        load_hoap3_standup()
    except HoapDrakeError as e:
        return f"needs the HOAP-3 stand-up recording: {e}"
    return None


def build_diagram(scenario):
    """One full-robot diagram: the in-plant PD stand-up with the start gains' PID."""
    from hoap_drake.scenarios.runner import RunOptions, prepare_context
    from hoap_drake.scenarios.station import BuildStation

    c = scenario.task
    case = _case(c, c.stand_up, ControllerSpec("pid start", (decentralised_gains(
        _x0(c, "pid"), "pid"),)), Load())
    module = _ControlledStandUp(case)
    chair = chair_scenario(case)
    prepared = module.prepare(chair, prepare_context(RunOptions(cache_dir=None)))
    return BuildStation(chair, module, prepared).diagram


def run(scenario, name: str, out_dir, context, options) -> dict:
    """The experiment of the module docstring; writes ``summary.json`` (and the recording)."""
    from hoap_drake.control.parallel import make_map
    from hoap_drake.io import run_summary, write_json_atomic, write_text_atomic

    c = scenario.task
    out_dir = Path(out_dir)
    seeds = derive_seeds(scenario.random_seed)
    children = np.random.SeedSequence(seeds.fractional_tuning).spawn(6)
    seed_of = [int(ch.generate_state(1)[0] >> 2) for ch in children]
    start = time.perf_counter()
    stand = c.stand_up
    setup = reduced_setup(c, stand, seed_of[0])
    tuned = {}
    with _executor(c) as executor:
        for k, kind in enumerate(KINDS):
            log.info("tuning %s on the 3-link model", kind)
            tuned[f"{kind}_3link"] = tune_reduced(c, kind, setup, seed_of[1 + k])
        for k, kind in enumerate(KINDS):
            log.info("tuning %s on the full plant", kind)
            tuned[f"{kind}_full"] = tune_full_plant(c, kind, executor, seed_of[3 + k], stand,
                                                    quiet=options.quiet)
        controllers = [ControllerSpec("pd")] + [
            ControllerSpec(label, (t["gains"],)) for label, t in tuned.items()]
        ch5 = None
        if c.chapter5.enabled:
            mapper = make_map("process" if c.executor != "serial" else "serial", c.workers)
            ch5, ch5_gains, ch5_setup = rerun_chapter5(c, seeds.fractional_tuning, seed_of[5],
                                                       mapper, options.quiet)
            if hasattr(mapper, "close"):
                mapper.close()
            for kind in KINDS:
                controllers.append(ControllerSpec(
                    f"{kind}_ch5_scheduled", tuple(ch5_gains[kind]),
                    tuple(float(b) * float(setup.reference.duration) /
                          float(ch5_setup.reference.duration) for b in ch5_setup.boundaries),
                    ch5_setup.config.approximation))
        bench = benchmark(c, controllers, executor, stand)
        record = None
        if c.record and (options.record is None or options.record):
            r = run_case(_case(c, stand, controllers[4], BENCH_LOADS[0], record=True))
            record = r.pop("recording_html")
    wall = time.perf_counter() - start
    metrics = {
        "tuning": {label: {**{k: v for k, v in t.items() if k != "gains"},
                           "gains": t["gains"].as_dict()} for label, t in tuned.items()},
        "chapter5_robust": ch5,
        "benchmark": bench,
        "reduced_regions_s": list(setup.boundaries),
    }
    success = all(not r["failure"] for r in bench.get("pd", {}).values())
    summary = run_summary(name, scenario.random_seed, sim_time_s=None, wall_time_s=wall,
                          failure=None if success else "the in-plant PD baseline failed",
                          metrics=metrics, plots=[], out_dir=out_dir, seeds=seeds.as_dict())
    if record is not None:
        write_text_atomic(out_dir / "recording.html", record)
    write_json_atomic(out_dir / "summary.json", summary)
    return summary
