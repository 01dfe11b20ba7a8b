"""Minimum-time cycles over a free path (CasADi + IPOPT), checked independently of their transcription.

The problem bounds the torque at its nodes and interval midpoints with the closed-form model;
these tests recompute it with Pinocchio's closed-chain model on a 50 µs grid, fly the releases
of the sampled reference with an adaptive integrator, and track the plans with the controllers.
12 intervals per phase keep the solves at a few seconds (the command's default is 24).
"""

import numpy as np
import pytest

from t3kr_pin import TrajectoryError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.run import plan_scenario, run
from t3kr_pin.params import PlantParams
from t3kr_pin.trajectories import fly, time_optimal_cycle
from t3kr_pin.trajectories.casadi_cycle import minimum_time_cycle

T = PlantParams().control_period
N_INTERVALS = 12


@pytest.fixture(scope="module")
def plans(robot):
    """The 4.2 G scenario's S-curve, toppra and CasADi plans: under the S-curve's velocity and acceleration
    caps ('same'), under its jerk cap too ('same-jerk', CasADi only) and under torque limits only."""
    sc = load_scenario("scenario1")
    plan, scurve_ref = plan_scenario(sc)
    dyn = robot.dynamics("exact", backend="closed_form")
    caps = plan.spec.limits
    out = {"scurve": plan, "scurve-reference": scurve_ref}
    for limits, tcp in (("same", caps), ("torque", None)):
        warm = time_optimal_cycle(robot.kinematics, plan, dyn, tcp_limits=tcp, time_step=None)
        out[f"toppra-{limits}"] = time_optimal_cycle(robot.kinematics, plan, dyn, tcp_limits=tcp, time_step=T)
        out[f"casadi-{limits}"] = minimum_time_cycle(
            robot.kinematics, plan, dyn, tcp_limits=tcp, warm_start=warm, intervals=N_INTERVALS, time_step=T
        )
        out[f"warm-{limits}"] = warm
    # 24 intervals here: with 12 the constant-jerk pieces cannot follow the S-curve's own profile, and
    # IPOPT's optimum (1.369 s of motion) is slower than its warm start (1.358 s), which is returned
    out["casadi-same-jerk"] = minimum_time_cycle(robot.kinematics, plan, dyn, tcp_limits=caps, hold_jerk=True, time_step=T)
    return sc, out


@pytest.mark.parametrize("name", ["scurve", "casadi-same", "casadi-same-jerk", "casadi-torque", "toppra-same", "toppra-torque"])
def test_motor_torque_within_the_limit_between_nodes(robot, plans, name):
    # Pinocchio's closed-chain model (not the closed form the planners used), 50 µs grid: the bound
    # is the limit + 0.5 %, the problem's nodes and midpoints allow 99 % of it (the S-curve, at its
    # control-period samples, has no torque limit of its own: it peaks at half of it)
    _, p = plans
    ref = p["scurve-reference"] if name == "scurve" else p[name].sample(5e-5)
    pin = robot.dynamics("exact", backend="pinocchio")
    models = {m: pin.with_payload(m) for m in np.unique(ref.payload)}
    tau = np.array([models[m].inverse_dynamics(q, qd, qdd) for q, qd, qdd, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
    peak = np.abs(tau).max() / robot.params.gear_ratio
    assert peak <= robot.params.motor_torque_limit * 1.005
    if name.endswith("torque"):
        assert peak >= 0.95 * robot.params.motor_torque_limit  # torque only: an actuator binds
    assert np.abs(ref.qd).max() <= robot.params.motor_speed_limit / robot.params.gear_ratio * 1.005


def test_free_path_beats_the_fixed_path_under_the_same_limits(plans):
    _, p = plans
    # never slower than the warm start; shorter than toppra's re-timing of the S-curve's path, under
    # the S-curve's caps and under torque limits only (the benchmark's goal there is >= 10 %)
    for limits in ("same", "torque"):
        c = p[f"casadi-{limits}"]
        assert not c.fell_back
        assert c.duration < p[f"toppra-{limits}"].duration
        assert c.warm_start_duration == pytest.approx(p[f"warm-{limits}"].duration)
    assert p["toppra-same"].duration < p["scurve"].duration
    assert p["casadi-torque"].duration < 0.9 * p["toppra-torque"].duration


def test_tcp_caps_hold_on_a_fine_grid(robot, plans):
    # per-axis caps at the nodes and midpoints; the cubic between them overshoots the velocity cap
    # by O(h³) at most (measured < 1e-3)
    _, p = plans
    caps = p["scurve"].spec.limits
    ref = p["casadi-same"].sample(5e-5)
    assert np.abs(ref.Xd[:, :3]).max() <= caps.velocity * (1 + 1e-3)
    assert np.abs(ref.Xdd[:, :3]).max() <= caps.acceleration * (1 + 1e-9)
    # the path box, held at nodes and midpoints: 0.1 mm between them (measured 0.02 mm)
    lo, hi = robot.kinematics.workspace_box()
    m = p["scurve"].spec.path_margin
    assert np.all(ref.X[:, :3] >= lo[:3] - [m, m, m / 2] - 1e-4) and np.all(ref.X[:, :3] <= hi[:3] + [m, m, m / 2] + 1e-4)


@pytest.mark.parametrize("limits", ["same", "torque"])
def test_sampled_releases_land_on_the_target(robot, plans, limits):
    # the sampled reference's own state at each release sample (FK, J q̇), flown by RK45
    sc, p = plans
    ref = p[f"casadi-{limits}"].sample()
    target = np.asarray(sc.target)
    rel = [e for e in ref.events if e.kind == "release"]
    assert len(rel) == 3
    for e in ref.events:
        assert abs(e.time / T - round(e.time / T)) < 1e-9
    for e in rel:
        k = int(round(e.time / T))
        X = robot.kinematics.forward_kinematics(ref.q[k])
        J = robot.kinematics.jacobian(ref.q[k][None], X[None])[0]
        assert fly(X[:3], (J @ ref.qd[k])[:3], target).miss < 1e-3


def test_jerk_cap_is_held_and_beats_the_scurve(robot, plans):
    # under the S-curve's full set of caps (jerk too, which toppra cannot hold), warm-started from the
    # S-curve: never slower than it, and the jerk of the sampled reference within the cap
    _, p = plans
    c, plan = p["casadi-same-jerk"], p["scurve"]
    assert not c.fell_back and c.warm_start_duration == pytest.approx(plan.duration)
    assert c.duration < plan.duration
    ref = c.sample(5e-5)
    jerk = np.diff(ref.Xdd[:, :3], axis=0) / 5e-5
    assert np.abs(jerk).max() <= plan.spec.limits.jerk * (1 + 1e-6)


@pytest.mark.parametrize("controller", ["erise+", "ffpd"])
def test_controllers_track_the_casadi_plan(robot, plans, controller):
    # the plan under the S-curve's full caps is tracked like the S-curve by the paper's controllers with
    # Table 2 gains. (Without the jerk cap ERISE+ diverges on CasADi's and toppra's plans alike, and on
    # the torque-only plans ERISE+ and RISE diverge and FFPD saturates: see the README's planning table.)
    sc, p = plans
    plan = p["casadi-same-jerk"]
    rec = run(sc, controller, planned=(plan, plan.sample()), keep_result=False)
    assert not rec.failed, rec.failure
    assert rec.metrics.saturations == 0
    assert rec.metrics.rmse_x_mm < 1.0  # measured: ERISE+ 0.02 mm, FFPD 0.18 mm (S-curve: 0.022, 0.178)


def test_fall_back_to_the_warm_start(robot, plans):
    # IPOPT stopped after 2 iterations: the warm start is returned, aligned, with the reason
    _, p = plans
    dyn = robot.dynamics("exact", backend="closed_form")
    r = minimum_time_cycle(
        robot.kinematics, p["scurve"], dyn, warm_start=p["warm-torque"], intervals=N_INTERVALS, time_step=T, max_iter=2
    )
    assert "did not converge" in r.fell_back
    assert r.duration == pytest.approx(p["toppra-torque"].duration, abs=1e-12)


def test_bad_arguments_are_named(robot, plans):
    _, p = plans
    with pytest.raises(TrajectoryError, match="closed-form model"):
        minimum_time_cycle(robot.kinematics, p["scurve"], robot.dynamics("exact", backend="pinocchio"))
    with pytest.raises(TrajectoryError, match=r"hold_jerk=True needs tcp_limits"):
        minimum_time_cycle(robot.kinematics, p["scurve"], robot.dynamics("exact", backend="closed_form"), hold_jerk=True)
    with pytest.raises(TrajectoryError, match=r"intervals = 2; expected an integer >= 4"):
        minimum_time_cycle(robot.kinematics, p["scurve"], robot.dynamics("exact", backend="closed_form"), intervals=2)
