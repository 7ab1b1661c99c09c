"""A model given to the controller must be a model of its robot with inertial values a body can have:
anything else is refused at load with a message naming the body (issue: a negative link mass gave
status OK with the robust bound violated; a NaN mass made every tick fall back; another robot's
model raised pinocchio's ValueError at the first step)."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import lexstack
from lexstack.compiler.robots import ControllerModelError, load_robot

from conftest import SPECS

ROBUST = str(SPECS / "talos_robust.stack.yaml")
SCENARIO = str(SPECS / "scenarios" / "balance-test2.yaml")


@pytest.fixture(scope="module")
def talos():
    return load_robot(model="talos", floating=True)


def _with(model: pin.Model, joint: str, mass=None, lever=None, rotational=None) -> pin.Model:
    out = model.copy()
    j = out.getJointId(joint)
    old = out.inertias[j]
    new = pin.Inertia(old.mass if mass is None else mass,
                      np.asarray(old.lever) if lever is None else np.asarray(lever, dtype=float),
                      np.asarray(old.inertia))
    if rotational is not None:
        new.inertia = np.asarray(rotational, dtype=float)     # set afterwards: the constructor checks it itself
    out.inertias[j] = new
    return out


@pytest.mark.parametrize("change, message", [
    (dict(mass=-2.0), "has mass -2 kg"),
    (dict(mass=math.nan), "has mass nan kg"),
    (dict(mass=0.0), "has mass 0 kg"),
    (dict(lever=[0.0, math.inf, 0.0]), "centre of mass"),
    (dict(rotational=np.diag([0.01, 0.01, -0.001])), "positive semi-definite"),
    (dict(rotational=[[0.01, 0.02, 0.0], [0.02, 0.01, 0.0], [0.0, 0.0, 0.01]]), "positive semi-definite"),
])
def test_a_model_with_impossible_inertial_values_is_refused_at_load_naming_the_body(talos, change, message):
    bad = _with(talos.model, "arm_left_4_joint", **change)
    with pytest.raises(ControllerModelError, match=message) as err:
        lexstack.load(ROBUST, SCENARIO, model=bad)
    assert "arm_left_4_joint" in str(err.value) and isinstance(err.value, lexstack.LexstackError)


def test_the_robots_own_inertias_and_a_perturbed_model_within_them_are_accepted(talos):
    from lexstack.compiler.inputs import perturbed_model
    rng = np.random.default_rng(0)
    nb = talos.model.njoints - 1
    model = perturbed_model(talos, rng.uniform(-0.49, 0.49, nb), rng.uniform(-0.04, 0.04, (nb, 3)))
    controller = lexstack.load(ROBUST, SCENARIO, model=model)
    assert controller.model is model


def test_another_robots_model_is_refused_at_load(talos):
    ur5 = load_robot(model="ur5")
    with pytest.raises(ControllerModelError, match="not a model of robot 'talos'.*joint 1 is 'shoulder_pan_joint'"):
        lexstack.load(ROBUST, SCENARIO, model=ur5.model)
    fixed = load_robot(model="talos", floating=False)       # the same links on a fixed base: other sizes
    with pytest.raises(ControllerModelError, match="nq 32, nv 32 where the robot has .* nq 39, nv 38"):
        lexstack.load(ROBUST, SCENARIO, model=fixed.model)


def test_set_model_refuses_the_same(talos):
    controller = lexstack.load(ROBUST, SCENARIO)
    with pytest.raises(ControllerModelError, match="has mass -1 kg"):
        controller.tick_inputs.set_model(_with(talos.model, "leg_right_2_joint", mass=-1.0))
