"""The Plant classes and ``simulate(plant, reference, controller)``: one class per kind, the 0.1 form as a shim."""

import warnings

import numpy as np
import pytest

from t3kr_pin import ArgumentError, PlantParams, SimulationError, T3KRParams, load_robot
from t3kr_pin.control import make_controller
from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.sim import ChainPlant, Plant, T3KRPlant, simulate, zoh_consistent


@Dynamics.register
class _Three:
    """A dynamics model of three joints (not the T3KR's four): a virtual subclass, enough for the check."""

    n = 3


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot("delta")


@pytest.fixture(scope="module")
def ref():
    return plan_scenario(load_scenario("scenario1"))[1].head(0.1)


def test_plant_of_builds_the_plant_of_each_kind(delta):
    pp = PlantParams(coulomb_friction=0.3)
    t3 = Plant.of(load_robot("t3kr"), pp)
    assert isinstance(t3, T3KRPlant) and t3.compiled is not None and (t3.dof, t3.pose_width) == (4, 4)
    assert t3.limit == pytest.approx(T3KRParams().gear_ratio * T3KRParams().motor_torque_limit) and t3.perturbations is pp
    py = Plant.of(T3KRParams(), pp, backend="pinocchio")
    assert isinstance(py, T3KRPlant) and py.compiled is None  # Pinocchio's dynamics run in the Python loop
    ch = Plant.of(delta, pp)
    assert isinstance(ch, ChainPlant) and (ch.dof, ch.pose_width, ch.tool) == (3, 3, True)
    assert ch.limit == delta.limits.joint_torque and ch.friction.coulomb == 0.3
    assert isinstance(Plant.of(delta.dynamics()), ChainPlant)


def test_the_old_form_runs_the_same_run_and_says_what_to_write(ref):
    ctrl = make_controller("pd", dof=4)
    new = simulate(Plant.of(T3KRParams(), PlantParams()), ref, ctrl, seed=3)
    with pytest.warns(DeprecationWarning, match=r"write simulate\(Plant.of\(robot or model, perturbations\), reference, controller"):
        old = simulate(ref, ctrl, plant=PlantParams(), seed=3)
    np.testing.assert_array_equal(old.q, new.q)
    np.testing.assert_array_equal(old.tau_cmd, new.tau_cmd)


def test_bad_plants_and_arguments_are_named(delta, ref):
    ctrl = make_controller("pd", dof=4)
    with pytest.raises(ArgumentError, match=r"Plant.of: robot = 'x' \(str\); expected a t3kr_pin Robot"):
        Plant.of("x")
    with pytest.raises(ArgumentError, match=r"Plant.of: perturbations = 3; expected a PlantParams or None"):
        Plant.of(delta, 3)
    with pytest.raises(ArgumentError, match=r"Plant.of\(delta\): model 'codourey'; a loaded chain has 'exact'"):
        Plant.of(delta, model="codourey")
    with pytest.raises(ArgumentError, match=r"T3KRPlant: model .* has 3 joints; the T3KR has 4"):
        T3KRPlant(T3KRParams(), PlantParams(), _Three())
    with pytest.raises(ArgumentError, match=r"unexpected \['plant'\]; the plant holds the robot"):
        simulate(Plant.of(T3KRParams()), ref, ctrl, plant=PlantParams())
    with pytest.raises(ArgumentError, match=r"reference.q has 4 columns; the plant chain .* has 3 actuated joints"):
        simulate(Plant.of(delta), ref, ctrl)
    with pytest.raises(SimulationError, match=r"zoh_consistent: written for the T3KR plant"):
        zoh_consistent(ref, Plant.of(delta))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        with pytest.raises(ArgumentError, match=r"params \(T3KRParams\) given with a chain's model"):
            simulate(ref, ctrl, params=T3KRParams(), model=delta.dynamics())

