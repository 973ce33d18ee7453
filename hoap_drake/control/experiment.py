"""Chapter 5's robustness experiment on the triple pendulum (`FractionalTask`, `run`).

Reference and regions (the 6 s stand-up in three regions, each linearised with Drake's
``Linearize``, eq. 5.15-5.16); DE tuning of a MIMO PID and a MIMO PI^lambda D^mu per region;
robustness runs nominal and with 1 kg per link (thesis 5.1, fig. 5.7-5.9) with the stability
criteria (tracking error, frozen-region spectral radius, mass margins); a mass x length
mismatch sweep; the reduced-model gains on the full robot (`full_robot`). Writes
``summary.json``, ``logs.npz``, ``plots/`` and the recording. The scenario layer gives it the
task interface (`hoap_drake.scenarios.fractional`).
Derivations and findings: docs/chapter5.md#the-fractional-experiment

No ``from __future__ import annotations`` here: the config dataclasses are loaded by
``pydrake.common.yaml.yaml_load_typed``, which needs real type objects.
"""

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np

from hoap_drake.control import fractional as fr
from hoap_drake.control.closed_loop import (
    closed_loop_matrices,
    controller_batch,
    discretize_plant,
    spectral_radius,
)
from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    rational_approximation,
)
from hoap_drake.control.figures import experiment_plots
from hoap_drake.control.full_robot import FullRobotConfig
from hoap_drake.control.parallel import make_map, progress_map
from hoap_drake.control.pendulum_loop import BuildPendulumLoop, simulate_pendulum_loop
from hoap_drake.control.reference import StandupReference, reference_from_knots, standup_reference
from hoap_drake.control.scheduling import (
    Schedule,
    check_intervals,
    equal_regions,
    linearize_triple_pendulum,
    operating_points,
)
from hoap_drake.control.tuning import TuningConfig, TuningResult, region_problem, tune
from hoap_drake.errors import ConfigError, HoapDrakeError
from hoap_drake.io import (
    run_summary,
    write_json_atomic,
    write_npz_atomic,
    write_text_atomic,
)
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

__all__ = [
    "FractionalTask",
    "run",
    "Setup",
    "prepare",
    "tune_all",
    "mass_margin",
    "run_sweep",
]

log = logging.getLogger(__name__)

KINDS = ("pid", "fopid")
LABELS = {"pid": "PID", "fopid": "PI^lambda D^mu"}


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class PlantConfig:
    """The nominal triple pendulum: link lengths (m) and tip masses (kg), thesis table 3.1."""

    lengths: list[float] = dataclasses.field(
        default_factory=lambda: list(HOAP3_TRIPLE_PENDULUM.lengths))
    masses: list[float] = dataclasses.field(
        default_factory=lambda: list(HOAP3_TRIPLE_PENDULUM.masses))


@dataclasses.dataclass
class ReferenceConfig:
    """The stand-up reference and its regions.

    Attributes:
      duration: s (the thesis: 6).
      n_regions: equal regions when ``regions`` is empty (the thesis: 3).
      regions: explicit ``[[start, end], ...]`` intervals in s, which must tile ``[0,
        duration]`` without gaps.
      knot_times, knots_deg: explicit spline knots (s; absolute angles in degrees, one row of
        3 per knot); empty: the knots come from the HOAP-3 recording.
    """

    duration: float = 6.0
    n_regions: int = 3
    regions: list[list[float]] = dataclasses.field(default_factory=list)
    knot_times: list[float] = dataclasses.field(default_factory=list)
    knots_deg: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class ScheduleConfig:
    """Switching between the region controllers: ``time`` or ``state``, hysteresis in rad."""

    mode: str = "time"
    hysteresis: float = 0.01


@dataclasses.dataclass
class LoadConfig:
    """The overload of the robustness test: kg added to each link's tip mass."""

    added_mass: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 1.0])


@dataclasses.dataclass
class StabilityConfig:
    """The stability criteria (see the module docstring): rad, rad, kg, kg."""

    max_error: float = 0.1
    abort_error: float = 1.0
    mass_margin_max: float = 3.0
    mass_margin_step: float = 0.05


@dataclasses.dataclass
class SweepConfig:
    """The mismatch sweep: kg added to every link x scale of every link length."""

    enabled: bool = True
    added_mass: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.5, 1.0, 1.5, 2.0])
    length_scale: list[float] = dataclasses.field(
        default_factory=lambda: [0.7, 0.85, 1.0, 1.15, 1.3])


@dataclasses.dataclass
class ParallelConfig:
    """How tuning runs, simulations and the sweep are mapped: ``serial``, ``process`` or ``dask``
    (`hoap_drake.parallel`)."""

    map: str = "process"
    workers: int = 2


@dataclasses.dataclass
class FractionalTask:
    """Chapter 5's experiment (module docstring); a scenario's ``task: !FractionalTask``."""

    time_step: float = 0.001
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    reference: ReferenceConfig = dataclasses.field(default_factory=ReferenceConfig)
    approximation: ApproximationConfig = dataclasses.field(default_factory=ApproximationConfig)
    tuning: TuningConfig = dataclasses.field(default_factory=TuningConfig)
    schedule: ScheduleConfig = dataclasses.field(default_factory=ScheduleConfig)
    load: LoadConfig = dataclasses.field(default_factory=LoadConfig)
    stability: StabilityConfig = dataclasses.field(default_factory=StabilityConfig)
    sweep: SweepConfig = dataclasses.field(default_factory=SweepConfig)
    parallel: ParallelConfig = dataclasses.field(default_factory=ParallelConfig)
    full_robot: FullRobotConfig = dataclasses.field(default_factory=FullRobotConfig)


def validate(c: FractionalTask, where: str = "fractional") -> None:
    """ConfigError naming ``where`` and the field for values the loader cannot check."""
    try:
        TriplePendulumParams(tuple(c.plant.lengths), tuple(c.plant.masses))
        c.approximation.validate(f"{where}: approximation")
        c.tuning.validate(f"{where}: tuning")
        c.full_robot.validate(f"{where}: full_robot")
        _regions(c, c.reference.duration)
        if c.schedule.mode not in ("time", "state"):
            raise ConfigError(f"schedule.mode: {c.schedule.mode!r} is not 'time' or 'state'")
        if not c.schedule.hysteresis >= 0:
            raise ConfigError("schedule.hysteresis: must be >= 0 rad")
    except HoapDrakeError as e:
        text = str(e)
        raise ConfigError(text if text.startswith(where) else f"{where}: {text}") from None
    if not c.time_step > 0 or c.time_step > 0.01:
        raise ConfigError(f"{where}: time_step {c.time_step} s: expected a controller period in "
                          f"(0, 0.01] s (the thesis: 0.001)")
    if not c.reference.duration > 0:
        raise ConfigError(f"{where}: reference.duration must be positive, s")
    if len(c.load.added_mass) != 3 or any(not m >= 0 for m in c.load.added_mass):
        raise ConfigError(f"{where}: load.added_mass: expected 3 masses >= 0 kg")
    s = c.stability
    if not 0 < s.max_error <= s.abort_error:
        raise ConfigError(f"{where}: stability: need 0 < max_error <= abort_error (rad)")
    if not (s.mass_margin_max > 0 and 0 < s.mass_margin_step <= s.mass_margin_max):
        raise ConfigError(f"{where}: stability: need 0 < mass_margin_step <= mass_margin_max")
    if c.sweep.enabled and (not c.sweep.added_mass or not c.sweep.length_scale
                            or any(m < 0 for m in c.sweep.added_mass)
                            or any(not v > 0 for v in c.sweep.length_scale)):
        raise ConfigError(f"{where}: sweep: give masses >= 0 kg and length scales > 0")
    if c.parallel.map not in ("serial", "process", "dask") or c.parallel.workers < 1:
        raise ConfigError(f"{where}: parallel: map must be 'serial', 'process' or 'dask' and "
                          f"workers >= 1")
    if c.reference.knot_times or c.reference.knots_deg:
        k = np.asarray(c.reference.knots_deg, dtype=float)
        if k.ndim != 2 or k.shape[1] != 3 or k.shape[0] != len(c.reference.knot_times):
            raise ConfigError(f"{where}: reference: knots_deg needs one row of 3 angles per "
                              f"knot_times entry")


def _regions(c: FractionalTask, duration: float):
    if c.reference.regions:
        scale = duration / c.reference.duration
        intervals = [[a * scale, b * scale] for a, b in c.reference.regions]
    else:
        if c.reference.n_regions < 1:
            raise ConfigError("reference.n_regions: expected a positive integer")
        intervals = equal_regions(duration, c.reference.n_regions)
    return check_intervals(intervals, duration, where="reference.regions")


# --------------------------------------------------------------------------------------------
# The experiment's parts
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Setup:
    """What every part needs: parameters, reference, regions, operating points, schedule."""

    config: FractionalTask
    seed: int
    nominal: TriplePendulumParams
    overloaded: TriplePendulumParams
    reference: StandupReference
    boundaries: tuple
    points: list
    schedule: Schedule

    @property
    def dt(self) -> float:
        return self.config.time_step


def prepare(config: FractionalTask, seed: int, duration: float | None = None) -> Setup:
    """Reference (rescaled to ``duration`` if given), regions, linearisations, schedule."""
    c = config
    nominal = TriplePendulumParams(tuple(c.plant.lengths), tuple(c.plant.masses))
    overloaded = TriplePendulumParams(nominal.lengths,
                                      tuple(m + a for m, a in zip(nominal.masses, c.load.added_mass)))
    d = float(duration) if duration is not None else c.reference.duration
    if not d > 0:
        raise ConfigError(f"--duration {duration}: must be positive, s")
    if c.reference.knot_times:
        times = np.asarray(c.reference.knot_times, dtype=float) * d / c.reference.duration
        reference = reference_from_knots(times, np.radians(c.reference.knots_deg),
                                         source="knots from the scenario file")
    else:
        reference = standup_reference(d, 3)
    boundaries = _regions(c, d)
    points = operating_points(nominal, reference, boundaries)
    schedule = Schedule(boundaries, c.schedule.mode, np.array([p.q0 for p in points]),
                        c.schedule.hysteresis)
    return Setup(c, int(seed), nominal, overloaded, reference,
                 boundaries, points, schedule)


@dataclasses.dataclass
class TuneTask:
    problem: object
    kind: str
    approximation: ApproximationConfig
    tuning: TuningConfig
    seed: int


def _tune_task(task: TuneTask) -> TuningResult:
    return tune(task.problem, task.kind, task.approximation, task.tuning, task.seed)


def tuning_seeds(seed: int, n_regions: int) -> dict:
    """(kind, region) -> the DE seed, spawned from the scenario seed (explicit, recorded)."""
    children = np.random.SeedSequence(int(seed)).spawn(len(KINDS) * n_regions)
    out = {}
    for k, kind in enumerate(KINDS):
        for i in range(n_regions):
            out[(kind, i)] = int(children[k * n_regions + i].generate_state(1)[0])
    return out


def tune_all(setup: Setup, mapper=map, quiet: bool = True) -> dict:
    """kind -> list of ``TuningResult`` per region."""
    c = setup.config
    seeds = tuning_seeds(setup.seed, len(setup.points))
    tasks = []
    for kind in KINDS:
        for i, point in enumerate(setup.points):
            problem = region_problem(point, setup.reference, setup.boundaries[i],
                                     setup.boundaries[i + 1], setup.dt, f"region {i}",
                                     setup.nominal, c.tuning.stability_points)
            tasks.append(TuneTask(problem, kind, c.approximation, c.tuning, seeds[(kind, i)]))
    results = progress_map(mapper, _tune_task, tasks, desc="tuning (DE)", quiet=quiet)
    out = {kind: [] for kind in KINDS}
    for task, r in zip(tasks, results):
        out[task.kind].append(r)
    return out


@dataclasses.dataclass
class LoopTask:
    """One nonlinear run, in picklable parts (the reference travels as its knots)."""

    label: str
    params: TriplePendulumParams
    model_params: TriplePendulumParams
    knot_times: np.ndarray
    knots: np.ndarray
    gains: list
    schedule: Schedule
    approximation: ApproximationConfig
    dt: float
    max_error: float
    abort_error: float
    keep_logs: bool = True


def loop_task(task: LoopTask):
    reference = reference_from_knots(task.knot_times, task.knots)
    loop = BuildPendulumLoop(task.params, reference, task.gains, task.schedule,
                             task.approximation, task.dt, model_params=task.model_params)
    run_ = simulate_pendulum_loop(loop, max_error=task.max_error, abort_error=task.abort_error)
    if task.keep_logs:
        return run_
    return run_.summary()


def loop_tasks(setup: Setup, gains: dict, cases: list, keep_logs: bool) -> list:
    c = setup.config
    tasks = []
    for label, kind, params in cases:
        tasks.append(LoopTask(label, params, setup.nominal, setup.reference.knot_times,
                              setup.reference.knots, gains[kind], setup.schedule, c.approximation,
                              setup.dt, c.stability.max_error, c.stability.abort_error, keep_logs))
    return tasks


def frozen_spectral_radii(setup: Setup, gains: list, params: TriplePendulumParams,
                          over_region: bool = False) -> list:
    """Per region: the spectral radius of the region controller's discrete loop around
    ``params``' linearisation at that region's operating posture, or (``over_region``) the
    largest over ``tuning.stability_points`` postures spread over the region."""
    out = []
    n_points = max(1, setup.config.tuning.stability_points) if over_region else 1
    for i, (g, point) in enumerate(zip(gains, setup.points)):
        batch = controller_batch([g], setup.config.approximation, setup.dt)
        if n_points == 1:
            postures = [point.q0]
        else:
            times = np.linspace(setup.boundaries[i], setup.boundaries[i + 1], n_points)
            postures = list(setup.reference.sample(times)[0])
        rho = 0.0
        for q0 in postures:
            A, B, _ = linearize_triple_pendulum(params, q0)
            Ad, Bd = discretize_plant(A, B, setup.dt)
            rho = max(rho, float(spectral_radius(closed_loop_matrices(Ad, Bd, batch))[0]))
        out.append(rho)
    return out


def mass_margin(setup: Setup, gain: FopidGains, point, step: float, maximum: float) -> float:
    """The largest ``m`` on the grid ``0, step, ..., maximum`` such that adding every mass up
    to ``m`` to each link keeps this region's frozen loop stable (``maximum`` if all are;
    ``-step`` if not even the nominal loop is)."""
    batch = controller_batch([gain], setup.config.approximation, setup.dt)
    masses = np.arange(0.0, maximum + 1e-9, step)
    last = -step
    for m in masses:
        params = TriplePendulumParams(setup.nominal.lengths,
                                      tuple(v + m for v in setup.nominal.masses))
        A, B, _ = linearize_triple_pendulum(params, point.q0)
        Ad, Bd = discretize_plant(A, B, setup.dt)
        if not spectral_radius(closed_loop_matrices(Ad, Bd, batch))[0] < 1.0:
            break
        last = float(m)
    return float(last)


def run_sweep(setup: Setup, gains: dict, mapper=map, quiet: bool = True) -> dict:
    """The mismatch grid (``sweep`` config) for every controller; returns its results."""
    c = setup.config
    cases = []
    grid = []
    for dm in c.sweep.added_mass:
        for scale in c.sweep.length_scale:
            params = TriplePendulumParams(tuple(v * scale for v in setup.nominal.lengths),
                                          tuple(v + dm for v in setup.nominal.masses))
            grid.append((float(dm), float(scale)))
            for kind in KINDS:
                cases.append((f"{kind} +{dm:g} kg x{scale:g}", kind, params))
    tasks = loop_tasks(setup, gains, cases, keep_logs=False)
    start = time.perf_counter()
    results = progress_map(mapper, loop_task, tasks, desc="sweep", quiet=quiet)
    wall = time.perf_counter() - start
    out = {"added_mass_kg": list(c.sweep.added_mass), "length_scale": list(c.sweep.length_scale),
           "wall_time_s": wall, "runs_per_s": len(tasks) / wall if wall > 0 else None,
           "n_runs": len(tasks)}
    nm, nl = len(c.sweep.added_mass), len(c.sweep.length_scale)
    for k, kind in enumerate(KINDS):
        rs = results[k::len(KINDS)]
        stable = np.array([r["stable"] for r in rs], dtype=bool).reshape(nm, nl)
        rms = np.array([max(r["rms_error_rad"]) for r in rs], dtype=float).reshape(nm, nl)
        out[kind] = {
            "stable": stable.tolist(),
            "max_joint_rms_error_rad": rms.tolist(),
            "success_rate": float(stable.mean()),
            "success_rate_by_mass": stable.mean(axis=1).tolist(),
            "success_rate_by_length": stable.mean(axis=0).tolist(),
        }
    return out


def approximation_report(setup: Setup, gains: dict) -> dict:
    """Errors of every approximation used (and of the other methods, for comparison) against
    the exact ``(j w)^alpha`` over the band: continuous and, for the discretised filter the
    controller runs, its discrete response up to ``w_hi``."""
    cfg = setup.config.approximation
    orders = sorted({round(-g.lam, 6) for g in gains["fopid"]}
                    | {round(g.mu, 6) for g in gains["fopid"]})
    report = {}
    for alpha in orders:
        if abs(alpha) >= 1:
            continue
        entry = {}
        for method in ("oustaloup", "fit"):
            ap = rational_approximation(alpha, cfg, method, checked=False)
            disc = fr.zpk_to_cascade(fr.tustin(ap.zpk, setup.dt, prewarp=cfg.prewarp))
            derr = fr.approximation_error(lambda w, d=disc: fr.discrete_frequency_response(d, w),
                                          alpha, cfg.w_lo, cfg.w_hi)
            entry[method] = {"continuous": ap.error.as_dict(), "discrete": derr.as_dict()}
        gl = fr.gl_fir_state_space(alpha, setup.dt, cfg.gl_taps)
        w_gl_lo = max(cfg.w_lo, 2 * math.pi / (cfg.gl_taps * setup.dt))
        entry["gl"] = {"discrete": fr.approximation_error(
            lambda w: fr.discrete_frequency_response(gl, w), alpha, w_gl_lo,
            min(cfg.w_hi, 0.5 * math.pi / setup.dt)).as_dict(), "taps": cfg.gl_taps}
        levy_zpk, info = fr.levy_fit(alpha, cfg.w_lo, cfg.w_hi, cfg.order)
        entry["levy"] = {"continuous": fr.approximation_error(levy_zpk, alpha, cfg.w_lo,
                                                              cfg.w_hi).as_dict(), **info}
        report[f"{alpha:+.3f}"] = entry
    return report


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
def run(config: FractionalTask, name: str, out_dir, *, seed: int, robot_scenario=None,
        duration: float | None = None, quiet: bool = True, record: bool | None = None,
        summary_seeds: dict | None = None) -> dict:
    """Run the experiment and write its outputs into ``out_dir``; return the summary.

    `robot_scenario` is the loaded robot scenario of ``full_robot.scenario`` (needed when
    ``full_robot.enabled``); `duration` rescales the stand-up (None: ``reference.duration``);
    `summary_seeds` (the run's seed root and derived seeds) go into the summary."""
    start = time.perf_counter()
    out_dir = Path(out_dir)
    setup = prepare(config, seed, duration)
    c = config
    mapper = make_map(c.parallel.map, c.parallel.workers)
    log.info("tuning %d controllers", 2 * len(setup.points))
    tuned = tune_all(setup, mapper, quiet)
    gains = {kind: [r.gains for r in tuned[kind]] for kind in KINDS}

    cases = [(f"{kind} {load}", kind, setup.nominal if load == "nominal" else setup.overloaded)
             for kind in KINDS for load in ("nominal", "overloaded")]
    runs_list = progress_map(mapper, loop_task, loop_tasks(setup, gains, cases, True),
                             desc="robustness runs", quiet=quiet)
    runs = {kind: {} for kind in KINDS}
    for (label, kind, _), r in zip(cases, runs_list):
        runs[kind][label.split()[1]] = r

    frozen = {kind: {"nominal": frozen_spectral_radii(setup, gains[kind], setup.nominal),
                     "overloaded": frozen_spectral_radii(setup, gains[kind], setup.overloaded),
                     "nominal_over_region": frozen_spectral_radii(setup, gains[kind],
                                                                  setup.nominal, True),
                     "overloaded_over_region": frozen_spectral_radii(setup, gains[kind],
                                                                     setup.overloaded, True)}
              for kind in KINDS}
    margins = {kind: [round(mass_margin(setup, g, p, c.stability.mass_margin_step,
                                        c.stability.mass_margin_max), 6)
                      for g, p in zip(gains[kind], setup.points)] for kind in KINDS}
    sweep = run_sweep(setup, gains, mapper, quiet) if c.sweep.enabled else None

    full = None
    recording_html = None
    if c.full_robot.enabled:
        full, recording_html = _run_full_robot(setup, gains, robot_scenario, record, quiet)

    approx = approximation_report(setup, gains)
    metrics = _metrics(setup, tuned, runs, frozen, margins, sweep, full, approx)
    nominal_ok = all(runs[k]["nominal"].stable for k in KINDS)
    failure = None
    if not nominal_ok:
        bad = [LABELS[k] for k in KINDS if not runs[k]["nominal"].stable]
        failure = (f"the tuned {' and '.join(bad)} did not hold the nominal plant: "
                   + "; ".join(runs[k]["nominal"].failure or "" for k in KINDS
                               if not runs[k]["nominal"].stable))
    wall = time.perf_counter() - start
    seeds = summary_seeds or {"root": setup.seed}
    summary = run_summary(name, seeds["root"], wall_time_s=wall, failure=failure,
                          metrics=metrics, kind="fractional", seeds=seeds)
    plots = out_dir / "plots"
    experiment_plots(setup, tuned, runs, sweep, full, plots)
    _write_logs(out_dir / "logs.npz", setup, runs, full)
    if recording_html is not None:
        write_text_atomic(out_dir / "recording.html", recording_html)
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _run_full_robot(setup: Setup, gains: dict, scenario, record, quiet: bool):
    from hoap_drake.control.full_robot import BuildFullRobotLoop, make_meshcat, simulate_full_robot

    fc = setup.config.full_robot
    if scenario is None:
        raise ConfigError("full_robot.enabled needs the robot scenario of full_robot.scenario")
    do_record = fc.record and record is not False
    results = {}
    html = None
    cases = [(mode, payload) for mode in ("pd", "pid", "fopid") for payload in (0.0, fc.payload)]
    from tqdm import tqdm

    for mode, payload in tqdm(cases, desc="full robot", disable=quiet, leave=False):
        meshcat = make_meshcat() if (do_record and mode == "fopid" and payload > 0) else None
        loop = BuildFullRobotLoop(
            scenario, setup.reference, mode, gains=gains.get(mode), schedule=setup.schedule,
            approximation=setup.config.approximation, time_period=setup.dt,
            model_params=setup.nominal, payload=payload, payload_height=fc.payload_height,
            log_period=fc.log_period, meshcat=meshcat)
        r = simulate_full_robot(loop, fc.duration, max_torso_tilt=fc.max_torso_tilt,
                                min_torso_height=fc.min_torso_height)
        results[(mode, "payload" if payload > 0 else "nominal")] = r
        if meshcat is not None:
            html = meshcat.StaticHtml()
    return results, html


def _metrics(setup, tuned, runs, frozen, margins, sweep, full, approx) -> dict:
    deg = np.degrees
    c = setup.config
    m = {
        "stability_criterion": (
            f"run: a joint is unstable when |q_ref - q| exceeds {c.stability.max_error:g} rad "
            f"at any time or the state is not finite (runs stop once an error exceeds "
            f"{c.stability.abort_error:g} rad); frozen region: spectral radius of the discrete "
            f"closed loop on the plant's linearisation at the region's middle posture < 1 "
            f"('_over_region': the largest over {c.tuning.stability_points} postures spread "
            f"over the region); mass margin: the largest mass added to every link, in "
            f"{c.stability.mass_margin_step:g} kg steps up to {c.stability.mass_margin_max:g} kg, "
            f"below which the frozen loop at the middle posture stays stable"),
        "reference": {"source": setup.reference.source, "duration_s": setup.reference.duration,
                      "region_boundaries_s": list(setup.boundaries),
                      "knots_deg": deg(setup.reference.knots).round(3).tolist()},
        "operating_points": [{"t_s": p.t, "q0_deg": deg(p.q0).round(3).tolist(),
                              "u0_Nm": p.u0.round(4).tolist()} for p in setup.points],
        "overload_added_mass_kg": list(c.load.added_mass),
        "tuning": {kind: [r.as_dict() for r in tuned[kind]] for kind in KINDS},
        "runs": {kind: {load: runs[kind][load].summary() for load in runs[kind]}
                 for kind in KINDS},
        "frozen_spectral_radius": frozen,
        "mass_margin_kg": margins,
        "approximation_errors": approx,
    }
    if sweep is not None:
        m["sweep"] = sweep
    if full is not None:
        m["full_robot"] = {f"{mode} {load}": r.summary() for (mode, load), r in full.items()}
    pid_o, fo_o = runs["pid"]["overloaded"], runs["fopid"]["overloaded"]
    reproduced = bool(fo_o.stable and not pid_o.stable)
    m["thesis_comparison"] = {
        "thesis": ("overloaded by 1 kg per link, the fractional controller stays stable and the "
                   "PID goes unstable on some joints (fig. 5.7-5.9)"),
        "ours": (f"overloaded: PID {'stable' if pid_o.stable else 'unstable'} (joints stable "
                 f"{[bool(v) for v in pid_o.joint_stable]}), fractional "
                 f"{'stable' if fo_o.stable else 'unstable'} (joints stable "
                 f"{[bool(v) for v in fo_o.joint_stable]}); mass margins PID "
                 f"{margins['pid']} kg, fractional {margins['fopid']} kg"),
        "reproduced": reproduced,
    }
    return m


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------
def _write_logs(path: Path, setup: Setup, runs: dict, full) -> None:
    arrays = {}
    for kind in KINDS:
        for load, r in runs[kind].items():
            key = f"{kind}_{load}"
            arrays[f"{key}_t"] = r.t
            arrays[f"{key}_q"] = r.q
            arrays[f"{key}_q_ref"] = r.q_ref
            arrays[f"{key}_torque"] = r.torque
            arrays[f"{key}_active_region"] = r.active_region
    if full:
        for (mode, load), r in full.items():
            key = f"full_robot_{mode}_{load}"
            arrays[f"{key}_t"] = r.t
            arrays[f"{key}_q"] = r.q_pend
            arrays[f"{key}_q_ref"] = r.q_ref
    arrays["region_boundaries"] = np.asarray(setup.boundaries)
    write_npz_atomic(path, **arrays)
