"""Scenario files, the run records and the δ tuning rule."""

import numpy as np
import pytest

from t3kr_pin import ScenarioError
from t3kr_pin.control import ERISEPlus
from t3kr_pin.experiments import load_scenario, plan_scenario, run
from t3kr_pin.experiments.delta_rule import delta_boundary, tune_delta
from t3kr_pin.experiments.run import build_controller


def test_shipped_scenarios_are_the_paper_s():
    s1, s2 = load_scenario("scenario1"), load_scenario("scenario2")
    assert (s1.acceleration_g, s2.acceleration_g) == (4.2, 9.0)
    assert s1.masses == s2.masses == (0.05, 0.10, 0.15)
    assert s1.plant.arm_inertia_error == 0.25 and s1.plant.control_period == 4e-4
    assert s1.controller_model == "codourey" and s1.plant_model == "exact" and not s1.inform_payload


def test_default_delta_follows_the_tuning_rule():
    # δ is admissible (both scenarios, no divergence, no saturation), so is the next grid value,
    # and the one after is not, so the rule picks exactly the default
    scenarios = [load_scenario("scenario1"), load_scenario("scenario2")]
    d = ERISEPlus.DEFAULT_DELTA
    t = tune_delta(scenarios, grid=(d, 2 * d, 5 * d))
    assert t.chosen == d
    (_, r1), (_, r2), (_, r5) = t.rows
    assert all(sat == 0 for _, sat in r1.values()) and all(sat == 0 for _, sat in r2.values())
    assert any(sat != 0 for _, sat in r5.values())


def test_delta_boundary_brackets_the_first_failing_delta():
    """The bracket's ends, re-run on their own, pass and fail; it narrowed as many times as asked."""
    from t3kr_pin import ParameterError

    sc = load_scenario("scenario2")
    planned = plan_scenario(sc)
    b = delta_boundary(sc, planned, low=1e12, high=1e14, steps=4)
    assert b.unstable / b.stable == pytest.approx(100.0 ** (1 / 16), rel=1e-9)

    def with_delta(d):
        return sc.replace(gains={"erise+": {"delta": d}})

    assert not run(with_delta(b.stable), "erise+", planned=planned).failed
    assert run(with_delta(b.unstable), "erise+", planned=planned).failed
    assert 0 < b.rms_error <= b.max_error < 0.2 and b.product == pytest.approx(b.stable * b.max_error**2)
    with pytest.raises(ParameterError, match=r"high = 2e\+12 passes; expected a bracket"):
        delta_boundary(sc, planned, low=1e12, high=2e12, steps=1)


def test_run_records_landing_of_every_throw():
    sc = load_scenario("scenario1")
    planned = plan_scenario(sc)
    rec = run(sc, "erise+", planned=planned)
    assert len(rec.throws) == 3
    for th in rec.throws:
        assert th.planned_miss < 1e-3  # the plan hits the target
        # the simulated release differs from the plan by the tracking error at that instant
        k = int(round(th.time / sc.plant.control_period))
        np.testing.assert_allclose(th.simulated_X, rec.result.X[k, :3])
        assert 0 < th.simulated_miss < 0.05
    # the landing miss, in closed form: the release state flown without drag down to the target's height
    target = np.array(sc.target)
    for th, miss_mm in zip(rec.throws, rec.landing_misses_mm, strict=True):
        (x, y, z), (vx, vy, vz) = th.simulated_X, th.simulated_Xd
        t = (vz + np.sqrt(vz**2 + 2 * 9.81 * (z - target[2]))) / 9.81
        assert miss_mm == pytest.approx(1e3 * np.hypot(x + vx * t - target[0], y + vy * t - target[1]), abs=1e-6)
    assert rec.throws_per_minute == pytest.approx(60 * 3 / rec.cycle_time)


@pytest.mark.parametrize(
    "text,pattern",
    [
        ("[motion]\nacceleration_g = -1\n", r"motion.acceleration_g = -1; expected a number > 0"),
        ("[motion]\npicks = [[0, 0]]\n", r"motion.picks\[0\] = \[0, 0\]; expected a list of at least 3 entries"),
        ("[motion]\nspeed = 2\n", r"motion.speed is not a key of \[motion\]; expected one of \['acceleration_g', 'ballistic_window', 'drag_areas', 'dwell'"),
        ("[plant]\nmodel = 'mujoco'\n", r"plant.model = 'mujoco'; expected 'exact' or 'codourey'"),
        ("[plant]\nnoise = 1e-6\n", r"plant.noise is not a key of \[plant\]; expected one of \['arm_inertia_error'"),
        ("[plant]\nnoise_std = -1.0\n", r"\[plant\]: PlantParams.noise_std = -1.0"),
        ("[controllers]\ngain_side = 'both'\n", r"controllers.gain_side = 'both'"),
        ("[gains.lqr]\nk = 1\n", r"gains.lqr names no controller"),
        ("[motion\n", r"malformed TOML"),
        ("color = 'red'\n", r"color is not a key of the top level; expected one of \['controllers'"),
        ("[robot]\nrear_arm_mas = 3.0\n", r"robot.rear_arm_mas is not a key of \[robot\]; expected one of \['actuator_inertia'"),
        ("[robot]\nrear_arm_mass = -3.0\n", r"\[robot\]: T3KRParams.rear_arm_mass = -3.0 \[kg\] is not admissible"),
        ("[robot]\nforearm_model = 'cable'\n", r"robot.forearm_model = 'cable'; expected 'rod' or 'dumbbell'"),
    ],
)
def test_malformed_scenarios_name_the_key(tmp_path, text, pattern):
    f = tmp_path / "s.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(f)


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"does not exist \(shipped scenarios: \['scenario1', 'scenario2', 'identification', 'identification-9g', 'delta'\]\)"):
        load_scenario(tmp_path / "nope.toml")


def test_robot_table_changes_the_simulated_robot_only(tmp_path):
    """[robot] makes the plant a heavier robot; the plan and the controllers keep the nominal one.

    Reference: the same reference and nominal controller simulated by hand on T3KRParams with the
    table's values: the run must give exactly that run's torques, and differ from the nominal run's.
    """
    import dataclasses

    from t3kr_pin.params import T3KRParams
    from t3kr_pin.sim import Plant, simulate

    f = tmp_path / "heavy.toml"
    f.write_text("[robot]\nrear_arm_mass = 4.264\nnacelle_mass = 6.8\n")
    sc = load_scenario(f)
    assert sc.robot == {"rear_arm_mass": 4.264, "nacelle_mass": 6.8}
    true = sc.true_robot()
    assert (true.rear_arm_mass, true.nacelle_mass, true.forearm_mass) == (4.264, 6.8, T3KRParams().forearm_mass)
    planned = plan_scenario(sc)
    heavy = run(sc, "ffpd", planned=planned).result
    nominal = run(sc.replace(robot={}), "ffpd", planned=planned).result
    by_hand = simulate(Plant.of(dataclasses.replace(T3KRParams(), **sc.robot), sc.plant, model=sc.plant_model), planned[1], build_controller(sc, "ffpd"), seed=sc.seed)
    np.testing.assert_array_equal(heavy.tau_cmd, by_hand.tau_cmd)
    assert np.abs(heavy.tau_cmd - nominal.tau_cmd).max() > 1.0  # N m: 30 % heavier arms and nacelle
    # the controller's model is the nominal one: its mass matrix does not see the table
    M_ctrl = build_controller(sc, "ffpd").model.terms(planned[1].q[0], np.zeros(4))[0]
    M_nom = build_controller(sc.replace(robot={}), "ffpd").model.terms(planned[1].q[0], np.zeros(4))[0]
    np.testing.assert_array_equal(M_ctrl, M_nom)
