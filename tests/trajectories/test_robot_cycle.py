"""Pick-and-throw cycles for any robot with a tool frame: the project's spatial Delta throws.

References: the ballistic closed form (each release's sampled tool state must fly onto the target), the
compiled forward kinematics of the joint reference (the tool's path and velocity), the control grid, central
differences of the joint rates, and a computed-torque run on the exact plant."""

import warnings

import numpy as np
import pytest

from t3kr_pin import PlantParams, load_robot
from t3kr_pin.control import make_controller
from t3kr_pin.errors import PlanningError
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import ThrowTask, fly, plan_robot_cycle

T = 4e-4


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its idle rod spins are announced
        return load_robot("delta")


def _task(robot, **kw):
    h = robot.dynamics().points(robot.home[None, :])[0][0]
    base = dict(picks=(tuple(h + [0.05, 0.0, -0.03]), tuple(h + [-0.05, 0.02, -0.03])),
                releases=(tuple(h + [0.03, 0.03, 0.03]),) * 2, target=(0.6, 0.0, -0.8), masses=(0.05, 0.1), flight_time=0.3)
    base.update(kw)
    return ThrowTask(**base)


@pytest.fixture(scope="module")
def plan(delta):
    return plan_robot_cycle(delta, _task(delta), time_step=T)


def test_each_release_flies_onto_the_target_from_its_sample(plan):
    ref = plan.sample()
    releases = [e for e in plan.events if e.kind == "release"]
    assert [e.kind for e in plan.events] == ["pick", "release"] * 2 and [e.mass for e in releases] == [0.05, 0.1]
    for e, v in zip(releases, plan.release_velocities):
        k = int(round(e.time / T))
        assert abs(e.time / T - k) < 1e-9  # on the control grid
        assert ref.payload[k - 1] == e.mass and ref.payload[k] == 0.0
        np.testing.assert_allclose(ref.Xd[k], v, atol=1e-9)  # the joint rates give the planned tool velocity
        assert fly(ref.X[k], ref.Xd[k], plan.task.target).miss < 1e-9


def test_the_joint_reference_is_the_task_motion_within_its_caps(delta, plan):
    ref = plan.sample()
    X, Xd = delta.dynamics().points(ref.q, ref.qd)  # recomputed from the joints, independent of the planner's task samples
    np.testing.assert_allclose(X, ref.X, atol=1e-12)
    assert np.abs(Xd).max() <= plan.task.velocity * (1 + 1e-9) and np.abs(ref.Xdd).max() <= plan.task.acceleration * (1 + 1e-9)
    # the joint accelerations are the rates' derivative: central differences agree to 1e-3 of the peak but at the
    # jerk steps (a difference across one is off by about jerk x T / 2 in the task: ~1 % of the peak here)
    err = np.abs(np.gradient(ref.qd, T, axis=0)[1:-1] - ref.qdd[1:-1])
    peak = np.abs(ref.qdd).max()
    assert np.percentile(err, 95) < 1e-3 * peak and err.max() < 0.02 * peak
    picks = [e for e in plan.events if e.kind == "pick"]
    for e, p in zip(picks, plan.task.picks):
        k = int(round(e.time / T))
        np.testing.assert_allclose(ref.X[k], p, atol=1e-10)
        assert ref.payload[k] == e.mass


def test_computed_torque_on_the_exact_plant_throws_it(delta, plan):
    """Told the payload, no noise, no friction: CT follows to micrometres, and the objects land within 1 mm, the
    rest being the zero-order hold of a reference planned continuous (0.09 mm on the T3KR's own cycle)."""
    pp = PlantParams(coulomb_friction=0.0, viscous_friction=0.0, noise_std=0.0)
    res = simulate(Plant.of(delta.dynamics(), pp), plan.sample(), make_controller("ct", delta, kp=4e4, kd=400.0), inform_payload=True)
    assert not res.failed and res.metrics().rmse_x_mm < 0.01
    misses = [fly(r.X[:3], r.Xd[:3], plan.task.target).miss for r in res.releases]
    assert len(misses) == 2 and max(misses) < 1e-3


def test_what_a_robot_cannot_throw_is_refused(delta):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        five = load_robot("five_bar")
    with pytest.raises(PlanningError, match=r"five_bar moves its tool along \['x', 'y'\] only: without the vertical axis"):
        plan_robot_cycle(five, _task(delta))
    with pytest.raises(PlanningError, match=r"object 0's release velocity .* exceeds the tool's 2.0 m/s per axis"):
        plan_robot_cycle(delta, _task(delta, flight_time=0.1))
    with pytest.raises(PlanningError, match=r"2 picks, 1 releases, 2 masses"):
        plan_robot_cycle(delta, _task(delta, releases=((0.0, 0.0, -0.6),)))
    with pytest.raises(PlanningError, match=r"ThrowTask.jerk = 0.0; expected a finite number > 0"):
        plan_robot_cycle(delta, _task(delta, jerk=0.0))


def test_the_same_motion_carries_other_masses(plan):
    ref = plan.sample()
    np.testing.assert_array_equal(ref.with_masses(plan.task.masses).payload, ref.payload)  # the plan's own masses: itself
    other = ref.with_masses([0.2, 0.0])
    for e in plan.events:
        k = int(round(e.time / T))
        if e.kind == "pick":
            assert other.payload[k] == [0.2, 0.0][e.index]
        else:
            assert other.payload[k - 1] == [0.2, 0.0][e.index] and other.payload[k] == 0.0
    assert [e.mass for e in other.events] == [0.2, 0.2, 0.0, 0.0]
    np.testing.assert_array_equal(other.q, ref.q)
    from t3kr_pin.errors import TrajectoryError

    with pytest.raises(TrajectoryError, match=r"expected a finite mass >= 0 \[kg\] for each of the 2 objects"):
        ref.with_masses([0.1])
