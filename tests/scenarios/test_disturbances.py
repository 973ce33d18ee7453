"""Pushes (hoap_drake/scenarios/disturbances.py): validation of a scenario's list, the impulse
delivered to a free-floating HOAP-3 (momentum change = impulse, no contact, no gravity), the
multiplexer beside a force already applied, and the arrow in Meshcat."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource
from pydrake.common.value import AbstractValue

from hoap_drake.errors import ConfigError
from hoap_drake.robot.hoap3 import AddHoap3
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios, validate_scenario
from hoap_drake.scenarios.disturbances import AddDisturbances, Disturbance, push
from hoap_drake.scenarios.station import make_meshcat


@pytest.fixture
def standing():
    return load_scenario(shipped_scenarios()["standing"])


@pytest.mark.parametrize("disturbance, field", [
    (Disturbance(time=1.0, body="NO_SUCH_LINK", impulse=[0, 1, 0]), r"disturbances\[0\]\.body"),
    (Disturbance(time=1.0, force=[0, float("nan"), 0]), r"disturbances\[0\]\.force\[1\]"),
    (Disturbance(time=1.0, impulse=[0, float("inf"), 0]), r"disturbances\[0\]\.impulse\[1\]"),
    (Disturbance(time=99.0, impulse=[0, 1, 0]), r"disturbances\[0\]\.time"),
    (Disturbance(time=-0.1, impulse=[0, 1, 0]), r"disturbances\[0\]\.time"),
    (Disturbance(time=1.0, impulse=[0, 1, 0], duration=0.0), r"disturbances\[0\]\.duration"),
    (Disturbance(time=1.0, force=[1, 0, 0], impulse=[0, 1, 0]), r"disturbances\[0\]: give exactly one"),
    (Disturbance(time=1.0, impulse=[0, 1]), r"disturbances\[0\]\.impulse must have 3"),
    (Disturbance(time=1.0, impulse=[0, 1, 0], model="door"), r"disturbances\[0\]\.model"),
])
def test_bad_disturbance_is_a_one_line_config_error_naming_the_field(standing, disturbance, field):
    standing.disturbances = [disturbance]
    with pytest.raises(ConfigError, match=field) as info:
        validate_scenario(standing, "standing.yaml")
    assert "\n" not in str(info.value)


def test_a_good_disturbance_validates(standing):
    standing.disturbances = [push(1.0, [0.0, 2.0, 0.0]),
                             Disturbance(time=2.0, body="RLEG_LINK6", force=[0, 0, -5.0])]
    validate_scenario(standing, "standing.yaml")


def _floating(disturbances, other_force=None, meshcat=None):
    """HOAP-3 alone, no gravity, no floor, zero torques, PD holding nothing (no desired state
    reaches it: zero gains would not matter, the joints are free); returns the root context
    after 0.4 s and the plant."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001,
                                                      discrete_contact_approximation="sap"),
                                 builder)
    model = AddHoap3(plant)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    n = plant.num_actuated_dofs(model)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(n)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    q0 = np.zeros(2 * n)
    hold = builder.AddSystem(ConstantVectorSource(q0))
    builder.Connect(hold.get_output_port(), plant.get_desired_state_input_port(model))
    if other_force is not None:
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([other_force])))
        builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    AddDisturbances(builder, plant, disturbances, "hoap3", meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.4)
    return simulator.get_context(), plant, model


def _momentum(plant, model, root):
    context = plant.GetMyContextFromRoot(root)
    mass = plant.CalcTotalMass(context, [model])
    return mass * plant.CalcCenterOfMassTranslationalVelocityInWorld(context, [model])


def test_the_push_delivers_its_impulse():
    impulse = np.array([0.3, -1.2, 0.5])
    root, plant, model = _floating([push(0.1, impulse, duration=0.1)])
    assert np.allclose(_momentum(plant, model, root), impulse, rtol=1e-3, atol=1e-4)


def test_a_force_and_an_impulse_on_another_body_add_up():
    # 2 N along x for the whole run on the pelvis (already feeding the plant's input: the
    # pushes go in through a multiplexer), plus 0.5 N s along y on the right foot.
    root_plant = _floating([])  # no disturbances: nothing added
    other = ExternallyAppliedSpatialForce()
    _, plant0, model0 = root_plant
    other.body_index = plant0.GetBodyByName("WAIST_LINK", model0).index()
    other.F_Bq_W = SpatialForce(np.zeros(3), [2.0, 0.0, 0.0])
    root, plant, model = _floating([Disturbance(time=0.2, body="RLEG_LINK6", force=[0, 5.0, 0],
                                                duration=0.1)], other_force=other)
    assert np.allclose(_momentum(plant, model, root), [2.0 * 0.4, 0.5, 0.0], rtol=5e-3,
                       atol=2e-3)


def test_the_push_is_drawn_in_meshcat():
    meshcat = make_meshcat()
    _floating([push(0.1, [0.0, 1.0, 0.0])], meshcat=meshcat)
    assert meshcat.HasPath("/disturbances/0/shaft")
