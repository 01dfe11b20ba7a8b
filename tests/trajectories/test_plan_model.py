"""Plans on the robot you identified (``t3kr plan --model identified:PATH``, ``Scenario.with_plan_model``).

References: the identified model's own inverse dynamics recomputed on the plan's sampled reference (the torque the
planner held), the nominal model's on the same reference, and the nominal lumped constants scaled by hand (a robot
30 % heavier than the nominal one, written as a ``t3kr identify`` file).
"""

import json
import warnings

import numpy as np
import pytest

from t3kr_pin import T3KRParams
from t3kr_pin.cli import main
from t3kr_pin.errors import ScenarioError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_with
from t3kr_pin.params import FeedbackBudget
from t3kr_pin.t3kr.identified import IdentifiedModel
from t3kr_pin.t3kr.lumped import LUMPED_NAMES, LumpedDynamics, lumped_constants
from t3kr_pin.t3kr.robot import T3KR

HEAVIER = 1.3


@pytest.fixture(scope="module")
def heavy_file(tmp_path_factory):
    theta = lumped_constants(T3KRParams()) * HEAVIER
    path = tmp_path_factory.mktemp("model") / "model.toml"
    path.write_text(IdentifiedModel(dict(zip(LUMPED_NAMES, theta.tolist()))).to_toml())
    return path


def _scenario():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario("scenario2")


def _peak(ref, dyn):
    tau = np.empty_like(ref.q)
    for m in np.unique(ref.payload):
        sel = ref.payload == m
        tau[sel] = dyn.with_payload(m).inverse_dynamics(ref.q[sel], ref.qd[sel], ref.qdd[sel], ref.X[sel])
    return float(np.abs(tau).max())


def test_toppra_holds_the_reserve_on_the_identified_robot(heavy_file):
    sc = _scenario()
    heavy = sc.with_plan_model(f"identified:{heavy_file}")
    budget = FeedbackBudget(torque_reserve=0.2)
    plan_n, ref_n = plan_with(sc, "toppra", "same", budget=budget)
    plan_h, ref_h = plan_with(heavy, "toppra", "same", budget=budget)
    p = T3KRParams()
    model_h = LumpedDynamics(p, lumped_constants(p) * HEAVIER)
    nominal = T3KR.from_params(p).dynamics("exact", backend="closed_form")
    reserved = 0.8 * p.joint_torque_limit
    # the identified robot's torque on its own plan stays in the reserve (toppra's check grid: 0.1 %)
    assert _peak(ref_h, model_h) <= reserved * 1.001
    # the nominal plan would ask the heavier robot for more than the reserve allows; it is faster than the heavy plan
    assert _peak(ref_n, model_h) > reserved * 1.05
    assert plan_h.duration > plan_n.duration
    assert _peak(ref_n, nominal) <= reserved * 1.001


def test_the_plan_file_records_the_model_and_its_torques(heavy_file, tmp_path, capsys):
    assert main(["plan", "scenario2", "--method", "toppra", "--limits", "same", "--model", f"identified:{heavy_file}",
                 "--out", str(tmp_path / "p")]) == 0
    rec = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert rec["limits"]["plan_model"] == f"identified:{heavy_file.resolve()}"
    assert np.abs(rec["tau_motor_nm"]).max() <= 0.8 * T3KRParams().motor_torque_limit * 1.001


def test_a_bad_plan_model_is_refused_in_one_line(tmp_path, capsys):
    sc = _scenario()
    with pytest.raises(ScenarioError, match="expected exact or identified:PATH"):
        sc.with_plan_model("codourey")
    with pytest.raises(ScenarioError, match="plan model"):
        sc.with_plan_model(f"identified:{tmp_path / 'missing.toml'}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        delta = load_scenario("delta")
    with pytest.raises(ScenarioError, match="exact model only"):
        delta.with_plan_model(f"identified:{tmp_path / 'm.toml'}")
    assert main(["plan", "scenario2", "--model", "pinocchio", "--out", str(tmp_path / "x")]) == 2
    assert "plan model 'pinocchio'" in capsys.readouterr().err


def test_casadi_holds_the_reserve_on_the_identified_robot(heavy_file):
    """The free path's NLP writes the identified constants' closed form (LumpedDynamics is a closed-form model)."""
    heavy = _scenario().with_plan_model(f"identified:{heavy_file}")
    plan, ref = plan_with(heavy, "casadi", "torque", budget=FeedbackBudget(torque_reserve=0.2, intervals=8))
    p = T3KRParams()
    assert not plan.fell_back
    assert _peak(ref, LumpedDynamics(p, lumped_constants(p) * HEAVIER)) <= 0.8 * p.joint_torque_limit * 1.001
