"""The closed loop: convergence, stability, and that each perturbation acts."""

import dataclasses
import pickle

import numpy as np
import pytest

from t3kr_pin import ParameterError, PlantParams, SimulationError, T3KRParams
from t3kr_pin.control import ComputedTorque, PDPlus, make_controller
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle

NOMINAL = PlantParams().nominal()


@pytest.fixture(scope="module")
def plan42(robot):
    return plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=4e-4)


@pytest.fixture(scope="module")
def ref42(robot, plan42):
    return plan42.sample(4e-4)


def controller(robot, name, model="codourey", err=0.25):
    """Controller ``name`` with Table 2 gains on the motor side (the project's default reading)."""
    dyn = robot.dynamics(model, arm_inertia_error=err, backend="closed_form" if model == "exact" else "pinocchio")
    gains = {} if name == "ct" else {"feedback_scale": robot.params.gear_ratio}
    return make_controller(name, dyn, **gains)  # the model gives every law its joint count; PD and RISE do not use it otherwise


@pytest.mark.parametrize("name", ["pd", "ffpd", "pd+", "ct", "rise", "erise+"])
def test_each_controller_tracks_the_cycle_at_4g2_without_saturation(robot, ref42, name):
    res = simulate(Plant.of(T3KRParams()), ref42, controller(robot, name))
    m = res.metrics()
    assert m.saturations == 0
    assert m.torque_peak_motor < robot.params.motor_torque_limit
    # bounded: well inside the divergence guard, and the loop really tracked (error ≪ the motion)
    assert m.max_q_deg < 6.0
    motion = np.degrees(np.ptp(ref42.q, axis=0)).max()
    assert m.rmse_q_deg < 0.05 * motion


def test_model_based_tracking_converges_with_the_sampling_period(robot):
    # nominal plant, perfect model: the only error is the zero-order hold, O(T); halving the
    # control period (and the integration step with it) must roughly halve the error. One plan
    # for the three periods: aligned to the coarsest, its events fall on every grid.
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=8e-4)
    errs = {}
    for T in (8e-4, 4e-4, 2e-4):
        ref = plan.sample(T).head(0.5)
        pp = dataclasses.replace(NOMINAL, control_period=T)
        for cls in (ComputedTorque, PDPlus):
            c = cls(robot.dynamics("exact", backend="closed_form"))
            # the controller knows the payload (perfect model), so only sampling remains
            errs[cls.name, T] = simulate(Plant.of(T3KRParams(), pp), ref, c, inform_payload=True).metrics().rmse_q_deg
    for name in ("ct", "pd+"):
        r1, r2 = errs[name, 8e-4] / errs[name, 4e-4], errs[name, 4e-4] / errs[name, 2e-4]
        assert 1.6 < r1 < 2.6 and 1.6 < r2 < 2.6, (name, errs)
        # ZOH estimate: torque rate (~4e3 N m/s) x T/2 over the stiffness M*Kp (~2e3 N m/rad) ~ 1e-2 deg at 0.2 ms
        assert errs[name, 2e-4] < 1e-2


def test_plant_integration_is_converged(robot, ref42):
    # RMSE changes by far less than 1 % when the plant step is halved (the criterion)
    ref = ref42.head(0.6)
    base = simulate(Plant.of(T3KRParams()), ref, controller(robot, "erise+")).metrics()
    fine = simulate(Plant.of(T3KRParams(), dataclasses.replace(PlantParams(), substeps=2 * PlantParams().substeps)), ref, controller(robot, "erise+")).metrics()
    assert abs(fine.rmse_x_mm - base.rmse_x_mm) < 1e-3 * base.rmse_x_mm
    assert abs(fine.rmse_q_deg - base.rmse_q_deg) < 1e-3 * base.rmse_q_deg


def test_compiled_plant_equals_pinocchio_plant(robot, ref42):
    ref = ref42.head(0.08)
    c = controller(robot, "ffpd")
    fast = simulate(Plant.of(T3KRParams(), NOMINAL), ref, c)
    slow = simulate(Plant.of(robot.dynamics("exact", backend="pinocchio"), NOMINAL), ref, c)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-12)
    np.testing.assert_allclose(fast.tau, slow.tau, atol=1e-8)


def test_noise_is_seeded_and_has_the_stated_sigma(robot, ref42):
    ref = ref42.head(0.4)
    pp = dataclasses.replace(NOMINAL, noise_std=1e-5)
    a = simulate(Plant.of(T3KRParams(), pp), ref, controller(robot, "pd+"), seed=7)
    b = simulate(Plant.of(T3KRParams(), pp), ref, controller(robot, "pd+"), seed=7)
    c = simulate(Plant.of(T3KRParams(), pp), ref, controller(robot, "pd+"), seed=8)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)
    noise = (a.q_meas - a.q).ravel()
    # 4000 samples: the sample std is within 5 % of sigma with overwhelming probability
    assert abs(noise.std() / 1e-5 - 1) < 0.05
    clean = simulate(Plant.of(T3KRParams(), NOMINAL), ref, controller(robot, "pd+"))
    assert np.all(clean.q_meas == clean.q)


def test_velocity_estimate_follows_the_true_rate(robot, ref42):
    res = simulate(Plant.of(T3KRParams(), NOMINAL), ref42.head(0.4), controller(robot, "pd+"))
    # noise-free three-point difference: error ≈ T²/3 · q⃛ (q⃛ ≲ 1e4 rad/s³ here) -> < 1e-3 rad/s
    assert np.abs(res.qd_est - res.qd)[2:].max() < 1e-3
    assert np.abs(res.qd).max() > 1.0


def test_friction_acts_as_stated(robot):
    p = T3KRParams()
    q = robot.inverse_kinematics([0.05, 0.0, -0.74, 0.0])
    qd = np.array([1.0, -0.5, 0.2, 0.0])
    dyn = robot.dynamics("exact", backend="closed_form")
    tau = dyn.gravity(q)
    X = robot.forward_kinematics(q)
    with_f = Plant.of(p, PlantParams())
    without = Plant.of(p, NOMINAL)
    h = 1e-6
    _, v1, _, _ = with_f.step(q, qd, X, tau, 0.0, h, 1)
    _, v0, _, _ = without.step(q, qd, X, tau, 0.0, h, 1)
    pp = PlantParams()
    f = pp.coulomb_friction * np.tanh(qd / pp.friction_velocity_scale) + pp.viscous_friction * qd
    expected = -np.linalg.solve(dyn.mass_matrix(q), f) * h
    # first order in h: the friction changes along the step (tanh is steep near the resting joint 4)
    np.testing.assert_allclose(v1 - v0, expected, rtol=5e-3, atol=1e-3 * np.abs(expected).max())


def test_payload_acts_on_the_plant(robot, plan42, ref42):
    p = T3KRParams()
    q = robot.inverse_kinematics([0.0, 0.1, -0.75, 0.0])
    X = robot.forward_kinematics(q)
    bare = robot.dynamics("exact", backend="closed_form")
    plant = Plant.of(p, NOMINAL)
    J = robot.jacobian(q)
    hold = bare.gravity(q) + 0.15 * 9.81 * J[2]  # the payload's weight through J, closed form
    _, v, _, _ = plant.step(q, np.zeros(4), X, hold, 0.15, 1e-3, 4)
    assert np.abs(v).max() < 1e-12  # held still with the payload
    _, v, _, _ = plant.step(q, np.zeros(4), X, bare.gravity(q), 0.15, 1e-3, 4)
    assert np.abs(v).max() > 1e-4  # without compensating it, the robot sags
    # and in a run the plant carries what the plan schedules, with a torque that shows it
    res = simulate(Plant.of(T3KRParams(), NOMINAL), ref42, controller(robot, "ffpd"))
    np.testing.assert_array_equal(res.payload, ref42.payload)
    assert [round(r.mass, 3) for r in res.releases] == [0.05, 0.1, 0.15]


def test_saturation_is_counted_and_applied_exactly_when_saturated(robot, ref42):
    weak = dataclasses.replace(T3KRParams(), motor_torque_limit=8.0)
    res = simulate(Plant.of(weak, NOMINAL), ref42.head(0.3), controller(robot, "ffpd"))
    m = res.metrics()
    assert m.saturations > 0 and m.saturations == res.saturated.sum()
    N = weak.gear_ratio
    sat = res.saturated
    np.testing.assert_allclose(np.abs(res.tau[sat]), N * 8.0)
    assert np.all(np.abs(res.tau_cmd[sat]) > N * 8.0)
    np.testing.assert_array_equal(res.tau[~sat], res.tau_cmd[~sat])


class _Broken:
    name = "broken"

    def __init__(self, value):
        self.value = value

    def reset(self, t0, m, s):
        pass

    def __call__(self, t, m, s):
        return np.full(4, self.value) if t > 0.01 else np.zeros(4)


def test_divergence_stops_with_a_clear_error(robot, ref42):
    with pytest.raises(SimulationError, match=r"t = 0\.01\d+ s: the controller returned a non-finite torque") as err:
        simulate(Plant.of(T3KRParams()), ref42.head(0.1), _Broken(np.nan))
    assert 0.01 < err.value.time < 0.011
    with pytest.raises(SimulationError, match=r"joint tracking error .* exceeds max_error = 0.2 rad .* diverged"):
        simulate(Plant.of(T3KRParams(), NOMINAL), ref42.head(0.5), _Broken(290.0))


def test_reference_at_the_wrong_rate_is_refused(robot, plan42):
    ref = plan42.sample(1e-3)
    with pytest.raises(SimulationError, match="expected the control period 0.0004 s"):
        simulate(Plant.of(T3KRParams()), ref, controller(robot, "pd"))


def test_simulate_is_pure_and_its_result_pickles(robot, ref42):
    c = controller(robot, "rise")
    ref = ref42.head(0.2)
    a = simulate(Plant.of(T3KRParams()), ref, c)
    b = simulate(Plant.of(T3KRParams()), ref, c)  # the caller's controller was not advanced by the first run
    np.testing.assert_array_equal(a.tau, b.tau)
    clone = pickle.loads(pickle.dumps(a))
    assert clone.metrics() == a.metrics()


@pytest.mark.parametrize("name", ["pd", "ffpd", "pd+", "ct", "rise", "erise+"])
@pytest.mark.parametrize("inform", [False, True])
def test_compiled_loop_equals_the_python_loop(robot, ref42, name, inform):
    # the compiled loop and the controller objects call the same law; the Python loop (each object
    # called per sample) is the reference for the compiled one.
    # Full perturbations (noise, friction, payload, I_arm error), across a pick and a release.
    ref = ref42.head(0.8)
    c = controller(robot, name)
    a = simulate(Plant.of(T3KRParams()), ref, c, seed=3, inform_payload=inform, compiled=True)
    b = simulate(Plant.of(T3KRParams()), ref, c, seed=3, inform_payload=inform, compiled=False)
    # same operations in another order of floating-point evaluation: agreement to ~1e-12 rad,
    # far below the µrad noise; torques to ~1e-7 N m relative to ~100 N m
    np.testing.assert_allclose(a.q, b.q, atol=1e-10)
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, atol=1e-6 * np.abs(b.tau_cmd).max())
    np.testing.assert_array_equal(a.saturated, b.saturated)
    assert abs(a.metrics().rmse_x_mm - b.metrics().rmse_x_mm) < 1e-6 * b.metrics().rmse_x_mm


def test_compiled_loop_reports_divergence_like_the_python_loop(robot, ref42):
    weak = dataclasses.replace(T3KRParams(), motor_torque_limit=3.0)
    msgs = []
    for compiled in (True, False):
        with pytest.raises(SimulationError, match=r"joint tracking error .* exceeds max_error") as err:
            simulate(Plant.of(weak, NOMINAL), ref42.head(1.0), controller(robot, "ffpd"), compiled=compiled)
        msgs.append(err.value.time)
    assert msgs[0] == msgs[1]


def test_a_negative_inertia_error_is_a_lighter_model(robot):
    # -25 % is as legitimate as +25 %: the model's joint inertia is M + e I_arm Id, e in (-1, inf)
    light = PlantParams(arm_inertia_error=-0.25)
    assert light.arm_inertia_error == -0.25
    q = robot.inverse_kinematics([0.05, 0.02, -0.72, 0.1])
    M0 = robot.dynamics("codourey").mass_matrix(q)
    M = robot.dynamics("codourey", arm_inertia_error=-0.25).mass_matrix(q)
    np.testing.assert_allclose(M0 - M, 0.25 * robot.params.i_arm * np.eye(4), rtol=1e-12, atol=1e-15)
    assert np.linalg.eigvalsh(M).min() > 0
    for bad in (-1.0, -2.0, float("nan"), "x"):
        with pytest.raises(ParameterError, match=r"PlantParams.arm_inertia_error = .* expected a finite number > -1"):
            PlantParams(arm_inertia_error=bad)
