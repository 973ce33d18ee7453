"""Postures and skills as a graph, and the plan of an order as a search on it (thesis 6.5,
fig. 6.9: the postural states and the skills between them; 7.3: the decision module).

- `POSTURES`: ``seated``, ``standing_by_chair``, ``standing_by_door``, ``door_open``.
- `Skill`: an edge of the graph: ``name`` (``stand_up``, ``walk_to``, ``open_door``), the place
  it goes to (``walk_to``'s argument), its ``precondition`` posture, its ``result`` posture and a
  cost (a nominal duration, s) for the search. `skill_graph(world)` lists the edges the World
  allows: ``stand_up`` needs a chair, ``walk_to(p)`` a place p, ``open_door`` a door.
- `plan_order(order, world, start)` -> `Plan`: each goal of the order (`orders.Goal`) becomes a
  set of target postures and Dijkstra's search on the graph finds the cheapest skills from the
  current posture to one of them; the goals are planned one after the other from where the
  previous one ended. A plan is a list of `PlannedSkill` (``name``, ``arguments``: JSON data:
  places, poses in World), `Plan.to_dict` its JSON.
- Refusals (`OrderError`, one line, the reason): an action without a skill ("cannot sit down:
  no skill for it"), an object the World lacks ("cannot open the window: no such object in the
  environment"), an object the skill does not apply to ("cannot open the chair: no skill for
  it"), ``stand up`` when not seated ("cannot stand up: already standing"; the choice is
  documented in docs/orders.md), a goal the graph cannot reach from the start, an order that
  asks for nothing to be done.

Rules and costs: docs/orders.md#skills-and-postures
"""

from __future__ import annotations

import dataclasses
import heapq
import math

from hoap_drake.errors import OrderError
from hoap_drake.planning.orders import Goal, Order, parse_order
from hoap_drake.planning.world import Pose2, World

__all__ = ["POSTURES", "SKILL_NAMES", "Skill", "PlannedSkill", "Plan", "skill_graph",
           "plan_order", "plan_goals", "WALK_SPEED", "STAND_UP_COST", "OPEN_DOOR_COST"]

#: The postural states of fig. 6.9.
POSTURES = ("seated", "standing_by_chair", "standing_by_door", "door_open")
#: The skills the robot has.
SKILL_NAMES = ("stand_up", "walk_to", "open_door")
#: Costs of the search: nominal durations, s (walk: distance / WALK_SPEED; the door gait's
#: 0.04 m steps every 0.8 s).
WALK_SPEED = 0.05
STAND_UP_COST = 5.0
OPEN_DOOR_COST = 20.0
#: Where a standing posture is: the object whose pose it stands at.
_POSTURE_PLACE = {"standing_by_chair": "chair", "standing_by_door": "door",
                  "door_open": "door"}
#: The actions no skill carries out (the grammar knows them, the robot cannot do them).
_NO_SKILL = ("sit_down", "close", "pick_up", "stop")


def _describe(posture: str) -> str:
    return {"seated": "seated on the chair", "standing_by_chair": "standing by the chair",
            "standing_by_door": "standing by the door",
            "door_open": "standing by the open door"}[posture]


@dataclasses.dataclass(frozen=True)
class Skill:
    """An edge of the posture graph: ``name`` (one of `SKILL_NAMES`), ``place`` (walk_to's
    argument, else None), ``precondition`` and ``result`` (postures), ``cost`` (s)."""

    name: str
    place: str | None
    precondition: str
    result: str
    cost: float

    def label(self) -> str:
        return f"{self.name}({self.place})" if self.place else self.name


@dataclasses.dataclass(frozen=True)
class PlannedSkill:
    """One step of a plan: the skill's ``name``, its ``arguments`` (JSON data: the place or
    object, poses in World as [x, y, yaw]), the posture it starts from and the one it leaves."""

    name: str
    arguments: dict
    precondition: str = ""
    result: str = ""

    def label(self) -> str:
        place = self.arguments.get("place")
        return f"{self.name}({place})" if place else self.name

    def to_dict(self) -> dict:
        return {"name": self.name, "arguments": self.arguments,
                "precondition": self.precondition, "result": self.result}


@dataclasses.dataclass(frozen=True)
class Plan:
    """An order's plan: its text and goals, the start and end postures, the skills in order."""

    order: str
    goals: tuple
    start: str
    end: str
    skills: tuple
    world_source: str = ""

    def names(self) -> tuple:
        return tuple(s.label() for s in self.skills)

    def to_dict(self) -> dict:
        return {"order": self.order, "goals": [g.to_dict() for g in self.goals],
                "start_posture": self.start, "end_posture": self.end,
                "skills": [s.to_dict() for s in self.skills], "world": self.world_source}


def _posture_pose(posture: str, world: World) -> Pose2 | None:
    """Where the robot's COM is in a posture (None where the World does not say)."""
    if posture == "seated":
        chair = world.get("chair")
        return None if chair is None else chair.X_WO
    obj = world.get(_POSTURE_PLACE[posture])
    if obj is None:
        return None
    if posture == "door_open":
        return obj.after_use
    return obj.approach


def skill_graph(world: World) -> tuple:
    """The skills the World allows, as edges between postures (module docstring)."""
    edges = []
    chair, door = world.get("chair"), world.get("door")
    if chair is not None:
        edges.append(Skill("stand_up", None, "seated", "standing_by_chair", STAND_UP_COST))
    for place, target in (("chair", "standing_by_chair"), ("door", "standing_by_door")):
        obj = world.get(place)
        if obj is None:
            continue
        for start in ("standing_by_chair", "standing_by_door", "door_open"):
            if _POSTURE_PLACE[start] == place:
                continue
            here = _posture_pose(start, world)
            if start != "door_open" and world.get(_POSTURE_PLACE[start]) is None:
                continue
            if start == "door_open" and door is None:
                continue
            dist = here.distance(obj.approach) if here is not None else 0.0
            edges.append(Skill("walk_to", place, start, target, dist / WALK_SPEED))
    if door is not None:
        edges.append(Skill("open_door", None, "standing_by_door", "door_open", OPEN_DOOR_COST))
    return tuple(edges)


def _search(edges, start: str, targets: frozenset):
    """Dijkstra from `start` to the nearest of `targets`: the edges in order, or None."""
    if start in targets:
        return []
    best = {start: 0.0}
    heap = [(0.0, 0, start, ())]
    tie = 1
    while heap:
        cost, _, posture, path = heapq.heappop(heap)
        if posture in targets:
            return list(path)
        if cost > best.get(posture, math.inf):
            continue
        for e in edges:
            if e.precondition != posture:
                continue
            c = cost + e.cost
            if c < best.get(e.result, math.inf):
                best[e.result] = c
                heapq.heappush(heap, (c, tie, e.result, path + (e,)))
                tie += 1
    return None


def _targets(goal: Goal, world: World, posture: str, text: str) -> frozenset:
    """The postures that satisfy `goal`; OrderError with the reason when none can."""
    what = goal.phrase()
    if goal.action in _NO_SKILL:
        raise OrderError(f"cannot {what}: no skill for it (the robot's skills: stand_up, "
                         f"walk_to(place), open_door)")
    if goal.object is not None:
        obj = world.get(goal.object)
        if obj is None:
            known = ", ".join(world.names()) or "none"
            raise OrderError(f"cannot {what}: no such object in the environment (it has: "
                             f"{known})")
    if goal.action == "stand_up":
        if posture != "seated":
            raise OrderError(f"cannot stand up: already standing ({_describe(posture)}, "
                             f"posture {posture}); stand_up starts seated on the chair")
        if world.get("chair") is None:
            raise OrderError("cannot stand up: no chair in the environment to stand up from")
        return frozenset({"standing_by_chair"})
    if goal.action == "walk_to":
        if goal.object == "chair":
            return frozenset({"standing_by_chair", "seated"} if posture == "seated"
                             else {"standing_by_chair"})
        if goal.object == "door":
            return frozenset({"standing_by_door", "door_open"})
    if goal.action == "open":
        if world.get(goal.object).kind != "door":
            raise OrderError(f"cannot {what}: no skill for it (open_door opens a door)")
        return frozenset({"door_open"})
    raise OrderError(f"cannot {what}: no skill for it")


def _arguments(skill: Skill, world: World) -> dict:
    def pose(posture):
        p = _posture_pose(posture, world)
        return None if p is None else p.as_list()

    if skill.name == "stand_up":
        chair = world.get("chair")
        return {"chair": chair.name, "X_WC": chair.X_WO.as_list(),
                "standing_pose": chair.approach.as_list()}
    if skill.name == "walk_to":
        return {"place": skill.place, "start_pose": pose(skill.precondition),
                "goal_pose": pose(skill.result)}
    door = world.get("door")
    return {"door": door.name, "X_WD": door.X_WO.as_list(),
            "approach_pose": door.approach.as_list(),
            "end_pose": None if door.after_use is None else door.after_use.as_list()}


def plan_goals(goals, world: World, start: str = "seated", *, text: str = "") -> Plan:
    """The plan of `goals` (module docstring) from posture `start`."""
    if start not in POSTURES:
        raise OrderError(f"start posture {start!r}: expected one of {', '.join(POSTURES)}")
    edges = skill_graph(world)
    posture = start
    steps = []
    for goal in goals:
        targets = _targets(goal, world, posture, text)
        path = _search(edges, posture, targets)
        if path is None:
            have = ", ".join(e.label() for e in edges) or "none"
            raise OrderError(f"cannot {goal.phrase()} from posture {posture} "
                             f"({_describe(posture)}): no sequence of skills reaches "
                             f"{' or '.join(sorted(targets))} (the skills this environment "
                             f"allows: {have})")
        for e in path:
            steps.append(PlannedSkill(e.name, _arguments(e, world), e.precondition, e.result))
        if path:
            posture = path[-1].result
    if not steps:
        raise OrderError(f"nothing to do: the robot is already {_describe(posture)} (posture "
                         f"{posture}), which is what {text or 'the order'!r} asks for")
    return Plan(text, tuple(goals), start, posture, tuple(steps), world.source)


def plan_order(order, world: World, start: str = "seated") -> Plan:
    """Parses `order` (text or an `Order`) and plans it from posture `start`; OrderError on one
    line for an order that does not parse or cannot be carried out."""
    if not isinstance(order, Order):
        order = parse_order(order)
    return plan_goals(order.goals, world, start, text=order.text)
