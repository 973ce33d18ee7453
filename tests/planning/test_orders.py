"""The decision module (thesis 6.5, fig. 6.9; 7.3): orders parsed by the grammar into goals,
planned as a search on the posture graph in a World whose places come from the scene and the
door plan.

Independent references: the places against Drake's RigidTransform composition of the scene's
welds (from the YAML's numbers), the plans against the postures' preconditions and results.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw

from hoap_drake.errors import ConfigError, OrderError
from hoap_drake.learning.door.plan import BEHAVIOURS, BehaviourPlan, DoorPlan
from hoap_drake.planning.orders import ACTIONS, parse_order, vocabulary
from hoap_drake.planning.skills import POSTURES, plan_order, skill_graph
from hoap_drake.planning.world import Pose2, World, make_world
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario

FULL = (("stand_up", None), ("walk_to", "door"), ("open", "door"))


# ----------------------------------------------------------------------------- parsing
@pytest.mark.parametrize("text", [
    "stand up, walk to the door and open it",
    "Stand up, walk to the door and open it.",
    "please stand up, then go to the door and then open it",
    "get up and head to the door, then open the door",
    "could you rise, move to door and open it?",
    "first get up; after that walk towards the door, finally open it, please",
    "Stand up. Walk to the door. Open it!",
    "I want you to get to your feet, go over to the door and open it, thank you",
])
def test_variants_of_the_whole_task_give_the_same_goals(text):
    assert parse_order(text).keys() == FULL


@pytest.mark.parametrize("texts, keys", [
    (["open the door", "could you open the door?", "please open door", "open the door, please",
      "would you please open up the door"], (("open", "door"),)),
    (["walk to the door", "go to the door", "move to door", "head for the door",
      "approach the door", "walk toward the door."], (("walk_to", "door"),)),
    (["stand up", "get up", "rise", "please stand", "could you stand up?"],
     (("stand_up", None),)),
    (["please get up and go to the door", "get up, then walk to the door",
      "rise and head to the door"], (("stand_up", None), ("walk_to", "door"))),
    (["go to the door, then open it", "walk to the door and open it",
      "approach the door; open it"], (("walk_to", "door"), ("open", "door"))),
    (["sit down", "sit", "take a seat"], (("sit_down", None),)),
    (["open the window", "could you open the window?"], (("open", "window"),)),
    (["go back to the chair"], (("walk_to", "chair"),)),
])
def test_synonyms_and_courtesy_parse_to_the_same_goals(texts, keys):
    for text in texts:
        assert parse_order(text).keys() == keys, text


def test_goals_keep_their_words_and_it_names_the_last_object():
    order = parse_order("walk to the window, then open it")
    assert [g.words for g in order.goals] == ["walk to the window", "open it"]
    assert order.keys() == (("walk_to", "window"), ("open", "window"))
    assert json.loads(json.dumps(order.to_dict()))["goals"][1]["object"] == "window"


def test_an_unknown_word_is_named_with_its_position_and_a_suggestion():
    with pytest.raises(OrderError) as e:
        parse_order("stand up and opne the door")
    msg = str(e.value)
    assert "unknown word 'opne' (word 4, column 14)" in msg
    assert "did you mean 'open'?" in msg
    assert "I understand" in msg and "\n" not in msg
    with pytest.raises(OrderError, match=r"unknown word 'dor' \(word 3, column 7\); did you "
                                         r"mean 'door'"):
        parse_order("go to dor")
    with pytest.raises(OrderError, match=r"unknown character '@' \(word 3"):
        parse_order("stand up @")
    assert issubclass(OrderError, ConfigError)


@pytest.mark.parametrize("text, match", [
    ("", "empty order"),
    ("   ", "empty order"),
    ("door the open", r"did not expect 'door' \(word 1, column 1\); expected a verb"),
    ("walk to", "ends too early; expected an object"),
    ("walk to the door the", r"did not expect 'the' \(word 5, column 18\); expected a "
                             "connective"),
    ("open it", "'it' .* names no object"),
])
def test_orders_that_do_not_parse_say_why(text, match):
    with pytest.raises(OrderError, match=match):
        parse_order(text)


_WORDS = sorted(vocabulary()) + [",", ".", "?", "and", "then", "it", "the", "door", "xyzzy",
                                 "opne", "@", "'"]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(_WORDS), min_size=0, max_size=12))
def test_random_word_sequences_raise_only_order_errors(words):
    text = " ".join(words)
    try:
        order = parse_order(text)
    except OrderError as e:
        assert "\n" not in str(e)
        return
    assert order.goals and all(g.action in ACTIONS for g in order.goals)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_random_text_raises_only_order_errors(text):
    try:
        parse_order(text)
    except OrderError:
        pass


# ----------------------------------------------------------------------------- the world
def _X(x, y, yaw_deg):
    return RigidTransform(RollPitchYaw(0, 0, math.radians(yaw_deg)), [x, y, 0.0])


def _pose(X):
    return np.r_[X.translation()[:2], RollPitchYaw(X.rotation()).yaw_angle()]


def test_pose2_composition_matches_drake():
    a, b = Pose2(0.3, -1.2, 2.5), Pose2(-0.4, 0.7, -1.9)
    Xa, Xb = _X(a.x, a.y, math.degrees(a.yaw)), _X(b.x, b.y, math.degrees(b.yaw))
    np.testing.assert_allclose(a.compose(b).as_list(), _pose(Xa @ Xb), atol=1e-12)
    np.testing.assert_allclose(a.inverse().as_list(), _pose(Xa.inverse()), atol=1e-12)


def _plan(approach_D, pull_end_D):
    """A DoorPlan whose approach starts at approach_D and whose pull-back ends at pull_end_D."""
    hand0 = np.array([0.6, 0.5, 0.3])
    knob = np.array([0.4, 0.05, 0.48])
    a = np.r_[approach_D, hand0]
    g0 = np.r_[0.45, 0.4, -math.pi / 2, hand0]
    g1 = np.r_[g0[:3], knob]
    p1 = np.r_[pull_end_D, knob + [0.0, 0.1, 0.0]]
    r1 = np.r_[pull_end_D, hand0]
    segs = [(a, g0), (g0, g1), (g1, p1), (p1, r1)]
    return DoorPlan(tuple(BehaviourPlan(n, [0.0, 1.0], np.vstack(s))
                          for n, s in zip(BEHAVIOURS, segs)))


@pytest.fixture(scope="module")
def perception_scene():
    return load_scenario(SIMS_DIR / "perception.yaml")


@pytest.fixture(scope="module")
def scene(perception_scene):
    from hoap_drake.scenarios.order_world import scene_world

    return scene_world(perception_scene, name="perception")


def test_places_come_from_the_scene_and_the_door_learning(scene):
    """sims/perception.yaml welds the door's frame at (1.5, 0.205) turned 90 deg and the chair
    at (-0.7, -0.75); the door learning starts the approach at robot_start in D; the stand-up
    scene (sims/stand_up.yaml) seats the robot's soles at the origin with the chair at -0.015."""
    from hoap_drake.scenarios.config import load_scenario as load

    learning_start = load(SIMS_DIR / "door.yaml").task.learning.robot_start
    door, chair = scene.get("door"), scene.get("chair")
    X_WD = _X(1.5, 0.205, 90.0)
    X_DA = _X(learning_start[0], learning_start[1], math.degrees(learning_start[2]))
    np.testing.assert_allclose(door.X_WO.as_list(), _pose(X_WD), atol=1e-9)
    np.testing.assert_allclose(door.approach.as_list(), _pose(X_WD @ X_DA), atol=1e-9)
    assert door.after_use is None
    X_WC = _X(-0.7, -0.75, 0.0)
    X_CR = _X(-0.015, 0.0, 0.0).inverse() @ _X(0.0, 0.0, 0.0)
    np.testing.assert_allclose(chair.approach.as_list(), _pose(X_WC @ X_CR), atol=1e-9)
    # The robot faces the door from inside the room: the door is 0.6 m ahead along its heading.
    heading = np.array([math.cos(door.approach.yaw), math.sin(door.approach.yaw)])
    to_wall = (np.array([1.5, door.approach.y]) - [door.approach.x, door.approach.y]) @ heading
    assert to_wall == pytest.approx(learning_start[1], abs=1e-9)
    ids = {o.id for o in scene.environment.obstacles}
    assert ids == {"box_large", "box_medium", "box_small", "box_flat", "bucket"}


def test_the_door_plan_gives_the_approach_and_the_end_of_the_pull_back(perception_scene):
    from hoap_drake.scenarios.order_world import scene_world

    approach, end = np.array([0.45, 0.7, -1.4]), np.array([0.3, 0.9, -2.0])
    world = scene_world(perception_scene, door_plan=_plan(approach, end))
    X_WD = _X(1.5, 0.205, 90.0)
    door = world.get("door")
    np.testing.assert_allclose(door.approach.as_list(),
                               _pose(X_WD @ _X(*approach[:2], math.degrees(approach[2]))),
                               atol=1e-9)
    np.testing.assert_allclose(door.after_use.as_list(),
                               _pose(X_WD @ _X(*end[:2], math.degrees(end[2]))), atol=1e-9)
    plan = plan_order("walk to the chair", world, "door_open")
    assert plan.skills[0].arguments["start_pose"] == pytest.approx(door.after_use.as_list())


# ----------------------------------------------------------------------------- planning
def test_each_kind_of_order_is_planned_from_seated(scene):
    cases = {
        "stand up, walk to the door and open it": ("stand_up", "walk_to(door)", "open_door"),
        "open the door": ("stand_up", "walk_to(door)", "open_door"),
        "walk to the door": ("stand_up", "walk_to(door)"),
        "stand up": ("stand_up",),
    }
    for text, names in cases.items():
        plan = plan_order(text, scene)
        assert plan.names() == names, text
        # Each skill starts where the previous one ended, from seated.
        posture = "seated"
        for s in plan.skills:
            assert s.precondition == posture
            posture = s.result
        assert plan.end == posture
    plan = plan_order("stand up, walk to the door and open it", scene)
    door, chair = scene.get("door"), scene.get("chair")
    stand, walk, open_ = plan.skills
    assert stand.arguments["standing_pose"] == chair.approach.as_list()
    assert walk.arguments["start_pose"] == chair.approach.as_list()
    assert walk.arguments["goal_pose"] == door.approach.as_list()
    assert open_.arguments["X_WD"] == door.X_WO.as_list()
    assert json.loads(json.dumps(plan.to_dict()))["skills"][1]["name"] == "walk_to"


def test_variants_give_the_same_plan(scene):
    a = plan_order("please get up and go to the door", scene)
    b = plan_order("stand up, walk to the door", scene)
    assert a.skills == b.skills


def test_later_postures_start_later_in_the_graph(scene):
    assert plan_order("open the door", scene, "standing_by_chair").names() == (
        "walk_to(door)", "open_door")
    assert plan_order("open the door", scene, "standing_by_door").names() == ("open_door",)
    assert plan_order("go back to the chair", scene, "door_open").names() == ("walk_to(chair)",)


@pytest.mark.parametrize("text, start, match", [
    ("sit down", "seated", "^cannot sit down: no skill for it"),
    ("close the door", "seated", "^cannot close the door: no skill for it"),
    ("open the window", "seated",
     r"^cannot open the window: no such object in the environment \(it has: door, chair\)"),
    ("walk to the window", "seated", "^cannot walk to the window: no such object in the "
                                     "environment"),
    ("open the chair", "seated", "^cannot open the chair: no skill for it"),
    ("stand up", "standing_by_door", r"^cannot stand up: already standing \(standing by the "
                                     r"door, posture standing_by_door\)"),
    ("stand up, walk to the door and open it", "standing_by_chair",
     "^cannot stand up: already standing"),
    ("walk to the door", "standing_by_door", "^nothing to do: the robot is already standing "
                                             "by the door"),
    ("open the door", "door_open", "^nothing to do"),
])
def test_refusals_say_why(scene, text, start, match):
    with pytest.raises(OrderError, match=match):
        plan_order(text, scene, start)


def test_a_goal_the_graph_cannot_reach_is_refused():
    door_only = make_world(None, door_X_WD=[1.5, 0.2, math.pi / 2],
                           door_approach_D=[0.5, 0.6, -math.pi / 2])
    assert {e.name for e in skill_graph(door_only)} == {"open_door"}
    with pytest.raises(OrderError, match=r"^cannot open the door from posture seated \(seated "
                                         r"on the chair\): no sequence of skills reaches "
                                         "door_open"):
        plan_order("open the door", door_only, "seated")
    with pytest.raises(OrderError, match="cannot stand up: no chair in the environment"):
        plan_order("stand up", door_only, "seated")
    with pytest.raises(OrderError, match="start posture 'lying'"):
        plan_order("stand up", door_only, "lying")
    assert set(POSTURES) == {"seated", "standing_by_chair", "standing_by_door", "door_open"}


def test_the_search_takes_the_cheapest_way():
    """Dijkstra on nominal durations: with the door a long walk away, "walk to the chair" from
    the open door is one walk, not a detour."""
    w = make_world(None, door_X_WD=[3.0, 0.0, math.pi / 2], door_approach_D=[0.5, 0.6, 0.0],
                   chair_X_WC=[0.0, 0.0, 0.0], chair_standing_C=[0.05, 0.0, 0.0])
    edges = {e.label() + ":" + e.precondition: e.cost for e in skill_graph(w)}
    walk = edges["walk_to(door):standing_by_chair"]
    assert walk == pytest.approx(Pose2(0.05, 0, 0).distance(w.get("door").approach) / 0.05)
    assert plan_order("walk to the chair", w, "door_open").names() == ("walk_to(chair)",)
    assert isinstance(w, World)


def test_a_perceived_environment_gives_the_same_places(shipped, scene):
    """The places come from the scene and the door plan, the obstacles from what the camera
    saw: one rendered frame of the shipped room (the `shipped` fixture)."""
    from hoap_drake.scenarios.order_world import perceived_world, scene_world

    scenario, perceived, _ = shipped
    world = scene_world(scenario, environment=perceived, name="perception")
    assert world.environment is perceived and "perceived environment" in world.source
    for name in ("door", "chair"):
        assert world.get(name) == scene.get(name)
    assert plan_order("open the door", world).skills == plan_order("open the door", scene).skills
    with pytest.raises(ConfigError, match="has no perceived environment"):
        perceived_world(load_scenario(SIMS_DIR / "door.yaml"), "door")
