"""Identification of a loaded chain (the project's spatial Delta) and its model file.

References: the true chain the scenario simulates (its standard parameters through the regressor, its compiled
dynamics), the nominal model the controllers start from, and Pinocchio's own inertia conversions.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from t3kr_pin import ModelFileError, ScenarioError
from t3kr_pin.chain.identified import IdentifiedChainModel, load_identified_chain_model
from t3kr_pin.chain.regressor import INERTIAL_NAMES, body_names
from t3kr_pin.experiments import load_scenario, run
from t3kr_pin.experiments.identify_chain import ESSENTIAL_STD_PCT, chain_report_markdown, identify_chain
from t3kr_pin.experiments.run import controller_dynamics
from t3kr_pin.identification import pseudo_inertia


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Delta's idle spins
        return load_scenario("delta")


@pytest.fixture(scope="module")
def result(delta):
    return identify_chain(delta, seed=3)


def _true_model(delta, result) -> IdentifiedChainModel:
    """The true chain's standard parameters written as a model file would hold them."""
    robot = delta.load_robot()
    v, nb = result.true_standard, len(result.bodies)
    bodies = {n: tuple(v[10 * j : 10 * j + 10]) for j, n in enumerate(result.bodies)}
    motors = {m: tuple(v[10 * nb + 3 * i : 10 * nb + 3 * i + 3]) for i, m in enumerate(robot.actuated)}
    return IdentifiedChainModel({"name": "delta"}, bodies, motors)


def test_a_model_of_the_true_parameters_is_the_true_chain(delta, result):
    """The file's conversion (dynamic parameters -> mass, centre of mass, inertia; rotor -> armature) is exact."""
    robot = delta.load_robot()
    true = _true_model(delta, result).dynamics(robot)
    for q in (robot.home, robot.home + np.array([0.05, -0.04, 0.03])):
        qd = np.array([0.4, -0.3, 0.2])
        M, h = true.mass_and_bias(q, qd)
        M0, h0 = robot.dynamics().mass_and_bias(q, qd)
        # the parallel-axis round trip (inertia about the joint origin, back about the centre of mass) and the
        # closure from another warm start: ~1e-12 of the terms
        np.testing.assert_allclose(M, M0, rtol=0, atol=1e-10 * np.abs(M0).max())
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-10 * np.abs(h0).max())


def test_the_identified_delta_predicts_the_cycle_as_well_as_the_truth(delta, result):
    """On the cross-validation cycle the identified model's torque error is within a tenth of a point of the true
    model's (whose error is the filtering's and the noise's), far below the nominal model's 25 % inertia error."""
    v = result.validation
    assert v["identified"][1] <= v["true"][1] + 0.1
    assert v["nominal (model error)"][1] > 10 * v["true"][1]
    med, worst = result.mass_matrix_error["identified"]
    assert worst < 0.02 and result.mass_matrix_error["nominal (model error)"][0] == pytest.approx(0.25, rel=1e-9)
    # physically consistent: every body's pseudo-inertia is positive semi-definite, rotors and friction >= 0
    pi = result.consistent.values
    for b in range(len(result.bodies)):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * b : 10 * b + 10]))[0] >= -1e-9
    assert np.all(pi[10 * len(result.bodies) :] >= -1e-9)
    assert np.all(result.estimate.rel_std_pct <= ESSENTIAL_STD_PCT) and len(result.base_names) >= 10
    assert "| identified |" in chain_report_markdown(result)


def test_the_model_file_round_trips_and_drives_the_controllers(delta, result, tmp_path):
    robot = delta.load_robot()
    path = tmp_path / "model.toml"
    path.write_text(result.model().to_toml())
    model = load_identified_chain_model(path)
    assert set(model.bodies) == set(body_names(robot.chain.model)) and len(next(iter(model.bodies.values()))) == len(INERTIAL_NAMES)
    q = robot.home + 0.03
    np.testing.assert_array_equal(model.dynamics(robot).mass_matrix(q), result.model().dynamics(robot).mass_matrix(q))
    (tmp_path / "s.toml").write_text('robot = "delta"\n[controllers]\nmodel = "identified:model.toml"\n[motion]\n'
                                     "picks = [[0.10, 0.04, -0.649], [0.00, 0.06, -0.649]]\n"
                                     "releases = [[0.08, 0.07, -0.589], [0.08, 0.07, -0.589]]\n"
                                     "masses = [0.05, 0.10]\ntarget = [0.60, 0.00, -0.80]\n")
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.controller_model == f"identified:{path.resolve()}"
    dyn = controller_dynamics(sc)
    np.testing.assert_array_equal(dyn.mass_matrix(q), model.dynamics(robot).mass_matrix(q))
    rec = run(sc, "ct")
    assert not rec.failed and len(rec.throws) == 2
    again = delta.with_controller_model(f"identified:{path}")
    assert again.controller_model == sc.controller_model


def test_bad_chain_model_files_give_one_line(delta, result, tmp_path):
    robot = delta.load_robot()
    text = result.model().to_toml()
    cases = [
        (text.replace("t3kr-chain-model/1", "t3kr-chain-model/9"), r"format = 't3kr-chain-model/9'; expected 't3kr-chain-model/1'"),
        (text.replace('"motor_0" = [', '"motor_0" = [1.0, '), r"motors.motor_0 = \[.*\]; expected 3 finite numbers"),
        (text + '\n[extra]\na = 1\n', r"unknown keys \['extra'\]"),
        (text.replace('"motor_1" = [', '"motor_1" = [-1.0, 0.0, 0.0]\n"unused" = ['), r"motors.motor_1 = \[-1.0, 0.0, 0.0\]; expected rotor inertia and friction >= 0"),
    ]
    for k, (body, message) in enumerate(cases):
        path = tmp_path / f"m{k}.toml"
        path.write_text(body)
        with pytest.raises(ModelFileError, match=message) as err:
            load_identified_chain_model(path)
        assert str(err.value).startswith(f"identified model '{path}'") and "\n" not in str(err.value)
    other = IdentifiedChainModel({"name": "five_bar"}, {"link": (1.0,) * 10}, {"m": (0.0, 0.0, 0.0)})
    with pytest.raises(ModelFileError, match=r"identified model of 'five_bar' .* does not fit robot 'delta'"):
        other.dynamics(robot)
    with pytest.raises(ScenarioError, match=r"controller model 'codourey'; expected exact or identified:PATH"):
        delta.with_controller_model("codourey")
