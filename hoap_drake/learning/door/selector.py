"""The behaviour selector pi(b | s) of the door task (thesis 4.3.2, eq. 4.11-4.12).

``SelectorMatrix.fit(trajectories_by_behaviour)`` (z sub-states per state, counts per
behaviour), ``.probabilities(x)`` / ``.select(x)``, ``.for_robot(rho)``, ``to_dict`` /
``from_dict``; the ``BehaviourSelector`` LeafSystem (``AddBehaviourSelector``): input port
``state`` (6), output ports ``behaviour`` (1, index into ``BEHAVIOURS``) and
``probabilities`` (4).

The temporal model over the selector (not in the thesis, which selects each sample on its own):
a hidden-Markov forward filter over the four behaviours, the selector's probabilities as the
emissions and a left-to-right transition matrix (a behaviour is followed by the next one only,
``release`` is absorbing, the stay probability from each behaviour's expected duration):
``left_to_right_transitions``, ``forward_step``, ``forward_filter``; the ``BehaviourFilter``
LeafSystem (``AddBehaviourFilter``, discrete state = the filtered belief): input port
``probabilities`` (4), output ports ``behaviour`` (1) and ``belief`` (4).

Derivations and findings: docs/chapter4.md#behaviour-selector
"""

from __future__ import annotations

import logging
from typing import Mapping

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.plan import BEHAVIOURS, STATE_NAMES

__all__ = [
    "ANGLE_STATES",
    "COUNTINGS",
    "DEFAULT_SUBSTATES",
    "HUMAN_DOOR_WIDTH",
    "ROBOT_DOOR_WIDTH",
    "ROBOT_SCALE_FACTOR",
    "SelectorMatrix",
    "BehaviourSelector",
    "AddBehaviourSelector",
    "EMISSION_FLOOR",
    "left_to_right_transitions",
    "forward_step",
    "forward_filter",
    "BehaviourFilter",
    "AddBehaviourFilter",
]

_log = logging.getLogger(__name__)

#: State components that are angles (not scaled by rho).
ANGLE_STATES = ("theta_com",)
#: How samples are counted into the selector matrix (module docstring).
COUNTINGS = ("per_sample", "balanced")
#: Sub-states per state (the papers' z).
DEFAULT_SUBSTATES = 10
#: Panel widths of the human's door (synthetic demonstrations) and the robot's (models/door.sdf), m.
HUMAN_DOOR_WIDTH = 0.90
ROBOT_DOOR_WIDTH = 0.44
#: rho of thesis 4.3.2: the human door over the robot door; robot positions = human / rho.
ROBOT_SCALE_FACTOR = HUMAN_DOOR_WIDTH / ROBOT_DOOR_WIDTH


def _states(trial, where: str) -> np.ndarray:
    """A trial as ``(n, 6)`` states: an array, or a ``(t, xi, xi_dot)`` triple."""
    xi = trial[1] if isinstance(trial, tuple) else trial
    xi = np.asarray(xi, dtype=float)
    if xi.ndim != 2 or xi.shape[1] != len(STATE_NAMES):
        raise DataError(f"{where}: states of shape {xi.shape}; expected (n, {len(STATE_NAMES)}) "
                        f"columns {STATE_NAMES}")
    if xi.shape[0] == 0:
        raise DataError(f"{where}: no samples")
    bad = ~np.isfinite(xi).all(axis=1)
    if bad.any():
        raise DataError(f"{where}: non-finite state at sample {int(np.flatnonzero(bad)[0])}; "
                        f"fill or drop the gap first")
    return xi


def _by_behaviour(trajectories_by_behaviour: Mapping) -> list[list[np.ndarray]]:
    if not isinstance(trajectories_by_behaviour, Mapping):
        raise DataError("selector: expected a mapping behaviour name -> list of trials")
    unknown = set(trajectories_by_behaviour) - set(BEHAVIOURS)
    if unknown:
        raise DataError(f"selector: unknown behaviour(s) {sorted(unknown)}; expected {BEHAVIOURS}")
    out = []
    for b in BEHAVIOURS:
        trials = trajectories_by_behaviour.get(b)
        if not trials:
            raise DataError(f"selector: behaviour {b!r} has no trials; every behaviour of "
                            f"{BEHAVIOURS} needs demonstrations")
        out.append([_states(tr, f"behaviour {b!r}, trial {j}") for j, tr in enumerate(trials)])
    return out


class SelectorMatrix:
    """The selector matrix of fig. 4.8 and the selector of eq. 4.11-4.12.

    Attributes:
        lower, upper: ``(6,)`` the range of each state (m, rad), ``upper > lower``.
        matrix: ``(6, z, 4)``, ``matrix[i, a, b] = P(b | s_i in sub-state a)``; rows over ``b``
            sum to 1.
        counts: ``(6, z, 4)`` the raw sample counts (None if not known).
        counting, smoothing: how ``matrix`` was made (module docstring).
        rho: the scale factor applied to the positions' edges (1 for the human).
    """

    def __init__(self, lower, upper, matrix, *, counts=None, counting: str = "per_sample",
                 smoothing: float = 1.0, rho: float = 1.0):
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        matrix = np.asarray(matrix, dtype=float)
        n, m = len(STATE_NAMES), len(BEHAVIOURS)
        if lower.shape != (n,) or upper.shape != (n,):
            raise DataError(f"SelectorMatrix: lower {lower.shape} / upper {upper.shape}; "
                            f"expected ({n},)")
        if not np.all(upper > lower):
            i = int(np.flatnonzero(~(upper > lower))[0])
            raise DataError(f"SelectorMatrix: state {STATE_NAMES[i]!r} has an empty range "
                            f"[{lower[i]}, {upper[i]}]; the demonstrations never vary it")
        if matrix.ndim != 3 or matrix.shape[0] != n or matrix.shape[2] != m or matrix.shape[1] < 1:
            raise DataError(f"SelectorMatrix: matrix of shape {matrix.shape}; expected "
                            f"({n}, z, {m})")
        if np.any(matrix <= 0) or not np.allclose(matrix.sum(axis=2), 1.0, atol=1e-9):
            raise DataError("SelectorMatrix: every sub-state's row must be a positive "
                            "distribution over the behaviours (sum 1)")
        if counting not in COUNTINGS:
            raise ConfigError(f"SelectorMatrix.counting = {counting!r}; expected one of "
                              f"{COUNTINGS}")
        if not float(rho) > 0:
            raise ConfigError(f"SelectorMatrix.rho: expected a positive scale factor, got {rho}")
        self.lower, self.upper, self.matrix = lower, upper, matrix
        self.counts = None if counts is None else np.asarray(counts, dtype=float)
        self.counting, self.smoothing, self.rho = counting, float(smoothing), float(rho)
        self._logm = np.log(matrix)

    # -- fitting
    @classmethod
    def fit(cls, trajectories_by_behaviour: Mapping, *, n_substates: int = DEFAULT_SUBSTATES,
            smoothing: float = 1.0, counting: str = "per_sample") -> "SelectorMatrix":
        """From human trials per behaviour (``{name: [xi (n, 6) or (t, xi, xi_dot), ...]}``,
        frame D): ranges over all the data, sub-state counts, smoothed probabilities."""
        z = int(n_substates)
        if z < 1:
            raise ConfigError(f"n_substates: expected a positive count, got {n_substates}")
        alpha = float(smoothing)
        if not alpha > 0:
            raise ConfigError(f"smoothing: expected a positive Laplace count, got {smoothing} "
                              f"(0 would let an unvisited sub-state veto every behaviour)")
        if counting not in COUNTINGS:
            raise ConfigError(f"counting = {counting!r}; expected one of {COUNTINGS}")
        per_b = [np.concatenate(trials) for trials in _by_behaviour(trajectories_by_behaviour)]
        allx = np.concatenate(per_b)
        lower, upper = allx.min(axis=0), allx.max(axis=0)
        flat = ~(upper > lower)
        if flat.any():
            i = int(np.flatnonzero(flat)[0])
            raise DataError(f"selector: state {STATE_NAMES[i]!r} is constant ({lower[i]}) over "
                            f"all the demonstrations; it cannot be split into sub-states")
        n, m = len(STATE_NAMES), len(BEHAVIOURS)
        counts = np.zeros((n, z, m))
        for b, xb in enumerate(per_b):
            a = _substate(xb, lower, upper, z)                  # (n_b, 6)
            for i in range(n):
                counts[i, :, b] = np.bincount(a[:, i], minlength=z)
        if counting == "balanced":
            p_a_b = (counts + alpha) / (counts.sum(axis=1, keepdims=True) + z * alpha)
            matrix = p_a_b / p_a_b.sum(axis=2, keepdims=True)
        else:
            matrix = (counts + alpha) / (counts.sum(axis=2, keepdims=True) + m * alpha)
        _log.info("selector: %d sub-states per state from %s samples per behaviour", z,
                  [int(x.shape[0]) for x in per_b])
        return cls(lower, upper, matrix, counts=counts, counting=counting, smoothing=alpha)

    # -- use
    @property
    def n_substates(self) -> int:
        return int(self.matrix.shape[1])

    @property
    def edges(self) -> np.ndarray:
        """``(6, z + 1)`` sub-state edges of each state (m, rad)."""
        u = np.linspace(0.0, 1.0, self.n_substates + 1)
        return self.lower[:, None] + u[None, :] * (self.upper - self.lower)[:, None]

    def _xi(self, xi) -> tuple[np.ndarray, bool]:
        xi = np.asarray(xi, dtype=float)
        single = xi.ndim == 1
        x2 = xi[None] if single else xi
        if x2.ndim != 2 or x2.shape[1] != len(STATE_NAMES):
            raise DataError(f"selector: expected states (n, 6) or (6,) {STATE_NAMES}, got "
                            f"shape {xi.shape}")
        if not np.all(np.isfinite(x2)):
            raise DataError("selector: non-finite state")
        return x2, single

    def substates(self, xi) -> np.ndarray:
        """Sub-state index ``(n, 6)`` (or ``(6,)``) of each state, clipped to ``0 .. z - 1``."""
        x2, single = self._xi(xi)
        a = _substate(x2, self.lower, self.upper, self.n_substates)
        return a[0] if single else a

    def probabilities(self, xi) -> np.ndarray:
        """``P(b | s_hat)`` of eq. 4.11, normalised over the 4 behaviours: ``(n, 4)``."""
        x2, single = self._xi(xi)
        a = _substate(x2, self.lower, self.upper, self.n_substates)
        logp = self._logm[_ROWS, a].sum(axis=1)                                   # (n, 4)
        p = np.exp(logp - logp.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        return p[0] if single else p

    def select(self, xi) -> np.ndarray:
        """Eq. 4.12: the index into ``BEHAVIOURS`` of the most probable behaviour, ``(n,)``."""
        return np.argmax(self.probabilities(xi), axis=-1)

    def for_robot(self, rho: float = ROBOT_SCALE_FACTOR) -> "SelectorMatrix":
        """The robot's selector: position edges divided by ``rho`` about frame D's origin,
        angles unchanged (module docstring). ``rho`` is relative to this selector's scale."""
        rho = float(rho)
        if not rho > 0:
            raise ConfigError(f"for_robot: expected a positive scale factor rho, got {rho}")
        scale = np.array([1.0 if name in ANGLE_STATES else 1.0 / rho for name in STATE_NAMES])
        return SelectorMatrix(self.lower * scale, self.upper * scale, self.matrix,
                              counts=self.counts, counting=self.counting,
                              smoothing=self.smoothing, rho=self.rho * rho)

    # -- files
    def to_dict(self) -> dict:
        return {"kind": "selector_matrix", "behaviours": list(BEHAVIOURS),
                "state_names": list(STATE_NAMES), "n_substates": self.n_substates,
                "lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "matrix": self.matrix.tolist(),
                "counts": None if self.counts is None else self.counts.tolist(),
                "counting": self.counting, "smoothing": self.smoothing, "rho": self.rho}

    @classmethod
    def from_dict(cls, data: dict) -> "SelectorMatrix":
        if not isinstance(data, dict) or data.get("kind") != "selector_matrix":
            raise DataError("SelectorMatrix.from_dict: expected a dict with kind "
                            "'selector_matrix' (as written by SelectorMatrix.to_dict)")
        if (tuple(data.get("behaviours", ())) != BEHAVIOURS
                or tuple(data.get("state_names", ())) != STATE_NAMES):
            raise DataError(f"SelectorMatrix.from_dict: behaviours {data.get('behaviours')} / "
                            f"states {data.get('state_names')} differ from {BEHAVIOURS} / "
                            f"{STATE_NAMES}")
        try:
            return cls(data["lower"], data["upper"], data["matrix"], counts=data.get("counts"),
                       counting=data["counting"], smoothing=data["smoothing"], rho=data["rho"])
        except KeyError as exc:
            raise DataError(f"SelectorMatrix.from_dict: missing field {exc}") from exc


_ROWS = np.arange(len(STATE_NAMES))[None, :]


def _substate(x: np.ndarray, lower, upper, z: int) -> np.ndarray:
    a = np.floor((x - lower) / (upper - lower) * z).astype(int)
    return np.clip(a, 0, z - 1)


# --------------------------------------------------------------------------- Drake
class BehaviourSelector(LeafSystem):
    """The behaviour selector of eq. 4.11-4.12 online.

    .. pydrake_system::

        name: BehaviourSelector
        input_ports:
        - state
        output_ports:
        - behaviour
        - probabilities

    - ``state`` (6; m, m, rad, m, m, m): ``xi = (x_com, y_com, theta_com, x_hand, y_hand,
      z_hand)`` in frame D (``plan.STATE_NAMES``).
    - ``behaviour`` (1): the index into ``plan.BEHAVIOURS`` of the most probable behaviour
      (eq. 4.12), as a float (0 approach, 1 grasp, 2 pull_back, 3 release).
    - ``probabilities`` (4): ``P(b | state)`` of eq. 4.11, normalised to sum 1, in
      ``BEHAVIOURS`` order.

    Stateless, direct feedthrough. Construct with a ``SelectorMatrix`` already at the robot's
    scale (``SelectorMatrix.for_robot``).
    """

    def __init__(self, selector: SelectorMatrix):
        super().__init__()
        if not isinstance(selector, SelectorMatrix):
            raise ConfigError(f"BehaviourSelector: expected a SelectorMatrix, got "
                              f"{type(selector).__name__}")
        self._selector = selector
        self._state = self.DeclareVectorInputPort("state", len(STATE_NAMES))
        self.DeclareVectorOutputPort("behaviour", 1, self._calc_behaviour,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})
        self.DeclareVectorOutputPort("probabilities", len(BEHAVIOURS), self._calc_probabilities,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})

    def selector(self) -> SelectorMatrix:
        return self._selector

    def _p(self, context) -> np.ndarray:
        return self._selector.probabilities(np.asarray(self._state.Eval(context), dtype=float))

    def _calc_behaviour(self, context, output: BasicVector):
        output.SetFromVector([float(np.argmax(self._p(context)))])

    def _calc_probabilities(self, context, output: BasicVector):
        output.SetFromVector(self._p(context))


def AddBehaviourSelector(builder: DiagramBuilder, selector: SelectorMatrix, *,
                         name: str = "door.behaviour_selector") -> BehaviourSelector:
    """Add a ``BehaviourSelector`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(BehaviourSelector(selector))
    system.set_name(name)
    return system


# --------------------------------------------------------------------------- temporal model
#: The least emission the filter takes from the selector: the selector's probabilities are
#: normalised in floating point and can underflow to 0, and one zero would veto a behaviour
#: for good (the same reason as the matrix's Laplace smoothing).
EMISSION_FLOOR = 1e-12


def left_to_right_transitions(durations, dt: float) -> np.ndarray:
    """The ``(4, 4)`` transition matrix ``A[i, j] = P(b_{k+1} = j | b_k = i)`` of the
    left-to-right chain approach -> grasp -> pull_back -> release over steps of ``dt`` s: each
    behaviour stays with probability ``1 - dt / d_i`` (a geometric sojourn of mean ``d_i``, the
    behaviour's expected duration, s) and otherwise moves to the next; ``release`` is
    absorbing (its duration is not used)."""
    d = np.asarray(durations, dtype=float).reshape(-1)
    m = len(BEHAVIOURS)
    if d.shape != (m,) or not np.all(np.isfinite(d)) or np.any(d[:-1] <= 0):
        raise ConfigError(f"left_to_right_transitions: durations {d.tolist()}; expected {m} "
                          f"finite expected durations (s), the first {m - 1} positive, in "
                          f"{BEHAVIOURS} order")
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"left_to_right_transitions: dt = {dt!r}; expected a positive step, s")
    leave = np.minimum(1.0, dt / d[:-1])
    A = np.zeros((m, m))
    A[np.arange(m - 1), np.arange(m - 1)] = 1.0 - leave
    A[np.arange(m - 1), np.arange(1, m)] = leave
    A[m - 1, m - 1] = 1.0
    return A


def forward_step(belief, emission, A) -> np.ndarray:
    """One step of the HMM forward filter: ``b' ~ max(e, EMISSION_FLOOR) * (A^T b)``,
    normalised to sum 1 (``belief`` and ``emission``: ``(4,)``, ``A`` of
    `left_to_right_transitions`)."""
    b = np.asarray(belief, dtype=float)
    e = np.asarray(emission, dtype=float)
    if e.shape != (len(BEHAVIOURS),) or not np.all(np.isfinite(e)):
        raise DataError(f"forward_step: emission {e.tolist()}; expected {len(BEHAVIOURS)} finite "
                        "probabilities")
    new = np.maximum(e, EMISSION_FLOOR) * (A.T @ b)
    return new / new.sum()


def forward_filter(emissions, A, initial=None) -> np.ndarray:
    """The filtered beliefs ``(n, 4)`` of a sequence of emissions ``(n, 4)`` (each row the
    selector's probabilities), from ``initial`` (default: certainly ``approach``)."""
    E = np.asarray(emissions, dtype=float)
    if E.ndim != 2 or E.shape[1] != len(BEHAVIOURS):
        raise DataError(f"forward_filter: emissions of shape {E.shape}; expected (n, "
                        f"{len(BEHAVIOURS)})")
    b = _initial_belief(initial)
    out = np.empty_like(E)
    for k, e in enumerate(E):
        b = out[k] = forward_step(b, e, A)
    return out


def _initial_belief(initial) -> np.ndarray:
    m = len(BEHAVIOURS)
    if initial is None:
        return np.eye(m)[0]
    b = np.asarray(initial, dtype=float)
    if b.shape != (m,) or np.any(b < 0) or not np.isclose(b.sum(), 1.0):
        raise DataError(f"initial belief {b.tolist()}: expected {m} non-negative numbers that "
                        "sum to 1")
    return b


class BehaviourFilter(LeafSystem):
    """The selector's temporal model online: the HMM forward filter of `forward_step`.

    .. pydrake_system::

        name: BehaviourFilter
        input_ports:
        - probabilities
        output_ports:
        - behaviour
        - belief

    - ``probabilities`` (4): the selector's ``P(b | state)`` (`BehaviourSelector`), the
      emissions, in ``BEHAVIOURS`` order.
    - ``behaviour`` (1): the index into ``plan.BEHAVIOURS`` of the most probable behaviour under
      the filtered belief, as a float.
    - ``belief`` (4): the filtered belief ``P(b_k | e_1 .. e_k)``, sums to 1.

    Discrete state: the belief (4), updated every ``period`` s (from t = ``start_time`` +
    ``period``: the door behaviour's start, e.g. after a walk to the door) by
    `forward_step` with the transition matrix of `left_to_right_transitions` (``durations``:
    each behaviour's expected duration, s); it starts at ``initial`` (default: certainly
    ``approach``). The outputs read the state only (no direct feedthrough).
    """

    def __init__(self, durations, period: float, initial=None, start_time: float = 0.0):
        super().__init__()
        self._A = left_to_right_transitions(durations, period)
        self._period = float(period)
        b0 = _initial_belief(initial)
        self._input = self.DeclareVectorInputPort("probabilities", len(BEHAVIOURS))
        self._belief = self.DeclareDiscreteState(b0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, float(start_time) + self._period,
                                                self._update)
        self.DeclareStateOutputPort("belief", self._belief)
        self.DeclareVectorOutputPort("behaviour", 1, self._calc_behaviour,
                                     prerequisites_of_calc={
                                         self.discrete_state_ticket(self._belief)})

    def transitions(self) -> np.ndarray:
        return self._A.copy()

    def _update(self, context, discrete_state):
        b = context.get_discrete_state(self._belief).get_value()
        e = np.asarray(self._input.Eval(context), dtype=float)
        discrete_state.get_mutable_vector(self._belief).SetFromVector(forward_step(b, e, self._A))

    def _calc_behaviour(self, context, output: BasicVector):
        b = context.get_discrete_state(self._belief).get_value()
        output.SetFromVector([float(np.argmax(b))])


def AddBehaviourFilter(builder: DiagramBuilder, selector: BehaviourSelector, durations,
                       period: float, *, name: str = "door.behaviour_filter",
                       start_time: float = 0.0) -> BehaviourFilter:
    """Add a ``BehaviourFilter`` named ``name`` fed by ``selector``'s ``probabilities``,
    filtering from `start_time` (s), and return it."""
    system = builder.AddSystem(BehaviourFilter(durations, period, start_time=start_time))
    system.set_name(name)
    builder.Connect(selector.GetOutputPort("probabilities"), system.GetInputPort("probabilities"))
    return system
