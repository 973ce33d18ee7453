"""Runs a scenario headless and writes what DESIGN.md lists for a run.

`run_scenario(scenario, name, out_dir)`: prepare (the task's, cached) -> build (`BuildStation`)
-> simulate (seeded initial state, the fall monitor; an error raised by a system
mid-run fails the run with its time) -> outputs: ``recording.html`` (Meshcat `StaticHtml`),
``summary.json``, ``plots/*.png`` and ``logs.npz``, and for every run (standalone tasks too)
``report.html`` (`report.write_report`), written into a fresh folder beside `out_dir` that
replaces it as a whole at the end (`hoap_drake.io.staged_dir`): an interrupted
or failed run leaves an earlier run's folder as it was. `PROGRESS` says where a run is (its
phase, the simulated time), for the CLI's line on an interruption, and logs each phase on the
``hoap_drake.progress`` logger (INFO; the CLI shows it unless ``--quiet``). A run stopped early
(`RunOptions.stop_at`, the CLI's ``--duration`` shorter than the scenario) is marked
``truncated: true`` in its summary, with ``planned_duration_s``; its failure is then only the
fall monitor's, and the task's own verdict at the cut is ``task_failure_at_stop``.
The metrics are the station's (`metrics.posture_metrics`) and the task's; the failure is the
monitor's, else the task's. A standalone task (`tasks.TaskModule`) runs itself. No per-task
branches: everything task-specific is behind the task module's interface.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from tqdm import tqdm

from hoap_drake.errors import HoapDrakeError, SimulationError
from hoap_drake.io import (
    run_summary,
    staged_dir,
    write_json_atomic,
    write_npz_atomic,
    write_text_atomic,
)
from hoap_drake.scenarios import metrics as metrics_module
from hoap_drake.scenarios.prepare import PrepareContext, default_cache_dir
from hoap_drake.scenarios.report import write_report
from hoap_drake.scenarios.station import (
    BuildStation,
    ScenarioHandles,
    make_meshcat,
    set_initial_state,
)
from hoap_drake.scenarios.tasks import task_module
from hoap_drake.seeds import derive_seeds

#: Length of one progress-bar chunk of simulated time, s.
_CHUNK = 0.1


@dataclasses.dataclass
class RunProgress:
    """Where the current run is: its phase, and the simulator while one is advancing."""

    phase: str = "starting"
    simulator: Simulator | None = None

    def enter(self, phase: str, detail: str = "") -> None:
        """Sets the phase and logs it, with `detail` (``hoap_drake.progress``, INFO)."""
        self.phase = phase
        _progress_log.info("%s", f"{phase} {detail}" if detail else phase)

    def where(self) -> str:
        """``at t = 4.2 s`` while simulating, else ``while PHASE``."""
        if self.simulator is not None:
            t = self.simulator.get_context().get_time()
            return f"at t = {t:.1f} s" + ("" if self.phase == "simulating"
                                         else f" ({self.phase})")
        return f"while {self.phase}"


_progress_log = logging.getLogger("hoap_drake.progress")

#: The progress of the run in this process (one at a time; read by the CLI on Ctrl-C).
PROGRESS = RunProgress()


@dataclasses.dataclass
class RunOptions:
    """How a run goes: progress output, the Meshcat recording (None: the scenario's
    ``record``), the prepare cache folder (None: no cache), and a time to stop the simulation
    before ``simulation_duration`` (None: run it all; the run is then marked truncated)."""

    quiet: bool = True
    record: bool | None = None
    cache_dir: Path | None = dataclasses.field(default_factory=default_cache_dir)
    stop_at: float | None = None


def prepare_context(options: RunOptions) -> PrepareContext:
    """The context a task's prepare step gets: the cache, and a way to run another scenario."""
    context = PrepareContext(simulate=None, cache_dir=options.cache_dir, quiet=options.quiet)

    def run_to_end(scenario):
        phase = PROGRESS.phase
        handles, simulator, _ = simulate(scenario, context=context,
                                         phase=f"{phase}: replaying a scenario")
        PROGRESS.phase = phase
        logs = metrics_module.collect_logs(handles, simulator.get_context())
        return handles, logs, handles.monitor.failure

    def load(name_or_path: str):
        from hoap_drake.scenarios.config import load_scenario, resolve_scenario

        return load_scenario(resolve_scenario(name_or_path)[1])

    context.simulate = run_to_end
    context.load_scenario = load
    return context


def BuildScenarioDiagram(scenario, meshcat: Meshcat | None = None, *,
                         context: PrepareContext | None = None,
                         module=None) -> ScenarioHandles:
    """The scenario's prepare step and its station diagram (a robot task); `module` stands in
    for the task's module (an object with the same interface) when given."""
    module = module or task_module(scenario.task)
    context = context or prepare_context(RunOptions())
    prepared = module.prepare(scenario, context)
    return BuildStation(scenario, module, prepared, meshcat)


def simulate(scenario, *, meshcat: Meshcat | None = None, quiet: bool = True,
             context: PrepareContext | None = None, phase: str = "simulating",
             stop_at: float | None = None, module=None):
    """Prepares, builds and runs the scenario; returns (handles, simulator, wall_time).

    With a `meshcat`, the run is recorded into it (`meshcat.StaticHtml()` afterwards); the
    fall monitor's verdict is ``handles.monitor.failure``. `phase` names the simulation in
    `PROGRESS` while it advances; `stop_at` ends it before ``simulation_duration``; `module`
    as in `BuildScenarioDiagram`.
    """
    handles = BuildScenarioDiagram(scenario, meshcat, context=context, module=module)
    simulator = Simulator(handles.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    root = simulator.get_mutable_context()
    seeds = derive_seeds(scenario.random_seed)
    handles.diagram.SetRandomContext(root, RandomGenerator(seeds.drake))
    plant_context = handles.plant.GetMyMutableContextFromRoot(root)
    set_initial_state(scenario, handles, plant_context, np.random.default_rng(seeds.initial_state))
    monitor = handles.monitor
    simulator.set_monitor(monitor)
    if meshcat is not None and scenario.record:
        meshcat.StartRecording(frames_per_second=1.0 / scenario.visualization.publish_period,
                               set_visualizations_while_recording=False)
    simulator.Initialize()
    duration = scenario.simulation_duration
    if stop_at is not None:
        duration = min(duration, stop_at)
    steps = max(1, int(math.ceil(duration / _CHUNK - 1e-9)))
    start = time.perf_counter()
    # Left set if an exception (Ctrl-C) leaves the loop, for the time in the CLI's line.
    PROGRESS.simulator = simulator
    PROGRESS.enter(phase, f"{duration:g} s")
    with tqdm(total=steps, desc="simulating", unit="chunk", disable=quiet, leave=False) as bar:
        for k in range(1, steps + 1):
            try:
                simulator.AdvanceTo(min(duration, k * _CHUNK))
            except HoapDrakeError as e:
                # A system of ours cannot go on (e.g. the walking IK asked for a joint beyond
                # its limit): the run fails there, with the time and the reason.
                t = simulator.get_context().get_time()
                monitor.failure, monitor.failure_time = f"stopped at t = {t:.3f} s: {e}", t
            bar.update(1)
            if monitor.failure is not None:
                break
    wall = time.perf_counter() - start
    PROGRESS.simulator = None
    if meshcat is not None and scenario.record:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    return handles, simulator, wall


def run_scenario(scenario, name: str, out_dir: Path, *, quiet: bool = True,
                 record: bool | None = None, options: RunOptions | None = None) -> dict:
    """Runs `scenario` and writes its outputs into `out_dir`; returns the summary.

    `record` overrides `scenario.record` (the Meshcat recording); `options` sets the rest
    (`RunOptions`; by default the prepare cache in `default_cache_dir`).
    """
    options = dataclasses.replace(options or RunOptions(), quiet=quiet,
                                  **({} if record is None else {"record": record}))
    PROGRESS.phase, PROGRESS.simulator = "starting", None
    with staged_dir(out_dir) as staging:
        summary = _run_into(scenario, name, staging, options)
        write_report(staging, summary, scenario.description)
        return summary


def _run_into(scenario, name: str, out_dir: Path, options: RunOptions) -> dict:
    quiet = options.quiet
    module = task_module(scenario.task)
    context = prepare_context(options)
    if module.STANDALONE:
        PROGRESS.enter(f"running the {module.NAME} experiment")
        return module.run(scenario, name, out_dir, context, options)
    PROGRESS.enter("preparing (learning / identification, cached) and building the diagram")
    do_record = scenario.record if options.record is None else options.record
    meshcat = make_meshcat() if do_record else None
    try:
        handles, simulator, wall = simulate(scenario, meshcat=meshcat, quiet=quiet,
                                            context=context, stop_at=options.stop_at)
    except RuntimeError as e:
        raise SimulationError(f"scenario {name}: Drake failed during the simulation: "
                              f"{' '.join(str(e).split())}") from e
    PROGRESS.enter("computing the metrics and plots, writing the outputs")
    root = simulator.get_context()
    logs = metrics_module.collect_logs(handles, root)
    metrics = metrics_module.posture_metrics(handles, logs)
    metrics.update(module.metrics(handles, logs))
    truncated = (options.stop_at is not None
                 and options.stop_at < scenario.simulation_duration - 1e-12)
    task_failure = module.failure(handles, metrics)
    failure = handles.monitor.failure or (None if truncated else task_failure)
    extra = {}
    if truncated:
        extra = {"truncated": True, "planned_duration_s": scenario.simulation_duration,
                 "task_failure_at_stop": task_failure}
    plots_dir = out_dir / "plots"
    plots = metrics_module.posture_plots(handles, logs, plots_dir)
    plots += module.plots(handles, logs, plots_dir)
    summary = run_summary(name, scenario.random_seed, sim_time_s=root.get_time(),
                          wall_time_s=wall, failure=failure, metrics=metrics, plots=plots,
                          out_dir=out_dir, seeds=derive_seeds(scenario.random_seed).as_dict(),
                          **extra)
    write_npz_atomic(out_dir / "logs.npz", **logs)
    if meshcat is not None:
        write_text_atomic(out_dir / "recording.html", meshcat.StaticHtml())
    write_json_atomic(out_dir / "summary.json", summary)
    return summary
