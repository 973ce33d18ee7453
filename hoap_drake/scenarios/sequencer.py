"""The skill sequencer of the whole task: which skill drives the robot, and whether each ended well.

The skills are time-indexed plans (the walk's ZMP preview needs its footsteps ahead; the door's
timeline follows them), so each `ScheduledSkill` has a planned end. `SkillSequencer` holds the
current skill as abstract state; at each check it tests the current skill's end condition once
the planned end is reached, then moves on (the next skill's plan starts there) or records the
skill's named failure ("walk_to(door): the right foot 31.0 mm from its last footstep at
t = 36.40 s"), which ends the run through the task's monitor (`SequencerMonitor`).

End conditions (`end_condition`), from the robot's and the door's state:
- ``stand_up``: trunk upright (tilt under ``max_tilt``), at least ``min_trunk_height`` high and
  still (trunk speed under ``max_speed``);
- ``walk_to``: both soles within ``foot_tolerance`` of their final footsteps (x-y);
- ``open_door``: the hinge at least at the pass angle.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["ScheduledSkill", "EndTolerances", "SkillSequencer", "AddSkillSequencer", "CommandSwitch",
           "SequencerMonitor", "SequencerState"]


@dataclasses.dataclass(frozen=True)
class ScheduledSkill:
    """A planned skill: its ``label`` (e.g. ``walk_to(door)``), its kind (``stand_up``,
    ``walk_to``, ``open_door``), when it starts and is planned to end (s), which input of the
    command switch drives the robot meanwhile, and what its end condition compares against:
    ``final_feet`` ({"R": (x, y), "L": (x, y)}, m) for a walk, ``min_trunk_height`` (m) for a
    stand-up, ``pass_angle`` (rad) for the door."""

    label: str
    kind: str
    t_start: float
    t_end: float
    command_input: int
    final_feet: dict | None = None
    min_trunk_height: float = 0.0
    pass_angle: float = 0.0


@dataclasses.dataclass(frozen=True)
class EndTolerances:
    """The end conditions' thresholds: tilt (rad), trunk speed (m/s), foot position (m)."""

    max_tilt: float = math.radians(10.0)
    max_speed: float = 0.05
    foot_tolerance: float = 0.025


@dataclasses.dataclass(frozen=True)
class SequencerState:
    """The abstract state: the current skill's index (len(schedule) when all are done), when
    each skill ended (s, NaN while not), and the failure sentence ("" while none)."""

    index: int
    t_ends: tuple
    failure: str = ""


class SkillSequencer(LeafSystem):
    """Runs the scheduled skills in turn (module docstring).

    .. pydrake_system::

        name: SkillSequencer
        input_ports:
        - robot_state
        - door_state (optional)
        output_ports:
        - skill
        - command_input

    Input ``robot_state``: HOAP-3's positions and velocities (the plant's model instance state).
    Input ``door_state`` (with ``door``): the hinge angle (rad) and rate.
    Output ``skill`` (1): the current skill's index into the schedule (its length once all
    are done).
    Output ``command_input`` (1): which input of the `CommandSwitch` drives the robot in the
      current skill (the last skill's after the end).

    Args:
      plant, model: the robot (a plant context of its own evaluates the end conditions).
      schedule: the `ScheduledSkill`s in order.
      period: how often the end condition is checked, s.
      door: whether the ``door_state`` input exists (needed by an ``open_door`` skill).
    """

    def __init__(self, plant, model, schedule, *, period: float = 0.01,
                 tolerances: EndTolerances = EndTolerances(), door: bool = False):
        super().__init__()
        from hoap_drake.robot.hoap3 import SOLE_FRAMES, TRUNK_BODY

        self._schedule = list(schedule)
        self._plant, self._model = plant, model
        self._tol = tolerances
        self._plant_context = plant.CreateDefaultContext()
        self._trunk = plant.GetBodyByName(TRUNK_BODY, model)
        self._soles = {s: plant.GetFrameByName(n, model) for s, n in SOLE_FRAMES.items()}
        nx = plant.num_positions(model) + plant.num_velocities(model)
        self._robot = self.DeclareVectorInputPort("robot_state", nx)
        self._door = self.DeclareVectorInputPort("door_state", 2) if door else None
        n = len(self._schedule)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            SequencerState(0, (math.nan,) * n)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("skill", 1, self._calc_skill,
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("command_input", 1, self._calc_command_input,
                                     {self.abstract_state_ticket(self._state)})

    @property
    def schedule(self) -> list:
        return list(self._schedule)

    def state(self, context) -> SequencerState:
        return context.get_abstract_state(int(self._state)).get_value()

    def end_condition(self, skill: ScheduledSkill, context) -> str | None:
        """None when `skill` has ended well in `context`, else why not (a phrase)."""
        x = self._robot.Eval(context)
        self._plant.SetPositionsAndVelocities(self._plant_context, self._model, x)
        t = context.get_time()
        if skill.kind == "stand_up":
            X = self._plant.EvalBodyPoseInWorld(self._plant_context, self._trunk)
            V = self._plant.EvalBodySpatialVelocityInWorld(self._plant_context, self._trunk)
            tilt = math.acos(max(-1.0, min(1.0, X.rotation().matrix()[2, 2])))
            z, speed = X.translation()[2], float(np.linalg.norm(V.translational()))
            if z < skill.min_trunk_height:
                return (f"trunk at {z:.3f} m, below the {skill.min_trunk_height:.3f} m of "
                        f"standing at t = {t:.2f} s")
            if tilt > self._tol.max_tilt:
                return f"trunk tilted {math.degrees(tilt):.1f} deg at t = {t:.2f} s"
            if speed > self._tol.max_speed:
                return f"trunk still moving at {speed:.3f} m/s at t = {t:.2f} s"
            return None
        if skill.kind == "walk_to":
            for side, target in skill.final_feet.items():
                p = self._soles[side].CalcPoseInWorld(self._plant_context).translation()
                d = float(np.hypot(p[0] - target[0], p[1] - target[1]))
                if d > self._tol.foot_tolerance:
                    name = "right" if side == "R" else "left"
                    return (f"the {name} foot {d * 1e3:.1f} mm from its last footstep at "
                            f"t = {t:.2f} s (tolerance {self._tol.foot_tolerance * 1e3:.0f} mm)")
            return None
        if skill.kind == "open_door":
            angle = float(self._door.Eval(context)[0])
            if angle < skill.pass_angle:
                return (f"the door at {math.degrees(angle):.1f} deg, less than the "
                        f"{math.degrees(skill.pass_angle):.1f} deg to pass, at t = {t:.2f} s")
            return None
        raise ValueError(f"SkillSequencer: unknown skill kind {skill.kind!r}")

    def _update(self, context, state):
        s = self.state(context)
        if s.failure or s.index >= len(self._schedule):
            return
        skill = self._schedule[s.index]
        t = context.get_time()
        if t < skill.t_end - 1e-9:
            return
        why = self.end_condition(skill, context)
        if why is None:
            t_ends = list(s.t_ends)
            t_ends[s.index] = t
            new = SequencerState(s.index + 1, tuple(t_ends))
        else:
            new = dataclasses.replace(s, failure=f"{skill.label}: {why}")
        state.get_mutable_abstract_state(int(self._state)).set_value(new)

    def _calc_skill(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self.state(context).index))

    def _calc_command_input(self, context, output: BasicVector):
        i = min(self.state(context).index, len(self._schedule) - 1)
        output.SetAtIndex(0, float(self._schedule[i].command_input))


class CommandSwitch(LeafSystem):
    """Passes one of its command inputs through, chosen by ``selector`` (Drake's `PortSwitch`
    with a vector-valued selector, as the sequencer gives it).

    .. pydrake_system::

        name: CommandSwitch
        input_ports:
        - selector
        - u0
        - ...
        output_ports:
        - y

    Input ``selector`` (1): the index of the input to pass (rounded).
    Inputs ``u0``, ``u1``, ... (size each): the commands, e.g. a desired state.
    Output ``y`` (size): the selected input.
    """

    def __init__(self, size: int, n_inputs: int):
        super().__init__()
        self._selector = self.DeclareVectorInputPort("selector", 1)
        self._inputs = [self.DeclareVectorInputPort(f"u{i}", size) for i in range(n_inputs)]
        self.DeclareVectorOutputPort("y", size, self._calc)

    def _calc(self, context, output: BasicVector):
        i = int(round(self._selector.Eval(context)[0]))
        output.SetFromVector(self._inputs[i].Eval(context))


def AddSkillSequencer(builder, plant, model, schedule, *, door_state_port=None,
                      tolerances: EndTolerances = EndTolerances(),
                      period: float = 0.01) -> SkillSequencer:
    """Adds a `SkillSequencer` fed by the robot's (and, with `door_state_port`, the door's)
    state; returns it."""
    seq = builder.AddSystem(SkillSequencer(plant, model, schedule, period=period,
                                           tolerances=tolerances,
                                           door=door_state_port is not None))
    seq.set_name("whole_task.sequencer")
    builder.Connect(plant.get_state_output_port(model), seq.GetInputPort("robot_state"))
    if door_state_port is not None:
        builder.Connect(door_state_port, seq.GetInputPort("door_state"))
    return seq


class SequencerMonitor:
    """A task monitor (called by the station's fall monitor at every step): the sequencer's
    failure, once it has one."""

    def __init__(self, sequencer: SkillSequencer):
        self._seq = sequencer
        #: The wall clock (time.perf_counter, s) when each skill was first seen running.
        self.wall_start: dict[int, float] = {}

    def __call__(self, root_context):
        context = self._seq.GetMyContextFromRoot(root_context)
        state = self._seq.state(context)
        self.wall_start.setdefault(state.index, time.perf_counter())
        return state.failure or None

    def wall_times(self, wall_end: float) -> list:
        """Seconds of wall clock each skill ran (None for one that never started)."""
        out = []
        for i in range(len(self._seq.schedule)):
            if i not in self.wall_start:
                out.append(None)
                continue
            later = [t for k, t in self.wall_start.items() if k > i]
            out.append((min(later) if later else wall_end) - self.wall_start[i])
        return out
