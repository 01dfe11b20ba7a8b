"""Throws the gripper's timing does not move: the tool follows each object's free-flight arc around its release.

References: the arc's closed form (constant gravity, the plan's release state at its middle), ``fly`` of the tool's
state at shifted instants (a zero-acceleration release moves the landing by ~(9.81 m/s²) s T_f per second of shift,
the arc by rounding), the same plan's run with an ideal gripper, and each planner's own release states.
"""

import dataclasses
import pickle
import warnings

import numpy as np
import pytest

from t3kr_pin import PlantParams, T3KRParams
from t3kr_pin.errors import PlanningError, ScenarioError, TrajectoryError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_with
from t3kr_pin.experiments.run import run
from t3kr_pin.params import FeedbackBudget
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle
from t3kr_pin.trajectories.ballistic import fly
from t3kr_pin.trajectories.cycle import FreeFlight
from t3kr_pin.trajectories.scurve import plan_segment

TC = PlantParams().control_period
G3 = np.array([0.0, 0.0, -9.81])
H = 2e-5  # the fine grid [s] the plans are sampled on here


@pytest.fixture(scope="module")
def kin():
    return T3KRKinematics(T3KRParams())


def _scenario(name="scenario2", **changes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dataclasses.replace(load_scenario(name), **changes)


def _shift_misses(plan, target, shifts):
    """Per release, the landing miss [m] of an object leaving with the tool's state ``shift`` [s] after the planned
    instant (``plan.releases``' time: the commanded one plus the lead)."""
    cs = plan.cartesian(H)
    X, Xd = cs.X, cs.Xd
    out = []
    for t_r in _planned_times(plan):
        out.append([fly(X[int(round((t_r + s) / H)), :3], Xd[int(round((t_r + s) / H)), :3], target).miss for s in shifts])
    return np.array(out)


def _planned_times(plan):
    lead = plan.spec.release_lead if hasattr(plan, "spec") else 0.0
    return [e.time + round(lead / TC) * TC for e in plan.events if e.kind == "release"]


def test_the_arc_is_free_flight_through_the_planned_release(kin):
    w = 3e-3
    plan = plan_cycle(kin, CycleSpec(limits=Limits.at(9.0), ballistic_window=w))
    arcs = [p for p in plan.pieces if isinstance(p, FreeFlight)]
    assert len(arcs) == 3 and all(abs(a.duration - 2 * 8 * TC) < 1e-12 for a in arcs)  # 3 ms is 7.5 periods: rounded up
    cs = plan.cartesian(H)
    for t_r, rel in zip(_planned_times(plan), plan.releases):
        i = int(round(t_r / H))
        np.testing.assert_allclose(cs.X[i, :3], rel.point, atol=1e-12)
        np.testing.assert_allclose(cs.Xd[i, :3], rel.velocity, atol=1e-12)
        win = slice(int(round((t_r - w) / H)), int(round((t_r + w) / H)) + 1)
        np.testing.assert_allclose(cs.Xdd[win, :3], np.tile(G3, (win.stop - win.start, 1)), atol=1e-9)
        # the arc's closed form: p(t_r + s) = p_r + v_r s + g s^2 / 2
        s = cs.t[win] - t_r
        np.testing.assert_allclose(cs.X[win, :3], rel.point + np.outer(s, rel.velocity) + 0.5 * np.outer(s**2, G3), atol=1e-12)
    # the segments join it continuously in position, velocity and acceleration (ruckig's boundary states)
    for k in range(len(plan.pieces) - 1):
        t_end = plan.start_times[k + 1]
        a, b = int(round(t_end / H)) - 1, int(round(t_end / H)) + 1
        assert np.abs(cs.Xdd[b, :3] - cs.Xdd[a, :3]).max() < 2 * H * plan.spec.limits.jerk * 1.0001


def test_a_release_on_the_arc_lands_the_same_when_early_or_late(kin):
    """First-order insensitivity: the landing change per ms of release shift, against the paper's zero-acceleration
    release (whose change is ~g T_f per second of shift: 9.81 m/s^2 x ~0.3 s ~ 3 mm per ms)."""
    shifts = np.array([-1e-3, -TC, TC, 1e-3])
    target = np.asarray(CycleSpec().target)
    flat = _shift_misses(plan_cycle(kin, CycleSpec(limits=Limits.at(9.0))), target, shifts)
    arc = _shift_misses(plan_cycle(kin, CycleSpec(limits=Limits.at(9.0), ballistic_window=2e-3)), target, shifts)
    per_ms_flat = flat[:, [0, 3]].max(axis=1) / 1.0  # [m per ms]
    per_ms_arc = arc[:, [0, 3]].max(axis=1)
    assert np.all(per_ms_flat > 1.5e-3)  # measured 2.1-5.3 mm per ms on the 9 G cycle's three throws
    assert np.all(per_ms_arc < 1e-9)  # the arc is the object's own parabola (fly integrates it to ~1e-12 m)
    assert np.all(flat[:, [1, 2]].max(axis=1) > 0.5e-3)  # one control sample: ~1-2 mm (the 1.0-1.6 mm)


def test_the_lead_commands_the_release_early_and_the_payload_follows(kin):
    lead = 2e-3
    base = plan_cycle(kin, CycleSpec(limits=Limits.at(9.0), ballistic_window=3e-3))
    led = plan_cycle(kin, CycleSpec(limits=Limits.at(9.0), ballistic_window=3e-3, release_lead=lead))
    assert led.duration == base.duration
    for a, b in zip((e for e in base.events if e.kind == "release"), (e for e in led.events if e.kind == "release")):
        assert b.time == pytest.approx(a.time - lead, abs=1e-12)
        assert led.payload_at(b.time - TC)[0] == b.mass and led.payload_at(b.time)[0] == 0.0
    # a lead of 0.5 periods rounds to the nearest whole one
    half = plan_cycle(kin, CycleSpec(limits=Limits.at(9.0), release_lead=0.7 * TC))
    flat = plan_cycle(kin, CycleSpec(limits=Limits.at(9.0)))
    assert [e.time for e in half.events if e.kind == "release"] == pytest.approx(
        [e.time - TC for e in flat.events if e.kind == "release"], abs=1e-12)


def test_a_segment_with_boundary_accelerations_pickles_and_keeps_them():
    seg = plan_segment([0, 0, -0.8], [0, 0, 0], [0.1, 0, -0.75], [1.0, 0, 1.5], Limits.at(9.0), TC, end_acceleration=G3)
    back = pickle.loads(pickle.dumps(seg))
    assert back.duration == seg.duration
    for t in (0.0, seg.duration / 2, seg.duration):
        np.testing.assert_allclose(np.concatenate(back.sample(t)), np.concatenate(seg.sample(t)), atol=1e-14)
    np.testing.assert_allclose(seg.sample(seg.duration)[2][0], G3, atol=1e-9)


def test_toppra_keeps_the_arcs_and_casadi_optimises_around_them():
    sc = _scenario(ballistic_window=2e-3, release_lead=TC)
    for method, limits in (("toppra", "same"), ("casadi", "torque")):
        plan, ref = plan_with(sc, method, limits, budget=FeedbackBudget(torque_reserve=0.2, intervals=8))
        flights = [p for p in plan.pieces if p.kind == "flight"]
        assert len(flights) == 3 and all(abs(p.duration - 4e-3) < 1e-12 for p in flights)
        fine = plan.sample(H)
        rel_events = [e for e in plan.events if e.kind == "release"]
        for e, rel in zip(rel_events, plan.releases):
            t_r = e.time + TC  # the lead
            i = int(round(t_r / H))
            np.testing.assert_allclose(fine.X[i, :3], rel.point, atol=1e-9)
            np.testing.assert_allclose(fine.Xd[i, :3], rel.velocity, atol=1e-8)
            win = slice(int(round((t_r - 1.9e-3) / H)), int(round((t_r + 1.9e-3) / H)))
            np.testing.assert_allclose(fine.Xdd[win, :3], np.tile(G3, (win.stop - win.start, 1)), atol=1e-6)
            # the planned release lands on the target, and so does one a millisecond off it
            for s in (-1e-3, 0.0, 1e-3):
                j = int(round((t_r + s) / H))
                assert fly(fine.X[j, :3], fine.Xd[j, :3], sc.target).miss < 1e-6
        assert ref.payload[int(round(rel_events[0].time / TC)) - 1] > 0 and ref.payload[int(round(rel_events[0].time / TC))] == 0


def test_in_the_plant_a_late_and_jittery_gripper_costs_the_arc_nothing():
    """The same S-curve cycle run with an ideal gripper and with one 2 ms late +- 1 ms (the lead compensating the mean):
    the arc's landings move by the tracking error's change only, the zero-acceleration release's by millimetres (the
    issue's goal: at least 5x closer)."""
    gripper = dict(release_delay=2e-3, release_jitter=1e-3)
    moved = {}
    for w in (0.0, 4e-3):
        ideal = _scenario(ballistic_window=w, release_lead=2e-3)
        real = dataclasses.replace(ideal, plant=dataclasses.replace(ideal.plant, **gripper))
        a, b = run(ideal, "erise+b"), run(real, "erise+b")
        assert not a.failed and not b.failed
        moved[w] = max(np.linalg.norm(ta.simulated_landing - tb.simulated_landing) for ta, tb in zip(a.throws, b.throws))
    # measured 0.17-0.43 mm: what moves is the tracking error's velocity (7-12 mm/s at these releases) over the few ms
    # the timing shifts the leaving instant by; the zero-acceleration release's 4.5-7.2 mm is g x (the timing error) x T_f
    assert moved[4e-3] < 1e-3
    assert moved[0.0] > 3e-3
    assert moved[0.0] > 5 * moved[4e-3]


def test_what_cannot_hold_an_arc_is_refused(kin):
    with pytest.raises(TrajectoryError, match="below gravity"):
        plan_cycle(kin, CycleSpec(limits=Limits(acceleration=5.0, jerk=500.0), ballistic_window=2e-3))
    with pytest.raises(TrajectoryError, match="release_lead"):
        CycleSpec(release_lead=0.2)
    sc = _scenario(ballistic_window=2e-3)
    with pytest.raises((TrajectoryError, ScenarioError, PlanningError), match="free-flight arc"):
        plan_with(sc, "toppra", "same", budget=FeedbackBudget(release_acceleration=40.0))
    with pytest.raises((TrajectoryError, ScenarioError, PlanningError), match="even number"):
        plan_with(sc, "casadi", "torque", budget=FeedbackBudget(intervals=9))


def test_another_robots_s_curve_throws_on_the_arc_too():
    """The spatial Delta's S-curve cycle with ±2 ms arcs and a one-period lead: gravity over each arc in its reference,
    the planned release at the arc's middle, and the landing from the reference's states a millisecond off it."""
    sc = _scenario("delta", ballistic_window=2e-3, release_lead=TC)
    plan, ref = sc.kind.cycle(sc, None)
    assert plan.release_lead == pytest.approx(TC)
    flat, _ = _scenario("delta").kind.cycle(_scenario("delta"), None)
    for e, rel, rel0 in zip((e for e in plan.events if e.kind == "release"), plan.releases, flat.releases):
        k = int(round(rel.time / TC))
        assert rel.time == pytest.approx(e.time + TC)
        np.testing.assert_allclose(rel.point, rel0.point, atol=1e-9)  # the task's release point and velocity
        np.testing.assert_allclose(rel.velocity, rel0.velocity, atol=1e-9)
        np.testing.assert_allclose(ref.Xdd[k - 5:k + 6, :3], np.tile(G3, (11, 1)), atol=1e-9)
        for j in (k - 2, k + 3):  # 0.8 ms early, 1.2 ms late: on the same parabola
            assert fly(ref.X[j, :3], ref.Xd[j, :3], sc.target, gravity=sc.kind.gravity(sc, None)).miss < 1e-7
        assert ref.payload[int(round(e.time / TC)) - 1] > 0 and ref.payload[int(round(e.time / TC))] == 0
    with pytest.raises(PlanningError, match="free-flight arcs"):
        plan_with(sc, "toppra", "torque")


def test_the_lead_derives_from_the_gripper_delay_and_check_says_so(tmp_path, capsys):
    from t3kr_pin.cli import main
    from t3kr_pin.experiments import load_scenario

    path = tmp_path / "s.toml"
    path.write_text("[motion]\nballistic_window = 0.003\n[plant]\nrelease_delay = 0.002\n")
    sc = load_scenario(str(path))
    assert sc.release_lead == 0.002 and sc.ballistic_window == 0.003
    assert main(["check", str(path)]) == 0
    assert "derived motion.release_lead = 0.002: the gripper's mean delay" in capsys.readouterr().out
    path.write_text("[motion]\nrelease_lead = 0.0\n[plant]\nrelease_delay = 0.002\n")  # asked for: not derived
    assert load_scenario(str(path)).release_lead == 0.0
