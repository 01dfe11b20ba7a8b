"""Plans with a feedback budget: a torque reserve, a jerk cap and a bounded acceleration at each release.

The planners bound the torque with the closed-form model at their own points (toppra's gridpoints,
CasADi's nodes and midpoints) and check it on a 20 µs grid; these tests recompute it with Pinocchio's
closed-chain model on a 50 µs grid. At 9 G the reserve binds: every plan is torque-limited there.
CasADi runs 12 intervals per phase to keep the solves at a few seconds.
"""

import json

import numpy as np
import pytest

from t3kr_pin import ParameterError, PlanningError, ScenarioError
from t3kr_pin.cli import main
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_record, plan_with
from t3kr_pin.params import FeedbackBudget

RESERVE = 0.2


def _pinocchio_peak(robot, plan, dt=5e-5):
    """Largest |motor torque| [N m] of ``plan`` sampled every ``dt``, by Pinocchio's closed-chain model."""
    ref = plan.sample(dt)
    pin = robot.dynamics("exact", backend="pinocchio")
    models = {m: pin.with_payload(m) for m in np.unique(ref.payload)}
    tau = np.array([models[m].inverse_dynamics(q, qd, qdd) for q, qd, qdd, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
    return np.abs(tau).max() / robot.params.gear_ratio


@pytest.fixture(scope="module")
def budget_plans():
    sc = load_scenario("scenario2")
    out = {"scenario": sc}
    out["toppra"] = plan_with(sc, "toppra", "same", budget=FeedbackBudget(RESERVE))
    out["casadi"] = plan_with(sc, "casadi", "same-jerk", budget=FeedbackBudget(RESERVE, intervals=12))
    out["casadi-smooth"] = plan_with(
        sc, "casadi", "same", budget=FeedbackBudget(RESERVE, jerk_cap=3000.0, release_acceleration=20.0, intervals=12)
    )
    return out


@pytest.mark.parametrize("name", ["toppra", "casadi", "casadi-smooth"])
def test_reserve_is_honoured_on_the_recomputed_torque(robot, budget_plans, name):
    plan, _ = budget_plans[name]
    peak = _pinocchio_peak(robot, plan)
    reserved = (1 - RESERVE) * robot.params.motor_torque_limit
    # within the reserved limit (+0.1 %: the 20 µs check grid against this 50 µs one), and it binds
    assert peak <= reserved * 1.001
    assert peak >= 0.97 * reserved


def test_the_reserve_costs_cycle_time(budget_plans):
    # the same limits without a reserve: faster (the reserve binds at 9 G)
    sc = budget_plans["scenario"]
    free, _ = plan_with(sc, "toppra", "same", budget=FeedbackBudget(0.0))
    assert free.duration < budget_plans["toppra"][0].duration


def test_jerk_cap_and_release_acceleration_are_held(budget_plans):
    plan, _ = budget_plans["casadi-smooth"]
    moving = [p for p in plan.pieces if p.trajectory is not None]
    jerk = max(np.abs(p.trajectory.j).max() for p in moving)
    assert jerk <= 3000.0 * (1 + 1e-6)
    throws = [p for p in plan.pieces if p.kind == "throw"]
    for p in throws:  # the acceleration at the release node (continuous there: the brake starts with it)
        _, _, a = p.trajectory.tcp(p.duration)
        assert np.abs(a[0, :3]).max() <= 20.0 * (1 + 1e-6)
    # the unbounded plan releases harder
    free, _ = budget_plans["casadi"]
    a_free = max(np.abs(p.trajectory.tcp(p.duration)[2][0, :3]).max() for p in free.pieces if p.kind == "throw")
    assert a_free > 20.0


def test_toppra_release_window(robot):
    sc = load_scenario("scenario1")
    plan, _ = plan_with(sc, "toppra", "same", budget=FeedbackBudget(0.0, release_acceleration=20.0))
    free, _ = plan_with(sc, "toppra", "same", budget=FeedbackBudget(0.0))
    kin = robot.kinematics

    def tcp_acc(piece, t):
        tr = piece.trajectory
        q, qd, qdd = tr(t), tr(t, 1), tr(t, 2)
        X = kin.forward_kinematics_batch(q)
        return np.einsum("nij,nj->ni", kin.jacobian(q, X), qdd) + kin.acceleration_bias(q, qd, X)

    for p, p_free in zip(plan.pieces, free.pieces):
        if p.kind != "throw":
            continue
        end = np.array([p.duration - 1e-4, p.duration])
        assert np.abs(tcp_acc(p, end)[:, :3]).max() <= 20.0 * 1.01  # at toppra's gridpoints; constant s'' between
        assert np.abs(tcp_acc(p_free, end)[:, :3]).max() > 23.0  # the S-curve's per-axis cap (23.8) binds without it


def test_scurve_over_the_reserve_is_refused(budget_plans):
    # the 9 G S-curve peaks at 0.90 of the limit: over what a 0.2 reserve leaves
    with pytest.raises(PlanningError, match=r"over the 23\.120 N m left by a torque reserve of 0\.2"):
        plan_with(budget_plans["scenario"], "scurve", budget=FeedbackBudget(RESERVE))


def test_plan_file_records_the_budget(budget_plans):
    sc = budget_plans["scenario"]
    budget = FeedbackBudget(RESERVE, jerk_cap=3000.0, release_acceleration=20.0, intervals=12)
    rec = plan_record(sc, "casadi", "same", *budget_plans["casadi-smooth"], budget=budget)
    lim = rec["limits"]
    assert lim["torque_reserve"] == RESERVE and lim["jerk_cap_per_axis_m_s3"] == 3000.0
    assert lim["release_acceleration_per_axis_m_s2"] == 20.0 and lim["tcp_jerk_per_axis_m_s3"] == 3000.0
    assert np.abs(rec["tau_motor_nm"]).max() <= (1 - RESERVE) * 28.9 * 1.001


@pytest.mark.parametrize("kwargs, pattern", [
    ({"torque_reserve": 0.5}, r"torque_reserve = 0\.5 \[-\] is not admissible; expected .* \[0, 0\.5\)"),
    ({"torque_reserve": -0.1}, r"torque_reserve = -0\.1"),
    ({"jerk_cap": 0.0}, r"jerk_cap = 0\.0 \[m/s\^3\] is not admissible; expected a bound > 0"),
    ({"release_acceleration": float("nan")}, r"release_acceleration = nan"),
    ({"intervals": 3}, r"intervals = 3 \[-\] is not admissible; expected an integer >= 4"),
])
def test_bad_budget_is_one_clear_error(kwargs, pattern):
    with pytest.raises(ParameterError, match=pattern):
        FeedbackBudget(**kwargs)


def test_toppra_cannot_hold_a_jerk_cap():
    with pytest.raises(ScenarioError, match="toppra cannot hold a jerk cap.*use method 'casadi' or 'scurve'"):
        plan_with(load_scenario("scenario1"), "toppra", "same", budget=FeedbackBudget(0.0, jerk_cap=1000.0))


def test_plan_command_takes_the_budget(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["plan", "scenario1", "--method", "toppra", "--limits", "same", "--torque-reserve", "0.3",
                 "--release-acceleration", "20", "--out", str(out)]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["limits"]["torque_reserve"] == 0.3 and data["limits"]["release_acceleration_per_axis_m_s2"] == 20.0
    assert data["limits"]["release_window_s"] == 0.01
    assert np.abs(data["tau_motor_nm"]).max() <= 0.7 * 28.9 * 1.001
    with pytest.raises(SystemExit):
        main(["plan", "scenario1", "--torque-reserve", "0.6", "--out", str(tmp_path / "q")])
    assert "expected a fraction of the torque limit in [0, 0.5)" in capsys.readouterr().err
