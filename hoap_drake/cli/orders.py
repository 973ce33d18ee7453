"""``hoap-drake plan-order``: an order in plain English -> the plan of skills, as JSON.

    hoap-drake plan-order "TEXT" [--from POSTURE] [--scenario NAME|PATH] [--door-plan FILE]
                          [--out FILE]

Parses the order (`hoap_drake.planning.orders`), plans it on the posture graph
(`hoap_drake.planning.skills`) from ``--from`` (default ``seated``) in a World
(`hoap_drake.scenarios.order_world`) and prints the plan as JSON; an order that does not parse or
cannot be carried out prints one line and exits 2.
"""

from __future__ import annotations

import json
from pathlib import Path

#: The scene of the default world (no --scenario).
DEFAULT_SCENE = "perception"

_EPILOG = f"""\
The world (objects, their poses, where the robot stands to use them):
  without --scenario: the {DEFAULT_SCENE} scenario's scene (sims/{DEFAULT_SCENE}.yaml) with its
  ground truth: the door's and chair's poses from its directives, the obstacles' true boxes;
  with --scenario NAME: that scenario's perceived environment if its task perceives the room
  (the perception task: its camera frames are rendered through the front end, a few seconds;
  a task module offering perceived_environment(scenario)), else its scene's ground truth.
The door's approach pose is the door plan's (--door-plan FILE: a `hoap-drake door learn`
output's plan_innovation.json); without one, the door learning's robot_start (where every learned
plan's approach starts). The pose after the stand-up comes from the seated robot of the scenario
(or of sims/stand_up.yaml). Exit status 2 with one line for an order that does not parse or that
the robot cannot carry out.
"""


def _cmd_plan_order(args) -> int:
    from hoap_drake.io import write_json_atomic
    from hoap_drake.planning.orders import parse_order
    from hoap_drake.planning.skills import plan_order

    order = parse_order(args.text)   # a parse error needs no world: report it first
    world = _world(args)
    plan = plan_order(order, world, args.start)
    out = plan.to_dict()
    out["world"] = world.to_dict()
    if args.out:
        write_json_atomic(Path(args.out), out)
    print(json.dumps(out, indent=1))
    return 0


def _world(args):
    from hoap_drake.learning.door.plan import load_door_plan
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario, validate_scenario
    from hoap_drake.scenarios.order_world import perceived_world, scene_world
    from hoap_drake.scenarios.perception import PerceptionTask

    from hoap_drake.scenarios.tasks import task_module

    door_plan = load_door_plan(Path(args.door_plan)) if args.door_plan else None
    name, path = resolve_scenario(args.scenario or DEFAULT_SCENE)
    scenario = load_scenario(path)
    validate_scenario(scenario, str(path))
    if args.scenario and isinstance(scenario.task, PerceptionTask):
        return perceived_world(scenario, name, door_plan=door_plan)
    # A task that perceives the room itself offers `perceived_environment(scenario)`.
    perceive = getattr(task_module(scenario.task), "perceived_environment", None)
    if args.scenario and perceive is not None:
        return scene_world(scenario, environment=perceive(scenario), door_plan=door_plan,
                           name=name)
    return scene_world(scenario, door_plan=door_plan, name=name)


def add_subcommands(subparsers) -> None:
    """Adds ``plan-order`` to the `hoap-drake` parser's subcommands."""
    import argparse

    from hoap_drake.planning.skills import POSTURES

    p = subparsers.add_parser("plan-order", help="plan the skills of an order in plain English "
                              "(JSON)", epilog=_EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("text", help='the order, e.g. "stand up, walk to the door and open it"')
    p.add_argument("--from", dest="start", default="seated", choices=POSTURES,
                   help="the robot's posture at the start (default: seated)")
    p.add_argument("--scenario", help="the scenario whose world to plan in (default: the "
                   f"{DEFAULT_SCENE} scene's ground truth; see below)")
    p.add_argument("--door-plan", help="a DoorPlan file for the door's approach pose")
    p.add_argument("--out", help="also write the JSON here")
    p.set_defaults(func=_cmd_plan_order)
