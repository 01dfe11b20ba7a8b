"""Pick-and-throw planning: S-curve limits, continuity, release accuracy, joint references, bad input."""

import numpy as np
import pytest

from t3kr_pin import TrajectoryError, WorkspaceError
from t3kr_pin.trajectories import CycleSpec, Limits, fly, joint_reference, plan_cycle, plan_segment, release_velocity
from t3kr_pin.trajectories.ballistic import release_velocity as rv
from t3kr_pin.trajectories.release import trajectory_extrema
from t3kr_pin.trajectories.scurve import plan_segment as ps

DT = 4e-4


@pytest.fixture(scope="module", params=[4.2, 9.0], ids=["4.2G", "9G"])
def plan(request, robot):
    return plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(request.param)))


def test_segment_respects_limits_and_boundary_states():
    lim = Limits.at(4.2)
    seg = plan_segment([0, 0, -0.74], [0, 0, 0], [0.2, -0.1, -0.70], [2.0, -0.5, 1.0], lim)
    t = np.linspace(0, seg.duration, 4001)
    p, v, a = seg.sample(t)
    np.testing.assert_allclose(p[0], [0, 0, -0.74], atol=1e-12)
    np.testing.assert_allclose(p[-1], [0.2, -0.1, -0.70], atol=1e-9)
    np.testing.assert_allclose(v[-1], [2.0, -0.5, 1.0], atol=1e-9)
    assert np.abs(v).max() <= lim.velocity * (1 + 1e-9)
    assert np.abs(a).max() <= lim.acceleration * (1 + 1e-9)
    jerk = np.diff(a, axis=0) / np.diff(t)[:, None]
    assert np.abs(jerk).max() <= lim.jerk * (1 + 1e-6)
    # velocity is the derivative of position (trapezoid rule error ~ dt^2 * jerk)
    np.testing.assert_allclose(np.diff(p, axis=0), 0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], atol=1e-9)


def test_cycle_is_continuous_and_within_limits(plan):
    lim = plan.spec.limits
    s = plan.cartesian(DT)
    assert np.abs(s.Xd[:, :3]).max() <= lim.velocity * (1 + 1e-9)
    assert np.linalg.norm(s.Xdd[:, :3], axis=1).max() <= lim.acceleration_norm * (1 + 1e-9)
    # continuity of position, velocity and acceleration: no jump larger than one step's worth
    assert np.abs(np.diff(s.X, axis=0)).max() <= lim.velocity * DT * (1 + 1e-6)
    assert np.abs(np.diff(s.Xd, axis=0)).max() <= lim.acceleration * DT * (1 + 1e-6)
    assert np.abs(np.diff(s.Xdd, axis=0)).max() <= lim.jerk * DT * (1 + 1e-6)
    assert np.all(s.X[:, 3] == 0.0)  # psi stays 0
    np.testing.assert_allclose(s.X[0, :3], plan.spec.home)
    np.testing.assert_allclose(s.X[-1, :3], plan.spec.home, atol=1e-9)


def test_each_release_lands_on_the_target(plan):
    for rel in plan.releases:
        flight = fly(rel.point, rel.velocity, plan.spec.target)
        assert flight.miss < 1e-3
        assert abs(flight.time_of_flight - rel.flight_time) < 1e-6


def test_release_states_are_where_the_plan_is_at_the_release_times(plan):
    s = plan.cartesian(DT)
    for t_rel, rel in zip(plan.release_times, plan.releases):
        k = int(round(t_rel / DT))
        # the plan passes the release state; at sample granularity the TCP is within v*dt of it
        assert np.linalg.norm(s.X[k, :3] - rel.point) < 3.0 * 1.8 * DT
    # payload: carried between pick and release only
    for e in plan.events:
        before, after = plan.payload_at(e.time - 1e-6)[0], plan.payload_at(e.time + 1e-6)[0]
        if e.kind == "pick":
            assert before == 0.0 and after == e.mass
        else:
            assert before == e.mass and after == 0.0


def test_release_is_locally_time_optimal(robot):
    # no feasible neighbour of the optimum (release point, flight time) is faster
    spec = CycleSpec(limits=Limits.at(4.2))
    plan = plan_cycle(robot.kinematics, spec)
    rel = plan.releases[0]
    P, N = np.array(spec.picks[0]), np.array(spec.picks[1])
    w = 1e-3  # the planner's tie-break weight on the release speed [s per m/s]
    best = rel.throw_duration + rel.brake_duration + w * np.linalg.norm(rel.velocity)
    rng = np.random.default_rng(30)
    lo, hi = robot.kinematics.workspace_box()
    checked = 0
    for _ in range(60):
        Pr = rel.point + rng.normal(0, 0.01, 3)
        T = rel.flight_time + rng.normal(0, 0.01)
        if np.any(Pr < lo[:3]) or np.any(Pr > hi[:3]):
            continue
        v = release_velocity(Pr, spec.target, T)
        if np.abs(v).max() > spec.limits.velocity * 0.999 or v @ (Pr - P) <= 0:
            continue
        s1, s2 = ps(P, np.zeros(3), Pr, v, spec.limits), ps(Pr, v, N, np.zeros(3), spec.limits)
        ext = [e for seg in (s1, s2) for e in trajectory_extrema(seg._traj)]
        margin = [0.1, 0.1, 0.05]  # the planner's path box: CycleSpec.path_margin, half of it in z
        if any(e[0] < lo[k % 3] - margin[k % 3] or e[1] > hi[k % 3] + margin[k % 3] for k, e in enumerate(ext)):
            continue
        assert s1.duration + s2.duration + w * np.linalg.norm(v) >= best - 1e-4  # within 0.1 ms
        checked += 1
    assert checked > 10


def test_joint_reference_is_consistent(robot, plan):
    s = plan.cartesian(DT)
    ref = joint_reference(robot.kinematics, s, plan.events)
    # FK of q_d gives back the Cartesian plan
    for k in range(0, len(ref), 97):
        np.testing.assert_allclose(robot.forward_kinematics(ref.q[k]), s.X[k], atol=1e-11)
    # finite differences (central, interior): q̇_d ≈ dq_d/dt, q̈_d ≈ dq̇_d/dt; S-curve jerk is bounded,
    # so the O(dt²) error is below ~jerk_q * dt² with jerk_q ~ 1e4 rad/s³
    fd_v = (ref.q[2:] - ref.q[:-2]) / (2 * DT)
    np.testing.assert_allclose(fd_v, ref.qd[1:-1], atol=5e-3)
    fd_a = (ref.qd[2:] - ref.qd[:-2]) / (2 * DT)
    assert np.median(np.abs(fd_a - ref.qdd[1:-1])) < 1e-2
    assert np.abs(fd_a - ref.qdd[1:-1]).max() < 0.02 * np.abs(ref.qdd).max()


def test_pick_outside_the_workspace(robot):
    spec = CycleSpec(picks=((0.0, 0.0, -0.80), (0.35, 0.0, -0.80)), masses=(0.05, 0.1))
    with pytest.raises(WorkspaceError, match=r"pick P2 = \[ ?0\.35 .* is outside the workspace box"):
        plan_cycle(robot.kinematics, spec)
    spec = CycleSpec(picks=((1.5, 0.0, -0.80),), masses=(0.05,))
    with pytest.raises(WorkspaceError, match=r"pick P1: chain \d"):
        plan_cycle(robot.kinematics, spec)


def test_target_out_of_range_gives_the_farthest_reachable_distance(robot):
    spec = CycleSpec(target=(3.0, 0.0, -0.80), picks=((0.0, 0.0, -0.8),), masses=(0.1,), limits=Limits.at(4.2))
    with pytest.raises(TrajectoryError, match=r"farthest reachable at 3\.0 m/s per axis is at most about 2\.\d+ m"):
        plan_cycle(robot.kinematics, spec)


def test_contradictory_or_bad_limits():
    with pytest.raises(TrajectoryError, match=r"Limits.velocity = -1"):
        Limits(velocity=-1.0)
    with pytest.raises(TrajectoryError, match=r"Limits.jerk = nan"):
        Limits(jerk=float("nan"))
    with pytest.raises(TrajectoryError, match=r"end_velocity .* exceeds the velocity limit 1.0 m/s"):
        plan_segment([0, 0, -0.7], [0, 0, 0], [0.1, 0, -0.7], [2.0, 0, 0], Limits(velocity=1.0))
    with pytest.raises(TrajectoryError, match="one mass per pick"):
        CycleSpec(masses=(0.1,))
    with pytest.raises(TrajectoryError, match="flight_time"):
        rv([0, 0, 0], [1, 0, 0], 0.0)


def test_joint_reference_refuses_an_ill_conditioned_stretch():
    # with the limit lowered to 42 (home and picks: 35.9-39.3) the default cycle passes poses above it
    # (46.1): refused, naming the worst sample's cond(J), which np.linalg.cond over every sample finds
    import dataclasses
    import re

    from t3kr_pin import T3KR, T3KRParams

    strict = T3KR.from_params(dataclasses.replace(T3KRParams(), max_condition_number=42.0))
    plan = plan_cycle(strict.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=DT)
    s = plan.cartesian(DT)
    cond = np.linalg.cond(strict.kinematics.jacobian(strict.kinematics.inverse_kinematics(s.X), s.X))
    assert cond.max() > 42
    with pytest.raises(WorkspaceError, match=r"reference at t = .* s: cond\(J\) = .* > 42") as err:
        joint_reference(strict.kinematics, s, plan.events)
    reported = float(re.search(r"cond\(J\) = ([0-9.]+)", str(err.value)).group(1))
    assert reported == pytest.approx(cond.max(), abs=0.06)
