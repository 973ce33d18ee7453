"""The floor's contact cost: HOAP-3 standing under in-plant PD on the plane floor (a HalfSpace on
the welded floor body, the model before docs/architecture.md#the-floor) and on today's box floor
(models/floor.sdf), built alternately three times each; prints each one's realtime factor
(median), their ratio, the pelvis height after the run, and the contact query's cost alone.

    .venv/bin/python scripts/floor_contact_cost.py [SECONDS]     # default 2 s simulated
"""
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import HydroelasticContactRepresentation
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import hoap_drake.robot.hoap3 as h
from hoap_drake.robot.hoap3 import BASE_BODY, RegisterHoap3Package, posture, standing_base_pose
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios

REPO = Path(__file__).resolve().parents[1]
box = (REPO / "models/floor.sdf").read_text()
plane = box.replace('<pose>0 0 -0.5 0 0 0</pose>\n        <geometry><box><size>20 20 1</size></box></geometry>',
                    '<geometry><plane><normal>0 0 1</normal><size>4 4</size></plane></geometry>')
assert plane != box
sc = load_scenario(shipped_scenarios()["standing"])

def build(floor_text):
    b = DiagramBuilder()
    plant, sg = AddMultibodyPlant(sc.plant_config, b)
    p = Parser(plant); RegisterHoap3Package(p)
    (robot,) = p.AddModels(url="package://hoap_drake/hoap3.urdf")
    (fl,) = p.AddModelsFromString(floor_text, "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("floor", fl))
    plant.Finalize()
    d = b.Build()
    sim = Simulator(d)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    q = posture("standing")
    for j in h.actuated_joints(plant, robot):
        j.set_angle(ctx, q[j.name()])
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName(BASE_BODY, robot), standing_base_pose(plant, plant.CreateDefaultContext(), robot, q))
    x_des = np.concatenate([[q[j.name()] for j in h.actuated_joints(plant, robot)], np.zeros(plant.num_actuated_dofs(robot))])
    plant.get_desired_state_input_port(robot).FixValue(ctx, x_des)
    plant.get_actuation_input_port(robot).FixValue(ctx, np.zeros(plant.num_actuated_dofs(robot)))
    return sim, plant, ctx, robot

T = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
res = {"plane": [], "box": []}
z = {}
for r in range(3):
    for name, text in (("plane", plane), ("box", box)):
        sim, plant, ctx, robot = build(text)
        sim.Initialize()
        t0 = time.perf_counter(); sim.AdvanceTo(T); w = time.perf_counter() - t0
        res[name].append(T / w)
        z[name] = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(BASE_BODY, robot)).translation()[2]
for name in res:
    print(f"{name}: median {statistics.median(res[name]):.2f}x real time over {res[name]}; pelvis z after {T} s {z[name]:.6f} m")
print(f"box / plane: {statistics.median(res['box']) / statistics.median(res['plane']):.2f}")

# Where the time goes: the contact query alone, at the standing state.
for name, text in (("plane", plane), ("box", box)):
    sim, plant, ctx, robot = build(text)
    d = sim.get_system(); root = sim.get_mutable_context()
    sg = [s for s in d.GetSystems() if s.get_name() == "scene_graph"][0]
    qo = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(root))
    t0 = time.perf_counter()
    for _ in range(200):
        surfaces, pairs = qo.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
    dt = (time.perf_counter() - t0) / 200
    faces = sum(s.num_faces() for s in surfaces)
    print(f"{name}: contact query {dt*1e6:.0f} us, {len(surfaces)} surfaces, {faces} faces, {len(pairs)} point pairs")
