"""The compiled minimum-time oracle and release search against ruckig, and exact trajectory extrema."""

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

import t3kr_pin.trajectories.release as rel
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle
from t3kr_pin.trajectories.cycle import release_boxes
from t3kr_pin.trajectories.release import RESTART_EDGES, SIMPLEX_EDGE, start_points, trajectory_extrema
from t3kr_pin.trajectories.release_search import problem_vector, search
from t3kr_pin.trajectories.scurve import plan_segment
from t3kr_pin.trajectories.segment_time import OK, segment_time

LIMITS = [Limits.at(4.2), Limits.at(9.0)]
HUGE = 1e3


def _ruckig(p0, v0, pf, vf, lim):
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(p0), list(v0), [0.0] * 3
    inp.target_position, inp.target_velocity, inp.target_acceleration = list(pf), list(vf), [0.0] * 3
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim.velocity] * 3, [lim.acceleration] * 3, [lim.jerk] * 3
    traj = Trajectory(3)
    Ruckig(3).calculate(inp, traj)
    return traj


def _oracle_extrema(p0, v0, pf, vf, lim):
    """Per-axis (min, max) from segment_time: a box far below on one side reads the other side exactly."""
    V, A, J = lim.velocity, lim.acceleration, lim.jerk
    out = []
    for k in range(3):
        ref = min(p0[k], pf[k]) - 1.0
        lo_box, hi_box = np.full(3, -HUGE), np.full(3, HUGE)
        hi_box[k] = ref  # excursion above = max - ref
        _, above, st1 = segment_time(p0, v0, pf, vf, V, A, J, lo_box, hi_box)
        lo_box, hi_box = np.full(3, -HUGE), np.full(3, HUGE)
        lo_box[k] = max(p0[k], pf[k]) + 1.0
        _, below, st2 = segment_time(p0, v0, pf, vf, V, A, J, lo_box, hi_box)
        if st1 != OK or st2 != OK:  # an axis without a cruise profile: only its bound is known
            return None
        out.append((lo_box[k] - below, ref + above))
    return out


def _random_segment(rng, lim):
    """A throw (from rest) or a brake (to rest) between points of a 0.6 m box, |v| up to 0.99 V per axis."""
    a, b = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
    v = rng.uniform(-0.99, 0.99, 3) * lim.velocity
    v[rng.random(3) < 0.2] = 0.0
    zero = np.zeros(3)
    return (a, zero, b, v) if rng.random() < 0.5 else (a, v, b, zero)


@pytest.mark.parametrize("lim", LIMITS, ids=["4.2G", "9G"])
def test_durations_and_extrema_are_ruckigs(lim):
    # durations: equal to ruckig's to 1e-9 s, except where ruckig accepts a profile within its own
    # position tolerance (~1e-11 m) that is shorter by up to microseconds than the exact one;
    # extrema: equal to those of ruckig's trajectory read from its phases, to 1e-8 m: ruckig's own
    # position precision (its trajectory may end up to ~6e-9 m short of the target); the excursion
    # outside a box around the ends: ruckig's whenever the oracle certifies it
    rng = np.random.default_rng(7)
    n, band, compared, certified, worst_ext, worst_box = 400, 0, 0, 0, 0.0, 0.0
    V, A, J = lim.velocity, lim.acceleration, lim.jerk
    for _ in range(n):
        seg = _random_segment(rng, lim)
        traj = _ruckig(*seg, lim)
        exact = trajectory_extrema(traj)
        t, _, st = segment_time(*seg, V, A, J, np.full(3, -HUGE), np.full(3, HUGE))
        assert st == OK
        dt = t - traj.duration
        if abs(dt) > 1e-9:
            band += 1
            assert 0.0 < dt < 1e-5, (seg, dt)  # only ever ruckig shorter, and by a tolerance's worth
        ours = _oracle_extrema(*seg, lim)
        if ours is not None:
            compared += 1
            for (lo, hi), (rlo, rhi) in zip(ours, exact):
                worst_ext = max(worst_ext, abs(lo - rlo), abs(hi - rhi))
        margin = rng.uniform(0.0, 0.05)
        blo, bhi = np.minimum(seg[0], seg[2]) - margin, np.maximum(seg[0], seg[2]) + margin
        _, ext, st = segment_time(*seg, V, A, J, blo, bhi)
        if st == OK:
            certified += 1
            ref = sum(max(blo[k] - a, 0.0) + max(b - bhi[k], 0.0) for k, (a, b) in enumerate(exact))
            worst_box = max(worst_box, abs(ext - ref))
    assert band <= 0.02 * n
    assert compared >= 0.7 * n and worst_ext < 1e-8
    assert certified >= 0.9 * n and worst_box < 1e-8


def test_trajectory_extrema_match_dense_sampling_where_ruckigs_own_do_not():
    # a brake after a throw at 4.2 G: ruckig 0.19's position_extrema reports x up to 0.318 m,
    # the trajectory reaches 0.453 m (pantor/ruckig#215); the extrema read from the phases and
    # the oracle's both match a 20 000-sample scan of the trajectory
    lim = Limits.at(4.2)
    seg = (np.array([0.25, 0.2304258, -0.70625]), np.array([2.88382734, -0.19703469, 0.9038903]),
           np.array([0.07345102, -0.15650524, -0.8]), np.zeros(3))
    traj = _ruckig(*seg, lim)
    ts = np.linspace(0.0, traj.duration, 20001)
    x = np.array([traj.at_time(float(s))[0] for s in ts])
    step = lim.velocity * traj.duration / 20000  # how far a sample can be from the true extremum [m]
    exact = trajectory_extrema(traj)
    for k in range(3):
        assert x[:, k].max() <= exact[k][1] + 1e-12 and x[:, k].max() >= exact[k][1] - step
        assert x[:, k].min() >= exact[k][0] - 1e-12 and x[:, k].min() <= exact[k][0] + step
    assert exact[0][1] == pytest.approx(0.4532456, abs=1e-6)
    for (lo, hi), (rlo, rhi) in zip(_oracle_extrema(*seg, lim), exact):
        assert abs(lo - rlo) < 1e-12 and abs(hi - rhi) < 1e-12


def test_sampling_equals_ruckigs_at_time():
    lim = Limits.at(9.0)
    seg = plan_segment([0.0, 0.0, -0.8], np.zeros(3), [0.2, -0.1, -0.7], [2.4, 0.5, 2.0], lim)
    t = np.linspace(0.0, seg.duration, 997)
    p, v, a = seg.sample(t)
    ref = np.array([seg._traj.at_time(float(s)) for s in t])
    assert np.abs(p - ref[:, 0]).max() < 1e-15 and np.abs(v - ref[:, 1]).max() < 1e-14
    assert np.abs(a - ref[:, 2]).max() < 1e-12


def _releases(robot, lim, picks):
    """The inputs plan_cycle gives plan_release, for a cycle through ``picks``."""
    spec = CycleSpec(limits=lim, picks=picks)
    rbox, pbox = release_boxes(robot.kinematics, spec)
    pts = [np.array(p) for p in spec.picks] + [np.array(spec.home)]
    return [(pts[k], pts[k + 1], np.array(spec.target), rbox, pbox) for k in range(len(picks))]


def _ruckig_search(P, N, F, lim, rbox, pbox, w=1e-3):
    """The search on ruckig from plan_release's starts: ``(P_r, v_r, T, s1, s2)``."""
    x0s = start_points(P, N, F, lim, rbox)
    return rel.ruckig_search(P, N, F, lim, *rbox, *pbox, 9.81, w, x0s, SIMPLEX_EDGE, RESTART_EDGES)


@pytest.mark.parametrize("lim", LIMITS, ids=["4.2G", "9G"])
def test_compiled_search_finds_the_ruckig_searchs_optimum(robot, lim):
    # the same Nelder-Mead from the same starts on the ruckig objective (exact extrema): the optima
    # agree to 1e-9 s where the two objectives agree; measured on 90 jittered releases, 83 agree and
    # the others differ by at most 0.3 ms (ruckig's tolerance band sends the simplex elsewhere)
    rng = np.random.default_rng(11)
    w, same, diffs = 1e-3, 0, []
    cases = []
    for _ in range(2):
        picks = tuple(tuple(np.array(p) + np.append(rng.uniform(-0.05, 0.05, 2), 0.0)) for p in CycleSpec().picks)
        cases += _releases(robot, lim, picks)
    for P, N, F, rbox, pbox in cases:
        ref = _ruckig_search(P, N, F, lim, rbox, pbox, w)
        st, found, val, y, v = search(problem_vector(P, N, F, lim, *rbox, *pbox, 9.81, w),
                                      start_points(P, N, F, lim, rbox), SIMPLEX_EDGE, RESTART_EDGES)
        assert st == OK and found
        ref_val = ref[3].duration + ref[4].duration + w * np.linalg.norm(ref[1])
        diffs.append(val - ref_val)
        same += abs(val - ref_val) < 1e-9
    assert same >= len(cases) - 2, diffs
    assert max(abs(d) for d in diffs) < 1e-3, diffs


def test_an_uncertified_search_falls_back_to_ruckig(robot, monkeypatch):
    lim = Limits.at(4.2)
    P, N, F, rbox, pbox = _releases(robot, lim, CycleSpec().picks)[0]
    direct = rel.plan_release(P, N, F, lim, rbox, pbox)
    monkeypatch.setattr(rel, "search", lambda *a: (1, False, np.inf, np.zeros(4), np.zeros(3)))
    fallback = rel.plan_release(P, N, F, lim, rbox, pbox)
    ref = _ruckig_search(P, N, F, lim, rbox, pbox)
    np.testing.assert_array_equal(fallback.point, ref[0])
    assert fallback.throw_duration + fallback.brake_duration == pytest.approx(
        direct.throw_duration + direct.brake_duration, abs=1e-3)


def test_planned_cycles_stay_in_the_path_box(robot):
    # every segment of the planned cycles, extrema read from the phases (not ruckig's position_extrema)
    for g in (4.2, 9.0):
        spec = CycleSpec(limits=Limits.at(g))
        plan = plan_cycle(robot.kinematics, spec)
        _, (lo, hi) = release_boxes(robot.kinematics, spec)
        for piece in plan.pieces:
            if hasattr(piece, "_traj"):
                for k, (a, b) in enumerate(trajectory_extrema(piece._traj)):
                    assert a >= lo[k] - 1e-9 and b <= hi[k] + 1e-9
