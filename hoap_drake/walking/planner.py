"""`ZmpPreviewPlanner`: the cart-table COM planner as a discrete Drake system (thesis 2.3.3).

Two methods behind one system, chosen by `PlannerConfig.method`:
- ``preview``: Kajita's preview servo (`hoap_drake.walking.preview.PreviewController`, eq.
  2.64-2.75), one step per sample period T with N samples of preview;
- ``mpc``: Wieber's linear MPC (`hoap_drake.walking.mpc.LinearMpc`), re-solved every
  `mpc_period` with the ZMP constrained to the support polygons, its first jerk held between
  solves.

The system runs one sample ahead: after its update at t_k its outputs describe t_{k+1}.

Derivations and findings: docs/chapter2.md#walking-planner
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from hoap_drake.errors import ConfigError
from hoap_drake.walking.mpc import LinearMpc
from hoap_drake.walking.preview import PreviewController, cart_table_model


@dataclasses.dataclass
class PlannerConfig:
    """The COM planner's settings (thesis 2.3.3 and fig. 2.10 for the defaults).

    Attributes:
      method: ``preview`` or ``mpc``.
      zc: COM height, m; 0 means the model's COM height in the `standing` posture.
      T: sample period, s (thesis: 5 ms).
      preview_samples: N, the preview length in samples (thesis: 300, 1.5 s).
      Qe: weight of the ZMP error.
      R: weight of the jerk (thesis: R/Qe = 1e-5).
      mpc_period: the MPC's own sample period, s (an integer multiple of T; Wieber: 0.1 s).
      mpc_horizon: the MPC horizon, in MPC periods (Wieber: 16, i.e. 1.6 s).
      mpc_substeps: ZMP instants constrained per MPC period (1: the period ends, as Wieber;
        mpc_period / T: every sample, about 10x slower).
      mpc_weight_jerk: the MPC's jerk weight (its ZMP weight is 1).
      mpc_solver: ``clarabel`` or ``osqp``.
    """

    method: str = "preview"
    zc: float = 0.0
    T: float = 0.005
    preview_samples: int = 300
    Qe: float = 1.0
    R: float = 1e-5
    mpc_period: float = 0.1
    mpc_horizon: int = 16
    mpc_substeps: int = 1
    mpc_weight_jerk: float = 1e-6
    mpc_solver: str = "clarabel"

    def validate(self, where: str = "planner") -> "PlannerConfig":
        if self.method not in ("preview", "mpc"):
            raise ConfigError(f"{where}.method {self.method!r} must be 'preview' or 'mpc'")
        for name in ("T", "Qe", "R", "mpc_period", "mpc_weight_jerk"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name} must be positive, got {getattr(self, name)}")
        if self.zc < 0:
            raise ConfigError(f"{where}.zc must be >= 0 (0: the model's COM height), got {self.zc}")
        if self.preview_samples < 1 or self.mpc_horizon < 1:
            raise ConfigError(f"{where}.preview_samples and mpc_horizon must be >= 1")
        r = self.mpc_period / self.T
        if abs(r - round(r)) > 1e-9:
            raise ConfigError(f"{where}.mpc_period {self.mpc_period} s must be an integer "
                              f"multiple of T = {self.T} s")
        if self.mpc_substeps < 1 or round(r) % self.mpc_substeps:
            raise ConfigError(f"{where}.mpc_substeps {self.mpc_substeps} must divide the "
                              f"{round(r)} samples of one MPC period")
        return self


class ZmpPreviewPlanner(LeafSystem):
    """The COM plan of a ZMP reference, stepped every T (outputs one sample ahead; see
    docs/chapter2.md#planner-timing).

    .. pydrake_system::

        name: ZmpPreviewPlanner
        output_ports:
        - com_state
        - com_jerk
        - zmp_reference
        - zmp_planned

    Input ports:
      footstep_shifts (2 N, only with a `plan`): each footstep's shift (x, y), m; the ZMP
        reference (and the MPC's support polygons) follow the shifted footsteps.

    Output ports:
      com_state (6): COM (x, y) m, (xd, yd) m/s, (xdd, ydd) m/s^2.
      com_jerk (2): the jerk held over the coming sample, m/s^3.
      zmp_reference (2): the ZMP reference at that sample, m.
      zmp_planned (2): the cart-table model's ZMP, p = x - (zc / g) xdd (eq. 2.66), m.

    Args:
      zmp_ref: (K, 2) the ZMP reference sampled every `config.T` from t = 0 (held beyond).
      support: (K, M, 3) support half-planes (rows a_x, a_y, b: a . p <= b) for the MPC;
        None for the preview method.
      zc: COM height, m.
      config: the PlannerConfig.
      plan: the footstep plan of `zmp_ref`, to declare the ``footstep_shifts`` input.
    """

    def __init__(self, zmp_ref: np.ndarray, support, zc: float, config: PlannerConfig, *,
                 plan=None):
        super().__init__()
        config.validate()
        self._ref = np.asarray(zmp_ref, dtype=float)
        self._ref0 = self._ref.copy()
        self._support0 = None if support is None else np.asarray(support, dtype=float)
        # With a plan, a footstep_shifts input (2 N): the ZMP reference (and the MPC's support)
        # are re-planned from the shifted footsteps when it changes (the stabiliser's step
        # adjustment); the shifts last seen are a cache, reset at initialisation.
        self._plan = plan
        self._shifts = None
        self._K = len(self._ref)
        self._T = config.T
        self._zc = zc
        self._A, self._B, self._C = cart_table_model(zc, config.T)
        self._method = config.method
        if config.method == "preview":
            self._preview = PreviewController(zc, config.T, config.preview_samples,
                                              Qe=config.Qe, R=config.R)
        else:
            if support is None:
                raise ConfigError("planner.method 'mpc' needs the support polygons")
            self._support = np.asarray(support, dtype=float)
            self._r = int(round(config.mpc_period / config.T))
            self._mpc = LinearMpc(zc, config.mpc_period, config.mpc_horizon,
                                  substeps=config.mpc_substeps,
                                  weight_jerk=config.mpc_weight_jerk, M=self._support.shape[1],
                                  solver=config.mpc_solver)
            # Fine-sample offsets of the MPC's ZMP evaluation instants.
            self._offsets = (self._r // config.mpc_substeps) * np.arange(1, self._mpc.n_eval + 1)
        # State: [x_out (6), jerk_out (2), x_next (6), e_next (2), jerk_held (2), k_out (1)],
        # where k_out is the sample the outputs describe.
        x0 = np.zeros((3, 2))
        x0[0] = self._ref[0]
        x1, e1, u0, held = self._advance(0, x0, np.zeros(2), np.zeros(2))
        self._state = self.DeclareDiscreteState(np.r_[x0.ravel(), u0, x1.ravel(), e1, held, 0])
        self.DeclarePeriodicDiscreteUpdateEvent(config.T, 0.0, self._update)
        if plan is not None:
            self._shift_in = self.DeclareVectorInputPort("footstep_shifts", 2 * len(plan.steps))
            self.DeclareInitializationPublishEvent(self._reset_shifts)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort("com_state", 6, self._calc_com, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("com_jerk", 2, self._calc_jerk, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("zmp_reference", 2, self._calc_ref,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("zmp_planned", 2, self._calc_zmp,
                                     prerequisites_of_calc=ticket)

    def _window(self, k: int, n: int) -> np.ndarray:
        return self._ref[np.minimum(np.arange(k, k + n), self._K - 1)]

    def _advance(self, k, x, e_sum, held):
        """From the state x at sample k: (x_{k+1}, e_{k+1}, jerk_k, held jerk)."""
        if self._method == "preview":
            x_next, e_next, u = self._preview._step(x, e_sum, self._window(k, self._preview.N + 1))
            return x_next, e_next, u, held
        if k % self._r == 0:
            idx = np.minimum(k + self._offsets, self._K - 1)
            jerk, _ = self._mpc._solve(x, self._ref[idx], self._support[idx], k * self._T)
            held = jerk[0]
        return self._A @ x + np.outer(self._B, held), e_sum, held.copy(), held

    def _reset_shifts(self, context):
        self._ref = self._ref0.copy()
        if self._support0 is not None:
            self._support = self._support0.copy()
        self._shifts = None
        return EventStatus.Succeeded()

    def _replan(self, context):
        shifts = self._shift_in.Eval(context)
        if self._shifts is not None and np.array_equal(shifts, self._shifts):
            return
        self._shifts = shifts.copy()
        if not np.any(shifts):
            return
        from hoap_drake.walking.stabiliser import shifted_plan
        from hoap_drake.walking.support import support_halfplanes, zmp_reference

        plan = shifted_plan(self._plan, shifts)
        self._ref = zmp_reference(plan, self._T)[1]
        if self._support0 is not None:
            self._support = support_halfplanes(plan, self._T)

    def _update(self, context, discrete_state):
        if self._plan is not None:
            self._replan(context)
        k = int(round(context.get_time() / self._T))
        z = discrete_state.get_vector(0).CopyToVector()
        x1 = z[8:14].reshape(3, 2)
        x2, e2, u1, held = self._advance(k + 1, x1, z[14:16], z[16:18])
        discrete_state.get_mutable_vector(0).SetFromVector(
            np.concatenate([x1.ravel(), u1, x2.ravel(), e2, held, [k + 1]]))
        return EventStatus.Succeeded()

    def _calc_com(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[0:6])

    def _calc_jerk(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[6:8])

    def _calc_ref(self, context, output: BasicVector):
        k = int(context.get_discrete_state(0).get_value()[18])
        output.SetFromVector(self._ref[min(k, self._K - 1)])

    def _calc_zmp(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()[0:6].reshape(3, 2)
        output.SetFromVector(self._C @ x)


def AddZmpPreviewPlanner(builder, zmp_ref, support, zc: float, config: PlannerConfig, *,
                         name: str = "hoap3.zmp_planner", plan=None) -> ZmpPreviewPlanner:
    """Adds a ZmpPreviewPlanner to `builder`."""
    system = builder.AddSystem(ZmpPreviewPlanner(zmp_ref, support, zc, config, plan=plan))
    system.set_name(name)
    return system
