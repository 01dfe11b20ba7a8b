"""The throughput-precision frontier: reproducible for a seed on a real Dask cluster, its points re-run by
``t3kr montecarlo --plan --gains`` to the same held-out figures, and the Monte Carlo on a plan file.

The tiny frontiers here search S-curve plans only (planned in about a second each) for ERISE+b, with
two training and two held-out cases per trial.
"""

import csv
import dataclasses

import numpy as np
import pytest

from t3kr_pin import ScenarioError
from t3kr_pin.cli import main
from t3kr_pin.errors import ArgumentError
from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.experiments.scenario import SHIPPED_GAINS, load_gains
from t3kr_pin.experiments.studies import dask_client
from t3kr_pin.experiments.studies.frontier import PlanChoice, _training_outcome, _trial_task, frontier, frontier_rows, pareto
from t3kr_pin.experiments.studies.montecarlo import MonteCarloStudy, _payload, _with_masses

TINY = {"trials": 4, "train": 2, "heldout": 2, "seed": 3, "planners": ("scurve",), "batch": 2}


def test_pareto_keeps_the_points_nothing_dominates():
    # (throughput: more is better, miss: less is better)
    pts = [(100, 1.0), (120, 2.0), (110, 1.5), (100, 1.2), (120, 2.5), (90, 0.5)]
    assert sorted(pareto(pts)) == [0, 1, 2, 5]
    assert pareto([(1, 1), (1, 1)]) == [0, 1]  # equal points dominate neither


def test_training_outcome_counts_failures_and_pools_the_objects():
    rows = [{"failed": False, "landing_misses_mm": "1.0;2.0;3.0"}, {"failed": True, "landing_misses_mm": ""},
            {"failed": False, "landing_misses_mm": "4.0;5.0;6.0"}]
    tpm, p95, failures = _training_outcome({"rows": rows, "throws_per_minute": 150.0})
    assert (tpm, failures) == (150.0, 1)
    assert p95 == pytest.approx(np.percentile([1, 2, 3, 4, 5, 6], 95))


def test_a_plan_the_reserve_forbids_fails_the_trial_with_its_reason(tmp_path):
    sc = load_scenario("scenario2")
    params = {"planner": "scurve", "acceleration_g": 14.0, "jerk_ramp_time": 0.02, "torque_reserve": 0.3}
    out = _trial_task((sc, "erise+b", {}, params, [], str(tmp_path), 16))
    assert "torque reserve of 0.3" in out["error"] and "scurve-a14.0-j20ms-r0.30-sampled" in out["error"]
    assert (tmp_path / "scurve-a14.0-j20ms-r0.30-sampled.error").exists()  # the next trial that needs it is told at once
    assert "torque reserve of 0.3" in _trial_task((sc, "erise+b", {}, params, [], str(tmp_path), 16))["error"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    sc = load_scenario("scenario2")
    out = {}
    for workers in (1, 2):
        where = tmp_path_factory.mktemp(f"frontier{workers}")
        with dask_client(workers) as client:
            points = frontier(sc, "erise+b", out=where, client=client, **TINY)
        out[workers] = (where, points, frontier_rows(points))
    return sc, out


def test_tiny_frontier_is_reproducible_for_a_seed_on_any_cluster(tiny):
    _, out = tiny
    (_, p1, rows1), (_, _, rows2) = out[1], out[2]
    assert rows1 == rows2  # the same trials, plans, gains and held-out figures with 1 and 2 workers
    assert rows1 and all(r["heldout_cases"] == TINY["heldout"] for r in rows1)
    assert any(r["on_frontier"] for r in rows1)
    for p in p1:  # each point's throughput is its plan's: 3 objects per cycle
        assert p.throws_per_minute == pytest.approx(180.0 / p.cycle_time_s)


def test_a_frontier_point_reruns_to_the_same_heldout_figures(tiny, tmp_path, capsys):
    _, out = tiny
    where, points, rows = out[2]
    row = rows[-1]
    point = where / "points" / row["point"]
    assert main(["montecarlo", "scenario2", "--plan", str(point / "plan.json"), "--gains", str(point / "gains.toml"),
                 "--controllers", "erise+b", "--runs", str(TINY["heldout"]), "--seed", str(2 * TINY["seed"] + 1),
                 "--workers", "1", "--out", str(tmp_path / "mc"), "--no-progress"]) == 0
    with open(tmp_path / "mc" / "summary.csv") as fh:
        summary = next(csv.DictReader(fh))
    # the same runs in another process: measured equal to 2.5e-12 relative (the frontier's Dask workers against this
    # process; rounding noise grown by a high-gain closed loop over the cycle), far below the 1e-6 the figures print
    for key in ("landing_mm_p50", "landing_mm_p95", "landing_mm_p99", "rmse_x_mm_p95", "failure_rate"):
        assert float(summary[key]) == pytest.approx(row[key], rel=1e-9), key


def test_frontier_resumes_without_rerunning(tiny):
    sc, out = tiny
    where, _, rows = out[1]
    again = frontier_rows(frontier(sc, "erise+b", out=where, **TINY))  # in this process: nothing left to run but the summary
    assert again == rows
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(where / "optuna.journal")))
    (study,) = optuna.get_all_study_summaries(storage)
    assert study.n_trials == TINY["trials"]  # no trial was added


def test_plan_file_masses_follow_the_case():
    sc = load_scenario("scenario1")
    plan, ref = plan_scenario(sc)
    masses = (0.3, 0.0, 0.2)
    p2, r2 = _with_masses((plan, ref), masses)
    np.testing.assert_array_equal(_payload(p2.events, ref.t), p2.payload_at(ref.t))
    assert sorted(np.unique(r2.payload)) == [0.0, 0.2, 0.3]


def test_montecarlo_refuses_a_plan_file_with_moving_picks(tiny):
    sc, out = tiny
    where, _, rows = out[1]
    plan_file = where / "points" / rows[0]["point"] / "plan.json"
    jittered = sc.replace(montecarlo={"picks": {"jitter": 0.01}})
    with pytest.raises(ScenarioError, match="jitters picks, so every case needs its own plan"):
        MonteCarloStudy(jittered, 2, ("ffpd",), 0, plan_file=str(plan_file)).planned()
    other = dataclasses.replace(sc, picks=((-0.2, -0.2, -0.8), (-0.15, 0.2, -0.8), (0.1, -0.1, -0.8)))
    with pytest.raises(ScenarioError, match="plan it for this scenario"):
        MonteCarloStudy(other, 2, ("ffpd",), 0, plan_file=str(plan_file)).planned()


@pytest.mark.parametrize("name", SHIPPED_GAINS)
def test_shipped_gains_load_by_name(name, robot):
    """Shipped gains came out of a tuning: every value lies in that law's searched space, and the controller
    built from the file holds exactly those values."""
    from t3kr_pin.control import CONTROLLERS, make_controller

    gains = load_gains(name)
    assert gains
    model = robot.dynamics("codourey")
    for law, table in gains.items():
        space = CONTROLLERS[law].gain_space()
        assert set(table) <= set(space), (law, table)
        for gain, value in table.items():
            lo, hi = space[gain]
            assert lo <= value <= hi, (law, gain, value)
        held = make_controller(law, model, **table).gains()
        for gain, value in table.items():
            np.testing.assert_array_equal(np.atleast_1d(held[gain]), value)


def test_plan_choice_key_rounds_to_the_steps():
    assert PlanChoice("casadi", 10.5, 0.015, 0.15).key == "casadi-a10.5-j15ms-r0.15-sampled"
    assert PlanChoice("casadi", 10.5, 0.015, 0.15, "zoh", 20.0).key == "casadi-a10.5-j15ms-r0.15-rel20-zoh"
    assert PlanChoice("scurve", 10.5, 0.015, 0.15, "zoh", 20.0).key == "scurve-a10.5-j15ms-r0.15-zoh"  # releases at 0


def test_tuning_cases_cycle_through_plan_variations():
    from t3kr_pin.experiments.studies.tuning import evaluate, table2_gains, training_cases

    sc = load_scenario("scenario1")
    slow, fast = plan_scenario(sc), plan_scenario(load_scenario("scenario2"))  # the same task at 4.2 G and at 9 G
    cases = training_cases(sc, 3, 0)
    rows = evaluate(cases, "ffpd", table2_gains("ffpd"), [slow, fast])
    expected = [180.0 / p[0].duration for p in (slow, fast, slow)]  # case k tracks plan k mod 2
    np.testing.assert_allclose([r["throws_per_minute"] for r in rows], expected, rtol=1e-12)


def test_shipped_operating_point_holds_its_reserve_and_runs_by_name(robot, tmp_path, capsys):
    from t3kr_pin.experiments.planning import load_plan_for
    from t3kr_pin.experiments.scenario import shipped_plan

    sc = load_scenario("scenario2")
    path = shipped_plan("operating-point")
    plan, ref = load_plan_for(sc, path)  # planned for the paper's picks, masses and target
    reserve = plan.limits["torque_reserve"]
    assert 0 < reserve < 0.5 and plan.method == "casadi"
    pin = robot.dynamics("exact", backend="pinocchio")
    idx = np.arange(0, len(ref.t), 7)
    tau = np.array([pin.with_payload(ref.payload[k]).inverse_dynamics(ref.q[k], ref.qd[k], ref.qdd[k]) for k in idx])
    assert np.abs(tau).max() / robot.params.gear_ratio <= (1 - reserve) * robot.params.motor_torque_limit * 1.001
    assert 60.0 * 3 / plan.duration >= 180.0  # at least 180 throws per minute
    assert main(["montecarlo", "scenario2", "--plan", "operating-point", "--gains", "operating-point", "--controllers",
                 "erise+b", "--runs", "2", "--workers", "1", "--out", str(tmp_path / "op"), "--no-progress"]) == 0
    assert "erise+b" in capsys.readouterr().out


def test_tuning_refuses_plan_variations_with_moving_picks(tmp_path):
    from t3kr_pin import ArgumentError
    from t3kr_pin.experiments.studies import tune

    sc = load_scenario("scenario1").replace(montecarlo={"picks": {"jitter": 0.01}})
    with pytest.raises(ArgumentError, match="plan variations fix each case's cycle"):
        tune(sc, "ffpd", 1, 2, 0, tmp_path, plans=[plan_scenario(load_scenario("scenario1"))])


@pytest.mark.parametrize("argv, pattern", [
    (["--planners", "rrt"], r"--planners 'rrt'; expected some of \['scurve', 'toppra', 'casadi'\]"),
    (["--references", "exact"], r"--references 'exact'; expected some of \['sampled', 'zoh'\]"),
])
def test_frontier_misuse_is_one_clear_error(tmp_path, capsys, argv, pattern):
    import re

    assert main(["frontier", "scenario2", "--out", str(tmp_path / "f"), *argv]) == 2
    assert re.search(pattern, capsys.readouterr().err)
    assert not (tmp_path / "f").exists()  # refused before any work


def test_the_frontier_searches_free_flight_arcs_when_asked(tmp_path):
    """``windows``: each trial's plan has the arcs it names (its plan file's tool follows gravity around each release,
    and a release one millisecond off it lands as the planned one), the rows say which; a bad window is refused."""
    from t3kr_pin.experiments.planning import load_plan
    from t3kr_pin.trajectories.ballistic import fly

    sc = load_scenario("scenario2")
    points = frontier(sc, "erise+b", out=tmp_path, windows=(0.0, 0.003), **{**TINY, "trials": 6})
    rows = frontier_rows(points)
    assert rows and {r["ballistic_window_s"] for r in rows} <= {0.0, 0.003}
    plans = sorted((tmp_path / "plans").glob("*.json"))
    arcs = [p for p in plans if "-arc3.0ms-" in p.name]
    assert arcs and len(arcs) < len(plans)  # both values were tried
    sampled = [p for p in arcs if p.name.endswith("-sampled.json")]  # a zoh reference's accelerations are the hold's
    plan, ref = load_plan(sampled[0])
    for e in (e for e in plan.events if e.kind == "release"):
        k = int(round(e.time / ref.t[1]))  # no lead: the commanded release is the planned one
        np.testing.assert_allclose(ref.Xdd[k - 7:k + 8, 2], -9.81, atol=1e-6)
        for j in (k - 2, k, k + 3):
            assert fly(ref.X[j, :3], ref.Xd[j, :3], sc.target).miss < 1e-6
    with pytest.raises(ArgumentError, match="windows"):
        frontier(sc, "erise+b", out=tmp_path / "bad", windows=(0.2,), **TINY)
