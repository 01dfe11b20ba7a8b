"""toppra's torque-limited re-timing of a loaded chain's cycle (the shipped Delta scenario).

References: the S-curve cycle it re-times (same path, same release states), the chain's exact inverse dynamics
recomputed at every sample, ballistic flight of the sampled release states, and finite differences of the
sampled joint path.
"""

import warnings

import numpy as np
import pytest

from t3kr_pin import PlanningError
from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.experiments.planning import chain_torques, plan_with
from t3kr_pin.trajectories import fly, time_optimal_robot_cycle


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scenario("delta")
    return sc, plan_scenario(sc)


def test_toppra_retimes_the_delta_within_its_torque_and_keeps_the_throws(delta):
    sc, (scurve, sref) = delta
    robot = sc.load_robot()
    reserve = 0.2
    plan = time_optimal_robot_cycle(robot, scurve, torque_reserve=reserve)
    ref, dt = plan.sample(), plan.time_step
    limit = (1 - reserve) * robot.limits.joint_torque
    tau = chain_torques(robot, ref)  # the exact model at every sample, each with its payload
    assert np.abs(tau).max() <= limit * 1.001 and np.abs(tau).max() > 0.9 * limit  # binding, and held
    assert plan.duration < 0.5 * scurve.duration  # the Delta's 100 N m drives allow far more than its S-curve caps
    for e in plan.events:
        assert abs(e.time / dt - round(e.time / dt)) < 1e-9
    for new, old in zip(plan.releases, scurve.releases):  # the same release states, flown onto the target
        np.testing.assert_allclose(new.point, old.point, atol=1e-6)
        np.testing.assert_allclose(new.velocity, old.velocity, atol=1e-3 * np.linalg.norm(old.velocity))
        assert fly(new.point, new.velocity, np.array(sc.target)).miss < 1e-4
    # the sampled rates are the path's: central differences of q against qd, away from the rests' corners
    fd = (ref.q[2:] - ref.q[:-2]) / (2 * dt)
    scale = np.abs(ref.qd).max()
    assert np.median(np.abs(fd - ref.qd[1:-1]).max(axis=1)) < 1e-3 * scale
    picks = {e.index: e for e in plan.events if e.kind == "pick"}
    for e in (e for e in plan.events if e.kind == "release"):
        k0, k1 = int(round(picks[e.index].time / dt)), int(round(e.time / dt))
        assert np.all(ref.payload[k0:k1] == e.mass) and ref.payload[k1] == 0.0


def test_other_planners_and_limit_sets_are_refused_for_the_delta_in_one_line(delta):
    sc, _ = delta
    with pytest.raises(PlanningError, match=r"toppra holds robot 'delta''s torque and joint speed \('torque' limits\)"):
        plan_with(sc, "toppra", "same")
    plan, ref = plan_with(sc, "toppra", "torque")
    assert plan.duration < 0.5 * plan.scurve_duration
