"""Air drag on the thrown objects: the release velocity solved against a known drag, the landing flown with it.

References: the drag-free closed form (drag 0), the flight integrated apart (``fly``), central differences of the
flight's end point, and the same run in vacuum (a known, planned drag costs no accuracy).
"""

import warnings

import numpy as np
import pytest

from t3kr_pin import ScenarioError, ScenarioWarning, TrajectoryError
from t3kr_pin.experiments import load_scenario, plan_scenario, run
from t3kr_pin.experiments.perturbations import Perturbations, draw_case
from t3kr_pin.trajectories import fly, release_velocity
from t3kr_pin.trajectories.ballistic import AIR_DENSITY, _flight_end, drag_per_mass

P, F, T, G = np.array([0.1, 0.05, -0.6]), np.array([0.9, 0.1, -0.8]), 0.3, 9.81


def test_drag_per_mass_is_rho_cd_a_over_2m():
    assert drag_per_mass(0.002, 0.05) == pytest.approx(AIR_DENSITY * 0.002 / 0.1, rel=1e-15)
    assert AIR_DENSITY == pytest.approx(101325 / (287.05 * 293.15), abs=5e-4)  # dry air, 20 degC, 1 atm
    assert drag_per_mass(0.0, 0.0) == 0.0
    with pytest.raises(TrajectoryError, match="a drag needs a mass > 0"):
        drag_per_mass(0.002, 0.0)


@pytest.mark.parametrize("area", [0.0005, 0.002, 0.01])
def test_the_release_velocity_against_drag_lands_on_the_target_in_the_flight_time(area):
    k = drag_per_mass(area, 0.05)
    v0, v = release_velocity(P, F, T, G), release_velocity(P, F, T, G, k)
    np.testing.assert_allclose(release_velocity(P, F, T, G, 0.0), (F - P - 0.5 * np.array([0, 0, -G]) * T**2) / T, atol=1e-15)
    flight = fly(P, v, F, G, drag=k)
    assert flight.miss < 1e-9 and flight.time_of_flight == pytest.approx(T, abs=1e-9)
    assert fly(P, v0, F, G, drag=k).miss > 1e-3  # in vacuum's velocity the drag costs millimetres
    assert np.linalg.norm(v) > np.linalg.norm(v0)  # thrown harder against the air


def test_the_flights_jacobian_is_its_central_difference():
    k, v = drag_per_mass(0.002, 0.05), np.array([2.7, 0.17, 0.8])
    _, J = _flight_end(P, v, T, np.array([0.0, 0.0, -G]), k)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6
        fd = (_flight_end(P, v + e, T, np.array([0.0, 0.0, -G]), k)[0] - _flight_end(P, v - e, T, np.array([0.0, 0.0, -G]), k)[0]) / 2e-6
        np.testing.assert_allclose(J[:, i], fd, atol=1e-8)


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario("delta").replace(model_error=0.0, inform_payload=True)


def test_a_known_drag_planned_for_costs_the_delta_no_accuracy(delta):
    drag = delta.replace(drag_areas=(0.002, 0.002))
    vacuum = run(delta, "ct")
    planned = run(drag, "ct")
    unplanned = run(drag, "ct", planned=plan_scenario(delta))  # the vacuum's releases, flown through the air
    for v, p, u in zip(vacuum.throws, planned.throws, unplanned.throws):
        assert p.planned_miss < 1e-9  # the plan's own release flies onto the target with the drag
        assert abs(p.simulated_miss - v.simulated_miss) < 2e-4  # the goal: within 0.2 mm of vacuum
        assert u.planned_miss > 1e-3 and u.simulated_miss > v.simulated_miss + 5e-4  # unplanned: millimetres


def test_the_t3kr_is_warned_that_its_release_search_plans_in_vacuum(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[motion]\ndrag_areas = [0.002, 0.002, 0.002]\n")
    with pytest.warns(ScenarioWarning, match="the t3kr release search plans drag-free throws .*CasADi"):
        sc = load_scenario(str(path))
    assert sc.drags()[0] == pytest.approx(drag_per_mass(0.002, 0.05))


def test_bad_drag_areas_are_refused_naming_the_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[motion]\ndrag_areas = [0.002]\n")
    with pytest.raises(ScenarioError, match="motion.drag_areas has 1 entries for 3 picks"):
        load_scenario(str(path))
    path.write_text("[motion]\nmasses = [0.0, 0.1, 0.15]\ndrag_areas = [0.002, 0.0, 0.0]\n")
    with pytest.raises(ScenarioError, match="drag area to an object of mass 0"):
        load_scenario(str(path))


def test_the_monte_carlo_draws_the_drags_error_and_the_flights_carry_it(delta):
    drag = delta.replace(drag_areas=(0.002, 0.002))
    p = Perturbations.parse({"drag_error": {"uniform": [-0.2, 0.2]}}, defaults=delta.kind.perturbation_defaults(delta))
    case = draw_case(drag, p, 3, 1)
    e = case.sampled["drag_error"]
    assert -0.2 <= e <= 0.2 and case.scenario.drag_error == e
    known, true = case.scenario.drags(), case.scenario.drags(true=True)
    np.testing.assert_allclose(true, np.array(known) * (1 + e), rtol=1e-15)


def test_the_t3kr_casadi_cycle_lands_each_object_against_the_drag():
    """The NLP's RK4 flight against ``fly``'s: the plan's releases land on the target through the air (measured
    1.8e-7 mm), where the same releases in vacuum land millimetres long (measured 22.6, 8.2, 4.0 mm)."""
    from t3kr_pin.experiments.planning import plan_with
    from t3kr_pin.params import FeedbackBudget

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scenario("scenario2").replace(drag_areas=(0.002, 0.002, 0.002))
    plan, _ = plan_with(sc, "casadi", "torque", budget=FeedbackBudget(torque_reserve=0.2, intervals=8))
    assert not plan.fell_back
    k = sc.drags()
    for i, r in enumerate(plan.releases):
        assert fly(r.point, r.velocity, sc.target, drag=k[i]).miss < 1e-8
        assert fly(r.point, r.velocity, sc.target).miss > 2e-3


def test_a_relative_mass_jitter_keeps_each_object_near_its_own_mass():
    """``masses = {jitter = r}``: each object's mass times 1 + U(-r, r) (a drag planned for the known masses stays
    nearly known), drawn from the case's stream as the uniform draws are."""
    sc = load_scenario("scenario2")
    p = Perturbations.parse({"masses": {"jitter": 0.1}}, "t")
    for k in range(20):
        masses = draw_case(sc, p, 3, k).scenario.masses
        assert all(0.9 * m0 <= m <= 1.1 * m0 for m, m0 in zip(masses, sc.masses))
    exact = draw_case(sc, Perturbations.parse({"masses": {"jitter": 0.0}}, "t"), 3, 0)
    assert exact.scenario.masses == sc.masses
    # the other draws of the case are those of a uniform mass draw (one number per object)
    uni = draw_case(sc, Perturbations.parse({"masses": {"uniform": [0.0, 0.3]}}, "t"), 3, 0)
    assert exact.scenario.plant == uni.scenario.plant and exact.params == uni.params
    with pytest.raises(ScenarioError, match="relative spread"):
        Perturbations.parse({"masses": {"jitter": 1.5}}, "t")
