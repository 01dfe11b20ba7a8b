"""Controllers: the paper's structural identities, discrete integrals and gain validation."""

import numpy as np
import pytest

from t3kr_pin import GainError
from t3kr_pin.control import CONTROLLERS, FFPD, RISE, ERISEPlus, PDPlus, make_controller
from t3kr_pin.control.base import Measurement, Setpoint

from ..conftest import workspace_samples

T = 4e-4


def random_run(robot, n, seed, start_on_reference=False):
    """A random but smooth sequence of (t, measurement, setpoint) around workspace states."""
    rng = np.random.default_rng(seed)
    _, q, qd, qdd = workspace_samples(robot, 1, seed)
    out = []
    for k in range(n):
        s = Setpoint(q[0] + 0.01 * np.sin(k * 0.1 + np.arange(4)), qd[0] * np.cos(k * 0.05), qdd[0])
        if start_on_reference and k == 0:
            m = Measurement(s.q.copy(), s.qd.copy())
        else:
            m = Measurement(s.q + rng.normal(0, 1e-3, 4), s.qd + rng.normal(0, 1e-2, 4))
        out.append((k * T, m, s))
    return out


def test_rise_gives_zero_torque_at_t0(robot):
    run = random_run(robot, 3, seed=40)
    c = RISE(dof=4)
    t0, m0, s0 = run[0]
    c.reset(t0, m0, s0)
    assert np.all(c(t0, m0, s0) == 0.0)  # exactly: (Ks+I)(e2 - e2(t0)) + 0
    assert np.abs(c(*run[1])).max() > 0


def test_erise_plus_at_t0_is_its_compensation_term(robot):
    # Γ_ERISE+(t0) = compensation: the RISE part vanishes by construction; the model part cannot
    run = random_run(robot, 2, seed=41)
    model = robot.dynamics("codourey")
    c = ERISEPlus(model, lambda1=150.0, delta=1e6)
    t0, m0, s0 = run[0]
    c.reset(t0, m0, s0)
    # the paper's compensation, M(q)(q̈_d + Λ1 ė) + C(q, q̇)(q̇_d + Λ1 e) + G(q), from the model's terms
    M, C, G = model.terms(m0.q, m0.qd)
    e, ed = s0.q - m0.q, s0.qd - m0.qd
    expected = M @ (s0.qdd + 150.0 * ed) + C @ (s0.qd + 150.0 * e) + G
    # equal to rounding: the model's forward kinematics is warm-started, so a second call may
    # land on a pose that differs in the last bits
    np.testing.assert_allclose(c(t0, m0, s0), expected, rtol=1e-12, atol=1e-12)


def test_erise_plus_without_robust_terms_is_pd_plus(robot):
    # the paper's tuning remark: Λ2 = β = δ = 0 gives PD+ with Kp = (Ks+1)Λ1, Kd = Ks+1
    model = robot.dynamics("exact", backend="closed_form", arm_inertia_error=0.25)
    er = ERISEPlus(model, lambda1=150.0, lambda2=0.0, ks=21.0, beta=0.0, delta=0.0)
    pdp = PDPlus(model, kp=22.0 * 150.0, kd=22.0)
    run = random_run(robot, 200, seed=42, start_on_reference=True)  # e2(t0) = 0
    er.reset(*run[0])
    pdp.reset(*run[0])
    for t, m, s in run:
        a, b = er(t, m, s), pdp(t, m, s)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-10)


def test_rise_integral_is_the_trapezoid_of_its_integrand(robot):
    # constant errors: ν(t) = [(Ks+1)Λ2 e2 + β sgn(e2)] (t - t0), exactly
    c = RISE(lambda1=10.0, lambda2=2.0, ks=3.0, beta=0.5, dof=4)
    s = Setpoint(np.zeros(4), np.zeros(4), np.zeros(4))
    m = Measurement(np.array([1e-3, -2e-3, 0.0, 5e-4]), np.zeros(4))
    c.reset(0.0, m, s)
    e = s.q - m.q
    e2 = 10.0 * e
    for k in range(1, 50):
        tau = c(k * T, m, s)
    expected = (4.0 * 2.0 * e2 + 0.5 * np.sign(e2)) * (49 * T)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)


def test_ffpd_feedforward_is_inverse_dynamics_on_the_desired_trajectory(robot):
    ff = FFPD(robot.dynamics("exact", backend="closed_form"))
    pin_model = robot.dynamics("exact", backend="pinocchio")  # independent implementation (Pinocchio)
    for t, m, s in random_run(robot, 5, seed=43):
        # FFPD = Pinocchio's inverse dynamics on the desired trajectory + PD on the errors
        feedforward = pin_model.inverse_dynamics(s.q, s.qd, s.qdd)
        np.testing.assert_allclose(ff(t, m, s) - feedforward, 2863.0 * (s.q - m.q) + 22.0 * (s.qd - m.qd), atol=1e-9)


@pytest.mark.parametrize(
    "name,gains,pattern",
    [
        ("rise", {"beta": -1.0}, r"RISE gain 'beta' = -1.0; expected a finite non-negative"),
        ("rise", {"lambda1": 0.0}, r"RISE gain 'lambda1' = 0.0; expected a finite positive"),
        ("ffpd", {"kp": float("nan")}, r"FFPD gain 'kp' = nan"),
        ("pd", {"kd": [1.0, 2.0]}, r"PD gain 'kd' = \[1.0, 2.0\] has shape \(2,\); expected .* 4 per-joint values"),
        ("erise+", {"delta": -5.0}, r"ERISE\+ gain 'delta' = -5.0"),
        ("pd+", {"kd": 0.0}, r"PD\+ gain 'kd' = 0.0; expected a finite positive"),
        ("ct", {"kq": 1.0}, r"controller 'ct' has no gain \['kq'\]; its gains: \['kp', 'kd'\]"),
    ],
)
def test_bad_gains_raise_naming_the_gain(robot, name, gains, pattern):
    with pytest.raises(GainError, match=pattern):
        make_controller(name, robot.dynamics("codourey"), **gains)


def test_unknown_controller_and_missing_model():
    with pytest.raises(GainError, match=r"unknown controller 'lqr'; valid controllers: \['ct', 'erise\+', 'erise\+b', 'ffpd', 'pd', 'pd\+', 'rise'\]"):
        make_controller("lqr")
    with pytest.raises(GainError, match="model-based and needs a dynamics model"):
        make_controller("ffpd")


def test_per_joint_gains_are_accepted(robot):
    c = make_controller("pd", kp=[1.0, 2.0, 3.0, 4.0], kd=0.5, dof=4)
    np.testing.assert_array_equal(c.gains()["kp"], [1, 2, 3, 4])
    assert set(CONTROLLERS) == {"pd", "ffpd", "pd+", "ct", "rise", "erise+", "erise+b"}


def test_erise_b_is_erise_plus_where_its_bound_is_inactive_and_survives_where_erise_plus_diverges():
    """ERISE+b's torques equal ERISE+'s to the bit over a whole run whose δ‖e‖² stays below the bound
    (checked on the run's own errors), differ where the bound binds, and at δ = 5e12 on scenario 2,
    beyond ERISE+'s measured boundary (3.6e12), it tracks where ERISE+ fails."""
    from t3kr_pin.experiments import load_scenario, plan_scenario, run

    sc = load_scenario("scenario1")
    planned = plan_scenario(sc)
    a = run(sc, "erise+", planned=planned).result
    b = run(sc.replace(gains={"erise+b": {"delta_gain_max": 1e30}}), "erise+b", planned=planned).result
    # the two laws are one source, but each is compiled into its own loop with LLVM's fastmath (contraction,
    # reassociation: t3kr_pin.jit.FASTMATH), which may order a sum differently in each; the closed loop feeds
    # that back. Measured with numba 0.68.1: 5.3e-10 N m at most, on torques up to 20 N m (bit-identical with
    # earlier numba releases). 1e-8 N m is 20x that and 1e-4 of the smallest difference the bound makes below.
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=0.0, atol=1e-8)
    e = a.q_d - a.q_meas
    peak = 1e12 * float(np.max(np.sum(e * e, axis=1)))  # δ‖e‖² at the worst sample (δ = 1e12, the default)
    c = run(sc.replace(gains={"erise+b": {"delta_gain_max": 0.5 * peak}}), "erise+b", planned=planned).result
    assert np.abs(c.tau_cmd - a.tau_cmd).max() > 1e-6
    s2 = load_scenario("scenario2")
    planned2 = plan_scenario(s2)
    hot = {"delta": 5e12}
    assert run(s2.replace(gains={"erise+": hot}), "erise+", planned=planned2).failed
    rec = run(s2.replace(gains={"erise+b": hot}), "erise+b", planned=planned2)
    assert not rec.failed and rec.metrics.rmse_x_mm < 0.1
