"""Every planner puts picks and releases on the control grid, so the sampled reference throws onto the target.

The simulator changes the payload at a sample. The landing is computed here from the sampled
reference's own joint state (forward kinematics and ``J q̇`` of the sampled ``q, q̇``) by the
adaptive RK45 flight of :func:`fly`, independent of the planner's closed-form release velocity.
0.1 mm is the issue's bound; on the grid the release state is the planned one to rounding, so
the measured misses are ~1e-9 mm and the bound has a margin of 1e5.
"""

import numpy as np
import pytest

from t3kr_pin import SimulationError
from t3kr_pin.control import make_controller
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.run import plan_scenario
from t3kr_pin.params import PlantParams, T3KRParams
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import fly, time_optimal_cycle
from t3kr_pin.trajectories.casadi_cycle import minimum_time_cycle

T = PlantParams().control_period
NOMINAL = PlantParams().nominal()
MISS_BOUND = 1e-4  # [m]


@pytest.fixture(scope="module", params=["scenario1", "scenario2"])
def scenario(request):
    return load_scenario(request.param)


@pytest.fixture(scope="module")
def planned(robot, scenario):
    """The three planners' references for the scenario, sampled at the control period, and the toppra plans."""
    plan, scurve = plan_scenario(scenario)
    dyn = robot.dynamics("exact", backend="closed_form")
    fastest = time_optimal_cycle(robot.kinematics, plan, dyn, time_step=None)
    aligned = time_optimal_cycle(robot.kinematics, plan, dyn, time_step=T)
    casadi = minimum_time_cycle(robot.kinematics, plan, dyn, warm_start=fastest, intervals=12, time_step=T)
    refs = {"scurve": scurve, "toppra": aligned.sample(), "casadi": casadi.sample()}
    return refs, fastest, aligned


def _landings(robot, ref, target):
    """Miss [m] of each release of ``ref``, thrown with the sampled state at its release sample."""
    misses = []
    for e in (e for e in ref.events if e.kind == "release"):
        k = int(round(e.time / T))
        q, qd = ref.q[k], ref.qd[k]
        X = robot.kinematics.forward_kinematics(q)
        J = robot.kinematics.jacobian(q[None], X[None])[0]
        misses.append(fly(X[:3], (J @ qd)[:3], target).miss)
    return np.array(misses)


@pytest.mark.parametrize("planner", ["scurve", "toppra", "casadi"])
def test_events_fall_on_the_control_grid(planned, planner):
    ref = planned[0][planner]
    assert [e.kind for e in ref.events].count("release") == 3
    for e in ref.events:
        assert abs(e.time / T - round(e.time / T)) < 1e-9, (e.kind, e.index, e.time / T)


@pytest.mark.parametrize("planner", ["scurve", "toppra", "casadi"])
def test_sampled_reference_lands_on_the_target(robot, scenario, planned, planner):
    misses = _landings(robot, planned[0][planner], np.asarray(scenario.target))
    assert misses.size == 3
    assert misses.max() < MISS_BOUND, misses


def test_unaligned_toppra_plan_misses_and_is_refused_by_the_simulator(robot, scenario, planned):
    # the failure this alignment removes: toppra's own timings put releases between samples
    _, fastest, aligned = planned
    ref = fastest.sample(T)
    assert _landings(robot, ref, np.asarray(scenario.target)).max() > 1e-3  # > 1 mm
    with pytest.raises(SimulationError, match=r"(pick|release) of object \d at t = .* is not on a sample .* time_step = 0.0004"):
        simulate(Plant.of(T3KRParams(), NOMINAL), ref, make_controller("pd", dof=4))
    # what the alignment costs: < 2 control periods of dwell per throw, torque peak unchanged
    pad = aligned.duration - fastest.duration
    assert pad == pytest.approx(aligned.alignment_padding, abs=1e-12)
    assert 0.0 <= pad < 2 * T * 3
    assert aligned.peak_torque == fastest.peak_torque


def test_closely_tracked_run_lands_on_the_target(robot, scenario, planned):
    # The exact plant without perturbation, driven along the S-curve by computed torque of the exact
    # model told the payload: the true TCP state at each release sample lands within the bound. The
    # torque is held over each 0.4 ms period while the reference's acceleration ramps (zero-order
    # hold); CT's default 60 rad/s leaves that as a 2 mm/s velocity error at release (1.4 mm miss at
    # 4.2 G), at 400 rad/s (omega*T = 0.16) the misses measured 0.015 mm (4.2 G) and 0.053 mm (9 G).
    # (toppra's bang-bang cycle is not tracked this closely at 0.4 ms: its acceleration jumps fall
    # between samples; see the README's planning section.)
    ref = planned[0]["scurve"]
    wn = 400.0  # [rad/s]
    ct = make_controller("ct", robot.dynamics("exact", backend="closed_form"), kp=wn**2, kd=2 * wn)
    res = simulate(Plant.of(T3KRParams(), NOMINAL), ref, ct, inform_payload=True)
    assert res.metrics().saturations == 0
    assert len(res.releases) == 3
    target = np.asarray(scenario.target)
    misses = [fly(r.X[:3], r.Xd[:3], target).miss for r in res.releases]
    assert max(misses) < MISS_BOUND, misses
    for r, e in zip(res.releases, (e for e in ref.events if e.kind == "release")):
        assert r.time == pytest.approx(e.time, abs=1e-12)


def test_massless_objects_are_still_thrown(robot, scenario):
    # releases come from the reference's events, not from a drop of the payload (there is none here)
    _, ref = plan_scenario(scenario.replace(masses=(0.0, 0.0, 0.0)))
    res = simulate(Plant.of(T3KRParams(), NOMINAL), ref, make_controller("ct", robot.dynamics("exact", backend="closed_form")))
    assert [r.time for r in res.releases] == pytest.approx([e.time for e in ref.events if e.kind == "release"], abs=1e-12)
    assert [r.mass for r in res.releases] == [0.0, 0.0, 0.0]
