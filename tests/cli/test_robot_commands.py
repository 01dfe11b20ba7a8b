"""Every command on a robot other than the T3KR: the shipped `delta` scenario through `t3kr`, end to end.

References: the library's own results for the same scenario (a command prints what `run`, the studies and the
identification compute), the files each command promises, and one-line refusals of what only the T3KR has.
"""

import csv
import json
import warnings

import numpy as np
import pytest

from t3kr_pin.cli import main
from t3kr_pin.experiments import load_scenario, run
from t3kr_pin.experiments.studies import dask_client


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario("delta")


def test_check_prints_the_robot_and_what_was_derived(capsys, delta):
    assert main(["check", "delta"]) == 0
    out = capsys.readouterr().out
    assert "delta: ok - robot ChainRobot(delta: 3 motors" in out and "controllers on the exact model" in out
    tc = dict((k, v) for k, v, _ in delta.derived)["coulomb_friction"]
    assert f"derived plant.coulomb_friction = {tc:.4g}: 0.173 % of delta's 100 N m joint limit" in out
    assert "derived gains of ct, erise+, erise+b, ffpd, pd, pd+, rise: scaled to the robot's inertia" in out


def test_simulate_and_plan_on_the_delta(tmp_path, capsys, delta):
    assert main(["plan", "delta", "--out", str(tmp_path / "plan")]) == 0
    plan = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert plan["robot"]["name"] == "delta" and np.shape(plan["q"])[1] == 3 and (tmp_path / "plan" / "plans.png").exists()
    capsys.readouterr()
    assert main(["simulate", "delta", "--controller", "erise+", "--plan", str(tmp_path / "plan" / "plan.json"),
                 "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    rec = run(delta, "erise+")  # the same run through the library (the plan file holds the S-curve the scenario plans)
    assert f"RMSE_x = {rec.metrics.rmse_x_mm:.4f} mm" in out and "object 2 (100 g)" in out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics and {p.name for p in (tmp_path / "run").iterdir()} >= {"timeseries.csv", "errors.png", "torques.png", "path.png"}
    assert main(["simulate", "delta", "--controller", "ct", "--plan", "operating-point"]) == 2
    assert "planned for the T3KR, but scenario delta runs 'delta'" in capsys.readouterr().err


def test_view_writes_the_delta_s_animation(tmp_path, capsys):
    assert main(["view", "delta", "--controller", "ct", "--html", str(tmp_path / "d.html"), "--no-progress"]) == 0
    page = (tmp_path / "d.html").read_text()
    assert len(page) > 100_000 and "embedded-json" in page  # a static meshcat page with the recorded animation
    assert "warning" not in capsys.readouterr().err  # no third-party deprecation reaches the user


def test_montecarlo_tune_and_frontier_on_the_delta(tmp_path, capsys):
    with dask_client(2) as client:  # one cluster for the four studies (--scheduler): its workers load the Delta once
        _delta_studies(tmp_path, capsys, ["--scheduler", client.scheduler_info()["address"]])


def _delta_studies(tmp_path, capsys, cluster):
    assert main(["montecarlo", "delta", "--runs", "6", "--controllers", "ffpd,erise+", *cluster,
                 "--out", str(tmp_path / "mc"), "--no-progress"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "mc" / "runs.csv")))
    assert len(rows) == 12 and "model_error" in rows[0] and "arm_inertia_error" not in rows[0] and "gear_ratio" not in rows[0]
    assert all(r["failed"] == "false" for r in rows)
    assert main(["tune", "delta", "--controller", "ffpd", "--trials", "3", "--train", "2", "--heldout", "2", *cluster,
                 "--out", str(tmp_path / "tune"), "--no-progress"]) == 0
    held = list(csv.DictReader(open(tmp_path / "tune" / "heldout.csv")))
    assert [h["gains"] for h in held] == ["scaled", "tuned"]
    assert main(["frontier", "delta", "--controllers", "ffpd", "--planners", "scurve", "--trials", "4", "--train", "2",
                 "--heldout", "2", "--batch", "2", *cluster, "--out", str(tmp_path / "fr"), "--no-progress"]) == 0
    points = list(csv.DictReader(open(tmp_path / "fr" / "frontier.csv")))
    assert points and all(p["planner"] == "scurve" for p in points)
    # CasADi's free path on the Delta's torque: its plan files hold the torque limit set, the tool caps left out
    assert main(["frontier", "delta", "--controllers", "ffpd", "--planners", "casadi", "--trials", "1", "--train", "1",
                 "--heldout", "1", "--batch", "1", *cluster, "--out", str(tmp_path / "fr3"), "--no-progress"]) == 0
    plans = [json.loads(p.read_text()) for p in (tmp_path / "fr3" / "plans").glob("*.json")]
    assert plans and all(p["method"] == "casadi" and p["limits"]["set"] == "torque" for p in plans)
    capsys.readouterr()
    assert main(["frontier", "delta", "--references", "zoh", "--out", str(tmp_path / "fr2")]) == 2
    assert "robot 'delta' plans with reference 'sampled' only" in capsys.readouterr().err


def test_identify_and_export_the_delta(tmp_path, capsys):
    assert main(["identify", "delta", "--out", str(tmp_path / "id")]) == 0
    out = capsys.readouterr().out
    assert "base parameters" in out and "identified" in out
    model = tmp_path / "id" / "model.toml"
    assert 'format = "t3kr-chain-model/1"' in model.read_text()
    assert main(["simulate", "delta", "--controller", "ct", "--controller-model", f"identified:{model}", "--no-progress"]) == 0
    assert main(["export-controller", "ffpd", "--scenario", "delta", "--model", f"identified:{model}", "--out",
                 str(tmp_path / "c"), "--no-build"]) == 0
    facts = json.loads((tmp_path / "c" / "export.json").read_text())
    assert facts["dof"] == 3 and facts["robot"] == "delta" and facts["controller_model"] == f"identified:{model.resolve()}"
    assert main(["export-mjcf", str(tmp_path / "delta.xml"), "--scenario", "delta"]) == 0
    assert "<mujoco" in (tmp_path / "delta.xml").read_text()


def test_a_robot_that_cannot_throw_is_refused_in_one_line_with_the_reason(tmp_path, capsys):
    """The five-bar moves its tool in a horizontal plane: a throw under gravity is refused, saying why."""
    path = tmp_path / "five_bar.toml"
    path.write_text('robot = "five_bar"\n[motion]\npicks = [[0.0, 0.5, 0.0]]\nreleases = [[0.05, 0.55, 0.0]]\n'
                    "masses = [0.05]\ntarget = [0.5, 0.5, 0.0]\n")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len([ln for ln in err if ln.startswith("t3kr: error:")]) == 1
    assert "moves its tool along ['x', 'y'] only: without the vertical axis it cannot throw under gravity" in err[-1]
