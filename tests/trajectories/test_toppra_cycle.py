"""Time-optimal re-timing under torque limits (toppra), checked with the Pinocchio model."""

import dataclasses

import numpy as np
import pytest

from t3kr_pin import T3KRParams, TrajectoryError
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle, time_optimal_cycle


@pytest.fixture(scope="module")
def plans(robot):
    # unaligned on purpose (the events where the planners put them): the alignment has its own tests
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=None)
    fast = time_optimal_cycle(robot.kinematics, plan, robot.dynamics("exact", backend="closed_form"), time_step=None)
    return plan, fast


def test_torque_limited_cycle_respects_and_touches_the_motor_limit(robot, plans):
    plan, fast = plans
    limit = robot.params.motor_torque_limit
    N = robot.params.gear_ratio
    ref = fast.sample(5e-5)
    pin_dyn = robot.dynamics("exact", backend="pinocchio")  # Pinocchio: independent of the closed form toppra used
    models = {m: pin_dyn.with_payload(m) for m in np.unique(ref.payload)}
    tau = np.array([models[m].inverse_dynamics(q, qd, qdd) for q, qd, qdd, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
    peak = np.abs(tau).max() / N
    assert peak <= limit * (1 + 1e-9)
    assert peak >= 0.97 * limit  # no slower than needed: an actuator is at its limit
    assert fast.duration < plan.duration


def test_release_velocity_is_the_planned_one(robot, plans):
    plan, fast = plans
    dt = 1e-4
    ref = fast.sample(dt)
    releases = [e for e in fast.events if e.kind == "release"]
    assert len(releases) == 3
    for e, rel in zip(releases, plan.releases):
        # the throw piece ends at the release with path speed |v_r| along the planned tangent
        k = int(np.floor(e.time / dt + 1e-9))
        v = ref.Xd[k, :3]
        a = ref.Xdd[k, :3]
        v_at_release = v + a * (e.time - ref.t[k])
        np.testing.assert_allclose(v_at_release, rel.velocity, rtol=0, atol=0.01 * np.linalg.norm(rel.velocity))


def test_time_optimal_plan_keeps_the_path(robot, plans):
    plan, fast = plans
    ref = fast.sample(2e-4)
    s = plan.cartesian(1e-4)
    # every re-timed TCP position lies on the S-curve's path (within the spline's error)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(s.X[:, :3]).query(ref.X[:, :3])
    assert d.max() < 2e-3


def test_torque_limit_below_gravity_is_infeasible(robot):
    weak = dataclasses.replace(T3KRParams(), motor_torque_limit=5.0)
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)))
    with pytest.raises(TrajectoryError, match="toppra found no torque-feasible timing"):
        time_optimal_cycle(robot.kinematics, plan, robot.dynamics("exact", backend="closed_form"), params=weak)


@pytest.mark.parametrize("bad", [0.0, -4e-4, float("nan"), "4e-4"])
def test_bad_time_step_is_refused(robot, plans, bad):
    plan, _ = plans
    with pytest.raises(TrajectoryError, match=r"time_step = .* expected a control period > 0"):
        time_optimal_cycle(robot.kinematics, plan, robot.dynamics("exact", backend="closed_form"), time_step=bad)


def test_unaligned_plan_needs_an_explicit_sampling_period(robot, plans):
    _, fast = plans
    with pytest.raises(TrajectoryError, match="no time_step to default to"):
        fast.sample()


def test_tcp_caps_bind_and_cost_time(robot, plans):
    # toppra under the S-curve's own per-axis TCP caps (velocity, acceleration) besides the torque,
    # checked on a 50 µs grid (finer than toppra's): the velocity cap holds; the acceleration cap
    # holds at toppra's gridpoints and its overshoot between them shrinks with the grid density;
    # the cycle lies between the torque-only re-timing (fewer limits) and the S-curve (same caps,
    # plus a jerk cap and a fixed timing law)
    plan, fast = plans
    caps = plan.spec.limits
    dyn = robot.dynamics("exact", backend="closed_form")
    over = {}
    for density in (2000, 8000):
        capped = time_optimal_cycle(robot.kinematics, plan, dyn, tcp_limits=caps, gridpoints_per_second=density)
        ref = capped.sample(5e-5)
        assert np.abs(ref.Xd[:, :3]).max() <= caps.velocity * (1 + 1e-6)
        over[density] = np.abs(ref.Xdd[:, :3]).max() / caps.acceleration - 1
        assert fast.duration < capped.duration < plan.duration
    assert over[8000] < 0.5 * over[2000] and over[8000] < 0.05  # measured: 12 % -> 2.5 %
    free = fast.sample(5e-5)
    assert np.abs(free.Xdd[:, :3]).max() > 2 * caps.acceleration  # without the caps they are broken by far
