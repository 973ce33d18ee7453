"""The sequential imitation and innovation of the door task (thesis 4.2.3, fig. 4.2-4.3;
eq. 4.8-4.10), each a ``MathematicalProgram`` solved by ``hoap_drake.optim.de.solve_de``.

- ``imitate(task, H)``: episode by episode the local generalised KL to the human profile H,
  then the global J (eq. 4.8);
- ``innovate(task, imitation)``: maximise J' (eq. 4.9) about the imitation subject to eq. 4.10;
- ``sequential_search``: the local stage of both; ``global_stage``: the global stage of both.

Derivations and findings: docs/chapter4.md#sequential-imitation-and-innovation
"""

import dataclasses
import logging
import re
import time
from pathlib import Path

import numpy as np
from pydrake.solvers import MathematicalProgram
from tqdm import tqdm

from hoap_drake.errors import DataError
from hoap_drake.learning.divergence import normalised_kl
from hoap_drake.learning.door.rewards import generalised_kl
from hoap_drake.learning.door.robot import in_D
from hoap_drake.learning.door.task import DoorTask
from hoap_drake.optim.de import DeOptions, InfeasibleProgramError, RowCache, \
    add_vectorized_constraint, add_vectorized_cost, solve_de

__all__ = ["RETRIES", "SearchResult", "global_stage", "sequential_search", "imitate",
           "innovate"]

_log = logging.getLogger(__name__)


@dataclasses.dataclass
class SearchResult:
    """One pass (imitation or innovation): decisions x (D,), profile R (E, M), episode
    means (E,), the index (J or J'), local and global DE counts, wall time."""

    x: np.ndarray
    profile: np.ndarray
    episode_means: np.ndarray
    index: float
    local_index: float
    wall_time_s: float


def _program(lo, hi, name):
    prog = MathematicalProgram()
    v = prog.NewContinuousVariables(len(lo), name)
    prog.AddBoundingBoxConstraint(lo, hi, v)
    return prog, v


def _episode_program(task: DoorTask, k, xi0, a0, lo, hi, cost_fn, extra=None, name="z"):
    """A MathematicalProgram over episode k's decisions (box lo..hi), with the episode's
    constraints, extra(k, rewards) >= 0 and the cost cost_fn(k, rewards (S, M)) -> (S,)."""
    prog, v = _program(lo, hi, name)

    # An episode without decisions (the grasp's last, to the knob) is decided by the one
    # before it: its constraints and cost join that episode's program.
    fixed_next = k + 1 < len(task.episodes) and task.episodes[k + 1].n_decisions == 0

    def run(Z):
        S = Z.shape[0]
        samples, alpha_s, xi1, a1 = task.run_episode(
            k, np.repeat(xi0[None], S, 0), np.full(S, a0), Z)
        r = task.rewards(k, samples, alpha_s, door_angle=a0)
        g = task.constraints(k, samples, alpha_s, xi1, a1, Z)
        if extra is not None:
            g = np.concatenate([g, extra(k, r)], axis=1)
        out = {"r": r, "g": g, "c": cost_fn(k, r)}
        if fixed_next:
            none = np.zeros((S, 0))
            s2, al2, xi2, a2 = task.run_episode(k + 1, xi1, a1, none)
            r2 = task.rewards(k + 1, s2, al2, door_angle=a0)
            g2 = task.constraints(k + 1, s2, al2, xi2, a2, none)
            if extra is not None:
                g2 = np.concatenate([g2, extra(k + 1, r2)], axis=1)
            out["g"] = np.concatenate([g, g2], axis=1)
            out["c"] = out["c"] + cost_fn(k + 1, r2)
        return out

    cache = RowCache(run)
    add_vectorized_cost(prog, lambda Z: cache(Z)["c"], v, "episode cost")
    m = run(((lo + hi) / 2)[None]).get("g").shape[1]
    add_vectorized_constraint(prog, lambda Z: cache(Z)["g"], np.zeros(m), np.full(m, np.inf),
                              v, "robot feasibility")
    return prog


#: A program whose DE run ends with no feasible candidate is run again this many times, each
#: with twice the population and the generations of the run before (and another seed), before
#: the error is raised: the greedy episode-by-episode search has no lookahead, so an episode
#: can inherit a start from which the feasible set is a sliver (measured: learning seed 1 left
#: pull_back episode 7 infeasible by 4.5e-6 at the shipped budget).
RETRIES = 2


def _checkpoint_folder(checkpoint, description: str, attempt: int):
    """The subfolder of ``checkpoint`` for one DE run (None: no checkpoint)."""
    if checkpoint is None:
        return None
    slug = re.sub(r"[^A-Za-z0-9]+", "-", description).strip("-").lower()
    return Path(checkpoint) / (slug + (f"-retry{attempt}" if attempt else ""))


def _solve(prog, config, *, pop, gens, x0, description, seed, checkpoint=None):
    for attempt in range(RETRIES + 1):
        opts = DeOptions(seed=int(seed) + 7919 * attempt, population_size=int(pop) << attempt,
                         max_generations=int(gens) << attempt,
                         x0=None if x0 is None else list(x0), description=description,
                         checkpoint=_checkpoint_folder(checkpoint, description, attempt))
        try:
            return solve_de(prog, opts)
        except InfeasibleProgramError:
            if attempt == RETRIES:
                raise
            _log.info("%s: no feasible candidate; retrying with population %d, %d generations",
                      description, int(pop) << (attempt + 1), int(gens) << (attempt + 1))


def global_stage(task: DoorTask, x, cost, extra=None, *, description: str, seed: int,
                 cost_name: str = "task cost",
                 constraint_name: str = "robot feasibility (task)",
                 checkpoint=None) -> np.ndarray:
    """The global stage of a search: one DE over all decisions in +- ``global_box`` about the
    local answer ``x`` (D,) (in the initial population, so the cost never gets worse), with the
    whole task's constraints and extra(R (S, E, M)) >= 0; cost(R) -> (S,). Returns ``x`` itself
    when ``global_generations`` is 0. ``checkpoint``: a folder for every DE run's state (a
    subfolder each, `DeOptions.checkpoint`), resumed from when present."""
    c = task.config
    if int(c.global_generations) <= 0:
        return x
    E = len(task.episodes)
    lo = np.concatenate([task.bounds(k)[0] for k in range(E)])
    hi = np.concatenate([task.bounds(k)[1] for k in range(E)])
    lo = np.maximum(lo, x - c.global_box)
    hi = np.minimum(hi, x + c.global_box)
    prog, v = _program(lo, hi, "x")
    cache = RowCache(lambda X: _flatten(task.rollout(X), extra))
    add_vectorized_cost(prog, lambda X: cost(cache(X)["r"]), v, cost_name)
    m = cache(x[None])["g"].shape[1]
    add_vectorized_constraint(prog, lambda X: cache(X)["g"], np.zeros(m), np.full(m, np.inf), v,
                              constraint_name)
    res = _solve(prog, c, pop=c.global_population, gens=c.global_generations, x0=x,
                 description=f"{description}: global", seed=seed + 1000,
                 checkpoint=checkpoint)
    return res.x


def sequential_search(task: DoorTask, cost_local, cost_global, *, progress: bool = False,
                      x_ref=None,
                      box: float | None = None, extra_local=None, extra_global=None,
                      description: str = "imitation", seed: int = 0,
                      checkpoint=None) -> np.ndarray:
    """Episode by episode (local), then over the whole task (global), with solve_de.

    cost_local(k, r (S, M)) -> (S,); cost_global(R (S, E, M)) -> (S,); x_ref and box: search
    each decision in x_ref +- box (the innovation's perturbation) instead of its full box;
    extra_local(k, r) / extra_global(R): more constraints g >= 0 (eq. 4.10).
    Returns the decision vector (D,).
    """
    c = task.config
    D = int(task.offsets[-1])
    x = np.zeros(D)
    xi, a = task.start_state()
    xi = xi[None]
    alpha = np.array([a])
    if x_ref is not None:
        out_ref = task.rollout(x_ref[None])
        via_ref, alpha_ref = out_ref["via"][0], out_ref["alpha"][0]
    episodes = tqdm(list(enumerate(task.episodes)), desc=description, unit="episode",
                    disable=not progress, leave=False)
    for k, ep in episodes:
        sl = slice(task.offsets[k], task.offsets[k + 1])
        lo, hi = task.bounds(k)
        x0 = None
        if x_ref is not None and ep.n_decisions:
            centre = x_ref[sl].copy()
            if ep.kind == "hand":
                # A hand via point is absolute: perturbed about the imitation's.
                lo = np.maximum(lo, centre - box)
                hi = np.minimum(hi, centre + box)
            else:
                # The perturbation is of the imitation's via point (fig. 4.3: q_imitation +
                # Delta q), so it does not accumulate from step to step.
                centre[:3] = via_ref[k, :3] - xi[0, :3]
                if ep.kind == "pull":
                    centre[3] = alpha_ref[k] - alpha[0]
                lo = np.maximum(lo, centre - box)
                hi = np.minimum(hi, centre + box)
            if np.any(lo > hi):
                raise DataError(f"{description}: {ep.behaviour} episode {ep.index + 1}: the "
                                "perturbation box about the imitation lies outside the "
                                "decision's bounds; widen innovation_box")
            x0 = np.clip(centre, lo, hi)
        if ep.n_decisions:
            prog = _episode_program(task, k, xi[0], float(alpha[0]), lo, hi, cost_local,
                                    extra_local)
            res = _solve(prog, c, pop=c.de_population, gens=c.de_generations, x0=x0,
                         description=f"{description}: {ep.behaviour} episode {ep.index + 1}",
                         seed=seed + k, checkpoint=checkpoint)
            x[sl] = res.x
        _, _, xi, alpha = task.run_episode(k, xi, alpha, x[None, sl])
    return global_stage(task, x, cost_global, extra_global, description=description, seed=seed,
                        checkpoint=checkpoint)


def _flatten(out, extra):
    g = np.concatenate(out["g"], axis=1)
    if extra is not None:
        g = np.concatenate([g, extra(out["r"])], axis=1)
    return {"r": out["r"], "g": g}


def imitate(task: DoorTask, H: np.ndarray, *, seed: int, progress: bool = False,
            checkpoint=None) -> SearchResult:
    """Local generalised KL per episode to the human profile H (E, M), then global J."""
    t0 = time.perf_counter()
    total = H.sum()
    local = lambda k, r: generalised_kl(H[k][None] / total, r / total)
    glob = lambda R: normalised_kl(H.reshape(1, -1), R.reshape(R.shape[0], -1))
    x = sequential_search(task, local, glob, description="imitation", seed=seed,
                          progress=progress, checkpoint=checkpoint)
    R = task.rollout(x[None])["r"][0]
    return SearchResult(x, R, R.mean(axis=1), float(glob(R[None])[0]),
                        float(sum(local(k, R[k][None])[0] for k in range(len(R)))),
                        time.perf_counter() - t0)


def _decision_to(task: DoorTask, k: int, xi0, a0, via, alpha_via):
    """Episode k's decisions (S, n) that take the state (xi0, a0) to the via point
    (via (S, 6), alpha_via (S,))."""
    kind = task.episodes[k].kind
    if kind == "com":
        return via[:, :3] - xi0[:, :3]
    if kind == "pull":
        return np.column_stack([via[:, :3] - xi0[:, :3], alpha_via - a0])
    if kind == "hand":
        return via[:, 3:].copy()
    return np.zeros((via.shape[0], 0))


def _box_margin(task: DoorTask, k: int, z):
    """g >= 0 when decisions z (S, n) lie in episode k's box."""
    lo, hi = task.bounds(k)
    if lo.size == 0:
        return np.zeros((z.shape[0], 0))
    return np.concatenate([z - lo, hi - z], axis=1)


def innovate(task: DoorTask, imitation: SearchResult, *, seed: int,
             progress: bool = False, checkpoint=None) -> SearchResult:
    """Maximise J' (eq. 4.9) about the imitation, each episode's mean >= the imitation's
    (eq. 4.10): a local stage episode by episode, then ``global_stage``. See
    docs/chapter4.md#innovation-local-and-global-stages."""
    t0 = time.perf_counter()
    c = task.config
    Q = imitation.profile
    total = Q.sum()
    mu = imitation.episode_means
    ref = task.rollout(imitation.x[None])
    V_ref, A_ref = ref["via"][0], ref["alpha"][0]
    E = len(task.episodes)

    def jp(k, r):  # J' terms of episode k, r (S, M)
        p = np.maximum(r / total, 1e-12)
        return (p * np.log(p / (Q[k][None] / total))).sum(axis=1)

    V, A = V_ref.copy(), A_ref.copy()
    xi, a = task.start_state()
    for k, ep in tqdm(list(enumerate(task.episodes)), desc="innovation", unit="episode",
                     disable=not progress, leave=False):
        if ep.n_decisions == 0:
            xi, a = V[k], A[k]
            continue
        n = ep.n_decisions
        box = np.full(n, c.innovation_box)
        prog, v = _program(-box, box, "delta")
        xi0, a0 = xi.copy(), float(a)
        # Episodes k + 1, ... follow the imitation's via points until the state is the
        # imitation's again: a COM step resets the COM (and a pull step the door angle), a
        # hand episode only the hand, so the rest of a hand behaviour joins the program.
        pair = [k]
        for j in range(k + 1, E):
            pair.append(j)
            if task.episodes[j].kind in ("com", "pull"):
                break

        def run(Dl, k=k, xi0=xi0, a0=a0, pair=pair):
            S = Dl.shape[0]
            via = np.repeat(V_ref[k][None], S, 0)
            al = np.full(S, A_ref[k])
            if task.episodes[k].kind in ("com", "pull"):
                via[:, :3] += Dl[:, :3]
                if task.episodes[k].kind == "com":
                    via[:, 3:] = in_D(via[:, :3], task.body.p_CH)
                else:
                    al = al + Dl[:, 3]
                    via[:, 3:] = task.door.knob_at(al)
            else:
                via[:, :3] = xi0[:3]  # the COM stands in hand episodes
                via[:, 3:] += Dl
            xs, als = np.repeat(xi0[None], S, 0), np.full(S, a0)
            cost = np.zeros(S)
            gs = []
            for j in pair:
                if j == k:
                    z = _decision_to(task, j, xs, als, via, al)
                else:
                    z = _decision_to(task, j, xs, als, np.repeat(V_ref[j][None], S, 0),
                                     np.full(S, A_ref[j]))
                samples, alpha_s, xs2, als2 = task.run_episode(j, xs, als, z)
                r = task.rewards(j, samples, alpha_s, door_angle=als)
                gs += [task.constraints(j, samples, alpha_s, xs2, als2, z),
                       _box_margin(task, j, z), (r.mean(axis=1) - mu[j])[:, None]]
                cost = cost - jp(j, r)
                xs, als = xs2, als2
            return {"c": cost, "g": np.concatenate(gs, axis=1), "via": via, "alpha": al}

        cache = RowCache(run)
        add_vectorized_cost(prog, lambda Z: cache(Z)["c"], v, "innovation cost (eq. 4.9)")
        m = run(np.zeros((1, n)))["g"].shape[1]
        add_vectorized_constraint(prog, lambda Z: cache(Z)["g"], np.zeros(m), np.full(m, np.inf),
                                  v, "robot feasibility and eq. 4.10")
        res = _solve(prog, c, pop=c.de_population, gens=c.de_generations, x0=np.zeros(n),
                     description=f"innovation: {ep.behaviour} episode {ep.index + 1}",
                     seed=seed + k, checkpoint=checkpoint)
        out = run(res.x[None])
        V[k], A[k] = out["via"][0], out["alpha"][0]
        xi, a = V[k], A[k]
    # Back to decisions.
    x = np.zeros(int(task.offsets[-1]))
    xs, als = task.start_state()
    xs, als = xs[None], np.array([als])
    for k in range(E):
        z = _decision_to(task, k, xs, als, V[k][None], A[k][None])
        x[task.offsets[k]:task.offsets[k + 1]] = z[0]
        _, _, xs, als = task.run_episode(k, xs, als, z)

    def jprime(R):
        p = np.maximum(R / total, 1e-12)
        return (p * np.log(p / (Q / total))).reshape(R.shape[0], -1).sum(axis=1)

    local_R = task.rollout(x[None])["r"][0]
    local_index = float(jprime(local_R[None])[0])
    x = global_stage(task, x, lambda R: -jprime(R), lambda R: R.mean(axis=2) - mu[None, :],
                     description="innovation", seed=seed, cost_name="innovation J' (task)",
                     constraint_name="robot feasibility and eq. 4.10 (task)",
                     checkpoint=checkpoint)
    R = task.rollout(x[None])["r"][0]
    return SearchResult(x, R, R.mean(axis=1), float(jprime(R[None])[0]), local_index,
                        time.perf_counter() - t0)
