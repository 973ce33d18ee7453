"""Chapter 3 end to end: human template -> imitation -> innovation -> hypothesis test; and the
robot's stand-up trajectories for the contact simulation.

``learn_standup(demos, LearnConfig(...))`` -> ``LearnResult`` (thesis fig. 3.1, algorithms
1-3); ``solve_imitation``, ``solve_innovation``, ``hypothesis_test``, ``motion_metrics``;
``standup_trajectories(learned)`` the joint trajectories the ``stand_up`` scenario plays.

Derivations and findings: docs/chapter3.md#chapter-3-end-to-end
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import time
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError, DataError, ModelError
from hoap_drake.learning.demos.demonstrations import DEFAULT_RTPM_RATE_HZ, DemonstrationSet
from hoap_drake.learning.standup.problems import (
    DEFAULT_MAX_DELTA,
    DEFAULT_MU,
    DEFAULT_RHO,
    RobotStandup,
    StandupEvaluator,
    check_posture,
    combined_program,
    imitation_program,
    innovation_program,
    kl_program,
)
from hoap_drake.learning.standup.rtpm import (
    DEFAULT_BINS,
    predict_reward,
    rtpm_error,
    transition_matrix,
)
from hoap_drake.learning.standup.simulation import standup_spline
from hoap_drake.learning.standup.template import (
    THESIS_GROUPS,
    HumanTemplate,
    group_comparison,
    human_template,
)
from hoap_drake.optim.de import DeOptions, InfeasibleProgramError, refine_with_nlp, solve_de
from hoap_drake.robot.reduced import TriplePendulumParams

__all__ = [
    "THESIS_RTPM_ERRORS",
    "LearnConfig",
    "Solution",
    "HypothesisResult",
    "HypothesisRun",
    "hypothesis_run",
    "LearnResult",
    "solve_imitation",
    "solve_innovation",
    "hypothesis_test",
    "learn_standup",
    "standup_trajectories",
    "trajectories_from_via_points",
    "motion_metrics",
]

_log = logging.getLogger(__name__)

#: Thesis 3.5.4: (e, P_e in %) robot vs human, and group 1 vs group 2.
THESIS_RTPM_ERRORS = {"robot_vs_human": (0.0395, 0.1128), "group1_vs_group2": (0.0264, 0.0694)}


@dataclasses.dataclass(frozen=True)
class LearnConfig:
    """Settings of ``learn_standup``; the defaults finish in about two minutes on 2 cores.

    DE budgets are ``(population, generations)``; ``seed`` seeds every DE run and the
    hypothesis test's postures.
    """

    seed: int = 0
    n_bins: int = DEFAULT_BINS
    normalisation: str = "hold"
    reading: str = "symmetric"
    imitation_de: tuple[int, int] = (24, 35)
    innovation_de: tuple[int, int] = (24, 30)
    variants_de: tuple[int, int] = (16, 25)
    mu: float = DEFAULT_MU
    rho: float = DEFAULT_RHO
    max_delta: float = DEFAULT_MAX_DELTA
    refine: bool = True
    variants: bool = True
    hypothesis_runs: int = 35
    hypothesis_de: tuple[int, int] = (12, 12)
    posture_spread_deg: float = 4.0

    def __post_init__(self):
        for name in ("imitation_de", "innovation_de", "variants_de", "hypothesis_de"):
            pop, gens = getattr(self, name)
            if int(pop) < 5 or int(gens) < 1:
                raise ConfigError(
                    f"LearnConfig.{name}: expected (population >= 5, generations >= 1), got "
                    f"{getattr(self, name)}"
                )
        if int(self.hypothesis_runs) < 0:
            raise ConfigError("LearnConfig.hypothesis_runs must be >= 0")
        if not self.posture_spread_deg >= 0:
            raise ConfigError("LearnConfig.posture_spread_deg must be >= 0")


@dataclasses.dataclass
class Solution:
    """One solved program: via point (rad), the motion's arrays and reward, DE figures."""

    name: str
    q_via: np.ndarray
    cost: float
    mean_reward: float
    motion: dict
    de_generations: int
    de_evaluations: int
    wall_time_s: float
    refine: dict | None = None
    delta: np.ndarray | None = None


@dataclasses.dataclass
class HypothesisResult:
    """The hypothesis test: robot RTPM vs human, and group vs group (e, P_e as a fraction)."""

    T_robot: np.ndarray | None
    robot_e: float | None
    robot_pe: float | None
    robot_e_visited: float | None
    runs: int
    failures: list[str]
    profiles: list[np.ndarray]
    postures: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    T_group1: np.ndarray | None
    T_group2: np.ndarray | None
    group_e: float | None
    group_pe: float | None
    group_note: str | None
    wall_time_s: float


@dataclasses.dataclass
class LearnResult:
    template: HumanTemplate
    robot: RobotStandup
    imitation: Solution
    innovation: Solution
    kl: Solution | None
    combined: Solution | None
    predicted: np.ndarray
    hypothesis: HypothesisResult | None
    timings: dict


def _solution(name, evaluator, q_via, res, wall, delta=None, refine=None) -> Solution:
    out = evaluator.evaluate(q_via)
    motion = {k: v[0] for k, v in out.items()}
    return Solution(name=name, q_via=np.asarray(q_via, dtype=float), cost=float(res.cost),
                    mean_reward=float(motion["r"].mean()), motion=motion,
                    de_generations=res.generations, de_evaluations=res.evaluations,
                    wall_time_s=wall, refine=refine, delta=delta)


def _options(budget, seed, name, progress, x0=None, checkpoint=None, folder=None):
    """DE options; ``checkpoint`` (a folder) gets the run's state in its subfolder ``folder``."""
    return DeOptions(seed=int(seed), population_size=int(budget[0]),
                     max_generations=int(budget[1]), x0=x0, progress=progress, description=name,
                     checkpoint=None if checkpoint is None else Path(checkpoint) / folder)


def solve_imitation(evaluator: StandupEvaluator, T, *, budget=(24, 35), seed: int = 0,
                    refine: bool = False, progress: bool = False, x0=None,
                    checkpoint=None, checkpoint_name: str = "imitation") -> Solution:
    """Imitation (eq. 3.14) by DE, optionally refined by SNOPT (kept only if it helps).

    ``x0``: a via point to put in the initial population (it must lie in the search box).
    ``checkpoint``: a folder; the DE's state is saved in its ``checkpoint_name`` subfolder
    every generation and a run resumes from it (`DeOptions.checkpoint`).
    """
    prog, _ = imitation_program(evaluator, T)
    if x0 is not None:
        from hoap_drake.optim.de import program_bounds
        lo, hi = program_bounds(prog)
        x0 = np.clip(np.asarray(x0, dtype=float), lo, hi)
    t0 = time.perf_counter()
    res = solve_de(prog, _options(budget, seed, "imitation (eq. 3.14)", progress, x0=x0,
                                  checkpoint=checkpoint, folder=checkpoint_name))
    q_via = res.x
    info = None
    if refine:
        rf = refine_with_nlp(prog, res.x, description="imitation", max_iterations=10)
        info = {"solver": rf.solver, "success": rf.success, "start_cost": rf.start_cost,
                "cost": rf.cost, "feasible": rf.feasible, "improved": rf.improved,
                "relative_gain": (rf.start_cost - rf.cost) / rf.start_cost if rf.start_cost else 0.0,
                "wall_time_s": rf.wall_time_s, "message": rf.message}
        if rf.improved:
            q_via = rf.x
            res.cost = rf.cost
    return _solution("imitation", evaluator, q_via, res, time.perf_counter() - t0, refine=info)


def solve_innovation(evaluator: StandupEvaluator, imitation: Solution, *, budget=(24, 30),
                     seed: int = 0, mu: float = DEFAULT_MU, max_delta: float = DEFAULT_MAX_DELTA,
                     progress: bool = False, checkpoint=None) -> Solution:
    """Innovation (eq. 3.16) by DE over the via point's perturbation (``checkpoint``: as
    `solve_imitation`'s, subfolder ``innovation``)."""
    prog, _ = innovation_program(evaluator, imitation.q_via, imitation.motion["r"], mu=mu,
                                 max_delta=max_delta)
    t0 = time.perf_counter()
    res = solve_de(prog, _options(budget, seed, "innovation (eq. 3.16)", progress,
                                  x0=np.zeros(3), checkpoint=checkpoint, folder="innovation"))
    return _solution("innovation", evaluator, imitation.q_via + res.x, res,
                     time.perf_counter() - t0, delta=res.x)


def _perturbed_posture(rng, nominal, spread, where):
    for _ in range(100):
        q = np.asarray(nominal) + np.radians(rng.uniform(-spread, spread, 3))
        try:
            return check_posture(q, where)
        except ModelError:  # outside a limit: draw again (anything else is a bug: raise it)
            continue
    raise ConfigError(f"{where}: could not draw a posture inside the joint limits")


@dataclasses.dataclass(frozen=True)
class HypothesisRun:
    """One stand-up of the hypothesis test as a worker's task (plain data): the human RTPM,
    the robot with its perturbed postures, the DE budget and seed, the start via point, the
    checkpoint folder."""

    T: np.ndarray
    robot: RobotStandup
    budget: tuple
    seed: int
    x0: np.ndarray | None
    checkpoint: str | None


def hypothesis_run(task: HypothesisRun):
    """``(reward profile, via point, None)`` of one imitation, or ``(None, None, error)`` when
    the DE found no feasible trajectory."""
    try:
        sol = solve_imitation(StandupEvaluator(task.robot), task.T, budget=task.budget,
                              seed=task.seed, x0=task.x0,
                              checkpoint=None if task.checkpoint is None
                              else Path(task.checkpoint).parent,
                              checkpoint_name=None if task.checkpoint is None
                              else Path(task.checkpoint).name)
    except InfeasibleProgramError as exc:
        return None, None, str(exc)
    return sol.motion["r"], sol.q_via, None


def hypothesis_test(template: HumanTemplate, robot: RobotStandup, *, runs: int = 35,
                    budget=(16, 15), seed: int = 0, spread_deg: float = 4.0,
                    progress: bool = False, x0=None, executor=None,
                    checkpoint=None) -> HypothesisResult:
    """Thesis 3.5.4 (see the module docstring). Each run's DE starts with ``x0`` (the nominal
    imitation's via point, when given) in its population. Runs that find no feasible
    trajectory are listed in ``failures`` and replaced by new postures (at most ``2 runs``
    attempts). ``executor`` (`hoap_drake.parallel`): the runs, independent DE runs, go to its
    workers as plain-data tasks, as many at once as are still needed (the postures and seeds
    are drawn in the same order, so the answer is the serial one); ``checkpoint``: each
    attempt's DE state in the subfolder ``hypothesis-NN``."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(int(seed) + 1)
    profiles, postures, failures = [], [], []
    attempts = 0
    bar = None
    if progress and runs:
        from tqdm import tqdm
        bar = tqdm(total=runs, desc="hypothesis stand-ups", unit="run", leave=False)
    run_all = executor if executor is not None else (lambda fn, tasks: [fn(t) for t in tasks])
    while len(profiles) < runs and attempts < 2 * runs:
        batch = []
        # Serially one run at a time (the bar moves per run); on workers all still needed.
        size = 1 if executor is None else min(runs - len(profiles), 2 * runs - attempts)
        for _ in range(size):
            attempts += 1
            seated = _perturbed_posture(rng, robot.q_seated, spread_deg, "seated posture")
            standing = _perturbed_posture(rng, robot.q_standing, spread_deg, "standing posture")
            variant = dataclasses.replace(robot, q_seated=tuple(seated),
                                          q_standing=tuple(standing))
            batch.append((seated, standing, HypothesisRun(
                template.T_poly, variant, tuple(budget), int(rng.integers(2**31)), x0,
                None if checkpoint is None else str(Path(checkpoint) / f"hypothesis-{attempts:02d}"))))
        for (seated, standing, _), (r, q_via, error) in zip(
                batch, run_all(hypothesis_run, [task for _, _, task in batch])):
            if error is not None:
                failures.append(error)
                continue
            profiles.append(r)
            postures.append((seated, q_via, standing))
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    T_robot = e = pe = e_visited = None
    if profiles:
        T_robot, robot_counts = transition_matrix(profiles, template.n_bins, return_counts=True)
        _, human_counts = transition_matrix(list(template.rewards("poly")), template.n_bins,
                                            return_counts=True)
        e, pe = rtpm_error(template.T_poly, T_robot)
        both = (robot_counts.sum(axis=1) > 0) & (human_counts.sum(axis=1) > 0)
        e_visited, _ = rtpm_error(template.T_poly, T_robot, rows=both)
    g1 = g2 = ge = gpe = None
    note = None
    try:
        g1, g2, ge, gpe = group_comparison(template, THESIS_GROUPS)
    except DataError as exc:
        note = str(exc)
    return HypothesisResult(T_robot=T_robot, robot_e=e, robot_pe=pe,
                            robot_e_visited=e_visited, runs=len(profiles),
                            failures=failures, profiles=profiles, postures=postures,
                            T_group1=g1, T_group2=g2, group_e=ge, group_pe=gpe, group_note=note,
                            wall_time_s=time.perf_counter() - t0)


def learn_standup(demos: DemonstrationSet | HumanTemplate, config: LearnConfig = LearnConfig(),
                  robot: RobotStandup | None = None, *, progress: bool = False,
                  executor=None, checkpoint=None) -> LearnResult:
    """Run chapter 3 on a demonstration set (or a ready template); see the module docstring.

    ``executor`` (`hoap_drake.parallel`): the hypothesis test's runs go to its workers (the
    result does not depend on it; a population is not split: the vectorised simulation costs
    the same for 1 or 96 rows, docs/parallel.md). ``checkpoint``: a folder where every DE run
    saves its state each generation (a subfolder per run); a run that finds its state there
    resumes from it and the result equals the uninterrupted learning's."""
    robot = robot or RobotStandup()
    if abs(robot.timing.sample_period - 1.0 / DEFAULT_RTPM_RATE_HZ) > 1e-12:
        raise ConfigError(
            f"the robot's sample period {robot.timing.sample_period} s must equal the human "
            f"template's {1.0 / DEFAULT_RTPM_RATE_HZ} s: the RTPM is a per-sample transition"
        )
    timings = {}
    t0 = time.perf_counter()
    template = demos if isinstance(demos, HumanTemplate) else human_template(
        demos, n_bins=config.n_bins, method=config.normalisation, reading=config.reading)
    timings["template_s"] = time.perf_counter() - t0
    evaluator = StandupEvaluator(robot, robot.reward_spec(reading=config.reading))
    imitation = solve_imitation(evaluator, template.T_poly, budget=config.imitation_de,
                                seed=config.seed, refine=config.refine, progress=progress,
                                checkpoint=checkpoint)
    timings["imitation_s"] = imitation.wall_time_s
    innovation = solve_innovation(evaluator, imitation, budget=config.innovation_de,
                                  seed=config.seed, mu=config.mu, max_delta=config.max_delta,
                                  progress=progress, checkpoint=checkpoint)
    timings["innovation_s"] = innovation.wall_time_s
    kl = combined = None
    if config.variants:
        t1 = time.perf_counter()
        prog, _ = kl_program(evaluator, template.t, template.mean_reward_profile("poly"))
        res = solve_de(prog, _options(config.variants_de, config.seed, "KL (eq. 3.1)", progress,
                                      checkpoint=checkpoint, folder="kl"))
        kl = _solution("kl", evaluator, res.x, res, time.perf_counter() - t1)
        t1 = time.perf_counter()
        prog, _ = combined_program(evaluator, template.T_poly, rho=config.rho)
        res = solve_de(prog, _options(config.variants_de, config.seed,
                                      f"combined rho={config.rho:g} (eq. 3.18)", progress,
                                      checkpoint=checkpoint, folder="combined"))
        combined = _solution("combined", evaluator, res.x, res, time.perf_counter() - t1)
        timings["variants_s"] = time.perf_counter() - t1 + kl.wall_time_s
    predicted = predict_reward(template.T_poly, imitation.motion["r"])
    hyp = None
    if config.hypothesis_runs:
        hyp = hypothesis_test(template, robot, runs=config.hypothesis_runs,
                              budget=config.hypothesis_de, seed=config.seed,
                              spread_deg=config.posture_spread_deg, progress=progress,
                              x0=imitation.q_via, executor=executor, checkpoint=checkpoint)
        timings["hypothesis_s"] = hyp.wall_time_s
    return LearnResult(template=template, robot=robot, imitation=imitation,
                       innovation=innovation, kl=kl, combined=combined, predicted=predicted,
                       hypothesis=hyp, timings=timings)


def motion_metrics(robot: RobotStandup, motion: dict) -> dict:
    """Posture and balance figures of a solved motion, for the thesis' qualitative claims.

    - ``max_trunk_lean_deg``: the largest trunk angle ``q3`` (forward lean from vertical);
    - ``max_tip_ahead_ratio``: the largest distance of link 3's tip ahead of the ankle over the
      chain's length ``l1 + l2 + l3`` (how far the body reaches forward);
    - ``zmp_to_middle_mm``: mean distance of the ZMP from the middle of the sole after seat-off
      ("goes more directly to the middle");
    - ``knee_torque_below_half_s``: the time from which the knee's ``|tau|`` stays below half
      the limit (NaN if it never does);
    - ``peak_torque_nm``: per joint, after seat-off.
    """
    from hoap_drake.learning.demos.chain import chain_points

    q = motion["q"]
    t = robot.timing.sample_times
    k0 = int(np.searchsorted(t, robot.constraint_start - 1e-12))
    mid = 0.5 * (robot.zmp_range[0] + robot.zmp_range[1])
    x, _ = chain_points(np.asarray(robot.params.lengths), q)
    height = float(np.sum(robot.params.lengths))
    above = np.flatnonzero(np.abs(motion["tau"][:, 1]) >= 0.5 * robot.torque_limit)
    if not above.size:
        below = 0.0
    elif above[-1] + 1 >= t.size:
        below = float("nan")
    else:
        below = float(t[above[-1] + 1])
    return {
        "max_trunk_lean_deg": float(np.degrees(q[:, 2].max())),
        "max_tip_ahead_ratio": float(x[:, 2].max() / height),
        "zmp_to_middle_mm": float(1000.0 * np.mean(np.abs(motion["zmp"][k0:] - mid))),
        "knee_torque_below_half_s": below,
        "peak_torque_nm": np.abs(motion["tau"][k0:]).max(axis=0).tolist(),
    }


def trajectories_from_via_points(via_points: dict, robot: RobotStandup | None = None, *,
                                 sample_period: float | None = None) -> dict:
    """``{name: (t, q)}`` of the commanded splines through the given via points (rad)."""
    robot = robot or RobotStandup()
    dt = robot.timing.sample_period if sample_period is None else float(sample_period)
    if not dt > 0:
        raise ConfigError(f"sample_period: expected a positive period in s, got {sample_period}")
    t = np.arange(int(math.floor(robot.timing.t_end / dt + 1e-9)) + 1) * dt
    out = {}
    for name, q_via in via_points.items():
        q_via = check_posture(q_via, f"{name} via point")
        q, _ = standup_spline(robot.q_seated, q_via, robot.q_standing, robot.timing, t)
        out[name] = (t, q[0])
    return out


def _params_key(params: TriplePendulumParams | None):
    return None if params is None else (tuple(params.lengths), tuple(params.masses),
                                        float(params.gravity))


def _params_of_key(key) -> TriplePendulumParams:
    return TriplePendulumParams(lengths=key[0], masses=key[1], gravity=key[2])


def _robot(params: TriplePendulumParams | None, constraint_params=(),
           zmp_margin: float = 0.0) -> RobotStandup:
    kwargs = {} if params is None else {"params": params}
    return RobotStandup(constraint_models=tuple(constraint_params), zmp_margin=float(zmp_margin),
                        **kwargs)


@functools.lru_cache(maxsize=4)
def _learned_via_points(seed: int, trials: int, params: tuple | None = None,
                        constraint_params: tuple = (), zmp_margin: float = 0.0) -> tuple:
    from hoap_drake.learning.demos.synthetic_standup import (
        SyntheticConfig,
        synthetic_demonstrations,
    )

    # In memory: the numbers the C3D files would give, without writing them.
    demos = synthetic_demonstrations(SyntheticConfig(seed=seed, trials_per_participant=trials))
    robot = _robot(None if params is None else _params_of_key(params),
                   [_params_of_key(k) for k in constraint_params], zmp_margin)
    result = learn_standup(demos, LearnConfig(seed=seed, refine=False, variants=False,
                                              hypothesis_runs=0), robot)
    return tuple(result.imitation.q_via), tuple(result.innovation.q_via)


def standup_trajectories(learned: str | Path | None = None, *, seed: int = 0,
                         sample_period: float | None = None, which: str = "desired",
                         trials_per_participant: int = 20,
                         params: TriplePendulumParams | None = None,
                         constraint_params: tuple = (), zmp_margin: float = 0.0) -> dict:
    """The robot's stand-up trajectories ``{"imitation": (t, q), "innovation": (t, q)}``.

    ``learned``: a folder written by ``hoap-drake standup learn`` (its ``trajectories.npz``);
    ``None`` learns them now from the synthetic set of ``seed`` (about 20 s; cached per
    process). ``sample_period`` defaults to the learning's 10 ms. ``which="desired"`` (the
    commanded spline, what a controller should track) or ``"simulated"`` (the triple pendulum's
    PD-tracked motion at the learning's samples; ``sample_period`` must then be left at
    None). ``params``: the robot's 3-link model to learn on when ``learned`` is None (default
    table 3.1, `HOAP3_TRIPLE_PENDULUM`): its reward is the one imitated and improved (eq. 3.14,
    3.16). ``constraint_params``: further 3-link models on which the programs' ZMP, torque and
    joint-limit constraints (eq. 3.15, 3.17) must hold at the same time (the robust
    formulation of `problems.RobotStandup.constraint_models`); ``zmp_margin`` (m) shrinks the
    ZMP constraint's sole on both edges. See the module docstring for the convention.
    """
    if which not in ("desired", "simulated"):
        raise ConfigError(f"which: expected 'desired' or 'simulated', got {which!r}")
    robot = _robot(params, constraint_params, zmp_margin)
    if learned is not None:
        path = Path(learned) / "trajectories.npz"
        if not path.is_file():
            raise DataError(f"{path}: not found; run `hoap-drake standup learn --out "
                            f"{learned}` first")
        data = np.load(path)
        via = {"imitation": data["imitation_q_via"], "innovation": data["innovation_q_via"]}
        if which == "simulated":
            if sample_period is not None:
                raise ConfigError("sample_period: only for which='desired'")
            return {k: (data["t"], data[f"{k}_q"]) for k in via}
    else:
        im, inn = _learned_via_points(int(seed), int(trials_per_participant),
                                      _params_key(params),
                                      tuple(_params_key(p) for p in robot.constraint_models),
                                      float(zmp_margin))
        via = {"imitation": np.asarray(im), "innovation": np.asarray(inn)}
        if which == "simulated":
            if sample_period is not None:
                raise ConfigError("sample_period: only for which='desired'")
            ev = StandupEvaluator(robot)
            return {k: (robot.timing.sample_times, ev.evaluate(v)["q"][0]) for k, v in via.items()}
    return trajectories_from_via_points(via, robot, sample_period=sample_period)
