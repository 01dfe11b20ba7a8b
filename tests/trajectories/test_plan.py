"""One Plan interface: every planner returns a Plan (duration, events, limits, sample(dt)) whose events
lie on the 0.4 ms control grid unless told otherwise, and the registry dispatches the planners."""

import numpy as np
import pytest

from t3kr_pin.errors import ScenarioError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import METHODS, PLANNERS, plan_with
from t3kr_pin.params import FeedbackBudget
from t3kr_pin.trajectories import (
    CONTROL_PERIOD,
    CycleSpec,
    Limits,
    OptimalCyclePlan,
    Plan,
    TimeOptimalPlan,
    plan_cycle,
    time_optimal_cycle,
)


def _on_grid(times, T):
    k = np.asarray(times) / T
    return np.abs(k - np.round(k)).max() < 1e-6


@pytest.fixture(scope="module")
def default_plans(robot):
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)))  # no time_step given
    fast = time_optimal_cycle(robot.kinematics, plan, robot.dynamics("exact"))
    return plan, fast


def test_every_planner_returns_a_plan_aligned_by_default(default_plans):
    plan, fast = default_plans
    assert issubclass(OptimalCyclePlan, Plan)
    for p in (plan, fast):
        assert isinstance(p, Plan) and p.time_step == CONTROL_PERIOD == 4e-4
        assert _on_grid([e.time for e in p.events], CONTROL_PERIOD)
        ref = p.sample()  # the default period is the plan's own grid
        assert ref.dt == pytest.approx(CONTROL_PERIOD) and ref.t[-1] >= p.duration - 1e-12
        # each release is a sample at which the reference's payload drops
        for e in (e for e in p.events if e.kind == "release"):
            k = int(round(e.time / CONTROL_PERIOD))
            assert ref.payload[k - 1] == e.mass and ref.payload[k] == 0.0


def test_plans_name_the_limits_they_held(robot, default_plans):
    plan, fast = default_plans
    lim = plan.spec.limits
    assert plan.limits["tcp_jerk_per_axis_m_s3"] == lim.jerk and plan.limits["tcp_velocity_per_axis_m_s"] == lim.velocity
    assert fast.limits["motor_torque_nm"] == robot.params.motor_torque_limit
    assert "tcp_jerk_per_axis_m_s3" not in fast.limits  # toppra cannot hold it, and does not claim to
    assert isinstance(fast, TimeOptimalPlan)


def test_the_registry_dispatches_and_refuses_by_name():
    assert METHODS == tuple(PLANNERS) == ("scurve", "toppra", "casadi")
    sc = load_scenario("scenario1")
    plan, ref = plan_with(sc, "scurve", budget=FeedbackBudget(0.0))
    assert _on_grid([e.time for e in plan.events], sc.plant.control_period) and len(ref) == len(plan.sample())
    with pytest.raises(ScenarioError, match=r"planning method 'rrt'; expected one of scurve, toppra, casadi"):
        plan_with(sc, "rrt")
    with pytest.raises(ScenarioError, match=r"toppra cannot hold the S-curve's jerk cap .* use limits 'same' or 'torque', or method 'scurve' or 'casadi'"):
        plan_with(sc, "toppra", "same-jerk")


@pytest.mark.parametrize("method", sorted(PLANNERS))
def test_the_plan_contract_holds_for_every_registered_planner(method):
    """Whatever the planner, plan_with returns a Plan whose events lie on the scenario's control grid, whose
    sampled reference drops each release's mass at that sample, and whose release states fly onto the
    target (the ballistic closed form, independent of the planner) to within a millimetre."""
    from t3kr_pin.trajectories import fly

    sc = load_scenario("scenario1")
    T = sc.plant.control_period
    plan, ref = plan_with(sc, method, "same")
    assert isinstance(plan, Plan) and plan.duration > 0 and len(ref) == len(plan.sample(T))
    assert _on_grid([e.time for e in plan.events], T)
    releases = [e for e in plan.events if e.kind == "release"]
    assert [e.mass for e in releases] == list(sc.masses)
    for e in releases:
        k = int(round(e.time / T))
        assert ref.payload[k - 1] == e.mass and ref.payload[k] == 0.0
        landing = fly(ref.X[k, :3], ref.Xd[k, :3], sc.target)
        assert landing.miss < 1e-3, (method, e.time, landing.miss)
