"""``t3kr plan`` and the plan file: what it holds, read back, tracked, and refused when it does not fit."""

import json
import re

import numpy as np
import pytest

from t3kr_pin import ScenarioError
from t3kr_pin.cli import main
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import load_plan, plan_record, plan_with, write_plan
from t3kr_pin.params import FeedbackBudget


@pytest.fixture(scope="module")
def toppra_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "toppra"
    assert main(["plan", "scenario1", "--method", "toppra", "--limits", "same", "--out", str(out)]) == 0
    return out


def test_plan_file_holds_the_reference_and_its_torques(robot, toppra_file):
    data = json.loads((toppra_file / "plan.json").read_text())
    n = len(data["t"])
    assert data["method"] == "toppra" and data["limits"]["set"] == "same"
    for key in ("tcp_velocity_per_axis_m_s", "tcp_acceleration_per_axis_m_s2", "motor_torque_nm", "gear_ratio"):
        assert key in data["limits"]
    assert "tcp_jerk_per_axis_m_s3" not in data["limits"]  # toppra does not hold it
    for key in ("q", "qd", "qdd", "tau_motor_nm", "X"):
        assert np.asarray(data[key]).shape == (n, 4)
    assert abs(data["t"][-1] - data["cycle_time_s"]) <= data["control_period_s"]
    assert len(data["releases"]) == 3 and all(len(r["X"]) == 3 and len(r["Xd"]) == 3 for r in data["releases"])
    # the stored motor torques are the model's: recomputed here with Pinocchio's closed-chain model
    pin = robot.dynamics("exact", backend="pinocchio")
    for k in range(0, n, 499):
        tau = pin.with_payload(data["payload_kg"][k]).inverse_dynamics(*(np.asarray(data[f][k]) for f in ("q", "qd", "qdd")))
        np.testing.assert_allclose(np.asarray(data["tau_motor_nm"][k]) * robot.params.gear_ratio, tau, atol=1e-8)
    assert (toppra_file / "plans.png").stat().st_size > 10000 and (toppra_file / "plans.csv").exists()


def test_plan_file_reads_back_as_the_planned_reference(tmp_path):
    sc = load_scenario("scenario2")
    plan, ref = plan_with(sc, "scurve", budget=FeedbackBudget(0.0))  # 9 G: the S-curve uses 0.90 of the limit
    path = tmp_path / "plan.json"
    write_plan(path, plan_record(sc, "scurve", "same-jerk", plan, ref))
    loaded, back = load_plan(path)
    np.testing.assert_array_equal(back.q, ref.q)
    np.testing.assert_array_equal(back.payload, ref.payload)
    # the Cartesian rates are recomputed from the joint state: the S-curve's own, to rounding
    np.testing.assert_allclose(back.Xd, ref.Xd, atol=1e-11)
    np.testing.assert_allclose(back.Xdd, ref.Xdd, atol=1e-8)
    assert [(e.kind, e.index, e.time) for e in back.events] == [(e.kind, e.index, e.time) for e in ref.events]
    assert loaded.duration == plan.duration
    for a, b in zip(loaded.releases, plan.releases):
        np.testing.assert_array_equal(a.point, b.point)


def test_simulate_tracks_a_plan_file(toppra_file, capsys):
    assert main(["simulate", "scenario1", "--plan", str(toppra_file / "plan.json"), "--controller", "ffpd", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "toppra plan (same limits)" in out and "RMSE_x =" in out and "cycle 1.44" in out


def test_a_plan_of_another_scenario_is_named_or_refused(toppra_file, tmp_path, capsys):
    # scenario 2 is scenario 1's task at 9 G: the plan is tracked, and the run says whose plan it is
    assert main(["simulate", "scenario2", "--plan", str(toppra_file / "plan.json"), "--controller", "ffpd", "--no-progress"]) == 0
    assert "scenario2 / ffpd / exact (closed_form) plant / toppra plan of scenario1 (same limits)" in capsys.readouterr().out
    # another task (the first object picked elsewhere): refused by name
    other = tmp_path / "other.toml"
    other.write_text("[motion]\npicks = [[-0.1, -0.2, -0.8], [-0.15, 0.2, -0.8], [0.1, -0.15, -0.8]]\n")
    assert main(["simulate", str(other), "--plan", str(toppra_file / "plan.json"), "--controller", "ffpd", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "planned for scenario 'scenario1'), but scenario other picks [[-0.1, -0.2, -0.8]" in err, err


@pytest.mark.parametrize(
    "argv,pattern",
    [
        (["simulate", "scenario2", "--controller", "ffpd"], r"throws at target .* but scenario scenario2's target"),
        (["plan", "scenario1", "--method", "toppra", "--limits", "same-jerk"], r"toppra cannot hold the S-curve's jerk cap"),
    ],
)
def test_plan_misuse_is_one_clear_error(toppra_file, tmp_path, capsys, argv, pattern):
    if argv[0] == "simulate":
        # a plan of scenario 1 tracked in a scenario with another target: refused by name
        sc2 = tmp_path / "other.toml"
        sc2.write_text('name = "scenario2"\n[motion]\ntarget = [0.8, 0.2, -0.8]\n')
        argv = ["simulate", str(sc2), "--plan", str(toppra_file / "plan.json"), "--controller", "ffpd"]
    else:
        argv = argv + ["--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(pattern, err), err


def test_bad_plan_files_are_named(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_plan(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ScenarioError, match="not a JSON plan file"):
        load_plan(bad)
    bad.write_text(json.dumps({"format": "t3kr-plan/1", "t": [0.0, 0.0004], "q": [[0, 0, 0]]}))
    with pytest.raises(ScenarioError, match=r"'q' has shape \(1, 3\); expected \(2, 4\)"):
        load_plan(bad)


def test_plan_casadi_from_the_command_line(tmp_path, capsys):
    # a coarse transcription (8 intervals per phase) keeps this short; the file records the solver
    out = tmp_path / "casadi"
    assert main(["plan", "scenario1", "--method", "casadi", "--limits", "torque", "--intervals", "8", "--out", str(out)]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["method"] == "casadi" and data["limits"]["set"] == "torque"
    assert "tcp_velocity_per_axis_m_s" not in data["limits"]
    info = data["planner"]
    assert info["solver"]["status"] == "Solve_Succeeded" and info["fell_back"] == ""
    assert data["cycle_time_s"] < info["warm_start_duration"]  # shorter than toppra's re-timing
    assert "casadi   torque" in capsys.readouterr().out
