"""Blow-ups are failed runs: reported with a reason and a time, never with an RMSE."""

import json
import re

import numpy as np
import pytest

from t3kr_pin import FailureCriteria, ParameterError
from t3kr_pin.cli import main
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.report import ordering_text, reproduction_json, table3_csv, table3_text
from t3kr_pin.experiments.reproduce import Reproduction, table_rows
from t3kr_pin.experiments.run import run
from t3kr_pin.sim.failure import assess

T = 4e-4
LIMIT = 289.0


def _arrays(n=1000):
    t = np.arange(n) * T
    return t, np.zeros((n, 4)), np.zeros((n, 4), dtype=bool), np.zeros((n, 3))


def test_sustained_overload_fails_a_short_one_does_not():
    c = FailureCriteria()  # 3x the limit for 10 ms = 25 samples
    t, tau, sat, ex = _arrays()
    tau[100:124, 2] = 4 * LIMIT  # 24 samples: a spike
    assert assess(t, tau, sat, ex, LIMIT, c)[0] == ""
    tau[500:525, 1] = -4 * LIMIT  # 25 samples
    failure, when, _ = assess(t, tau, sat, ex, LIMIT, c)
    assert "commanded torque above 3x the limit" in failure and when == pytest.approx(t[500])


def test_persistent_saturation_and_tcp_error_fail_and_frequent_saturation_warns():
    c = FailureCriteria()
    t, tau, sat, ex = _arrays()
    sat[200:324, 0] = True  # 124 samples < 50 ms
    failure, _, warnings = assess(t, tau, sat, ex, LIMIT, c)
    assert failure == "" and warnings == ("saturated on 12.4 % of the samples (warning above 1 %)",)
    sat[600:725, 3] = True  # 125 samples = 50 ms
    failure, when, _ = assess(t, tau, sat, ex, LIMIT, c)
    assert failure.startswith("joint 4 saturated for 50 ms without a break") and when == pytest.approx(t[600])
    t, tau, sat, ex = _arrays()
    ex[700, 1] = 0.021
    failure, when, _ = assess(t, tau, sat, ex, LIMIT, c)
    assert "TCP 21.0 mm off the path (limit 20 mm)" in failure and when == pytest.approx(t[700])


def test_criteria_are_validated():
    with pytest.raises(ParameterError, match=r"FailureCriteria.overload_factor = -1 \[-\] is not admissible"):
        FailureCriteria(overload_factor=-1)


@pytest.fixture(scope="module")
def minus_y():
    """The paper's picks, a target on the -y side at 9 G: ERISE+ blows up, RISE and FFPD do not."""
    sc = load_scenario("scenario2").replace(target=(0.10, -0.85, -0.80))
    return sc, {c: run(sc, c) for c in ("rise", "ffpd", "erise+")}


def test_the_minus_y_9g_erise_case_is_a_failed_run(minus_y):
    _, recs = minus_y
    e = recs["erise+"]
    assert e.failed and "the law asks far more than the motors can give" in e.failure and 0.0 < e.failure_time < e.cycle_time
    assert e.throws == []  # its objects are not reported as thrown
    assert not recs["rise"].failed and not recs["ffpd"].failed


def test_failed_runs_have_no_figures_in_any_summary(minus_y):
    sc, recs = minus_y
    rep = Reproduction({("exact", "scenario2", c): r for c, r in recs.items()}, {"scenario2": sc}, ("exact",))
    rows = {r["row"]: r for r in table_rows(rep)}
    assert rows["erise+"]["failed"] and rows["erise+"]["rmse_x_mm"] is None and rows["erise+"]["mean_miss_mm"] is None
    assert rows["rise"]["rmse_x_mm"] > 0 and not rows["rise"]["failed"]
    assert rows["IMP w.r.t RISE"]["imp_x_pct"] is None
    assert "scenario2 Proposed ERISE+    FAILED: commanded torque above 3x" in table3_text(rep)
    assert "cannot be judged (a run failed)" in ordering_text(rep)
    data = json.loads(json.dumps(reproduction_json(rep)))
    run_e = next(r for r in data["runs"] if r["controller"] == "erise+")
    assert run_e["failed"] and run_e["failure_time_s"] > 0 and run_e["throws"] == []
    assert "erise+" in table3_csv(rep)
    assert "scenario2" in data["assumptions"]["scenarios"]
    assert data["assumptions"]["failure_criteria"]["overload_factor"]["value"] == 3.0


def test_cli_simulate_exits_1_with_the_reason(tmp_path, capsys):
    f = tmp_path / "minus_y.toml"
    f.write_text('name = "minus_y"\n[motion]\nacceleration_g = 9.0\ntarget = [0.10, -0.85, -0.80]\n')
    assert main(["simulate", str(f), "--controller", "erise+", "--no-progress"]) == 1
    out = capsys.readouterr().out
    assert "FAILED: commanded torque above 3x the limit" in out and "RMSE" not in out


def test_a_saturating_gain_warns_and_an_absurd_one_fails(tmp_path, capsys):
    # FFPD at 9 G with its feedback x100: a few % of the samples saturate - a result, with a warning
    f = tmp_path / "hot.toml"
    f.write_text("[gains.ffpd]\nfeedback_scale = 100.0\n[motion]\nacceleration_g = 9.0\n")
    assert main(["simulate", str(f), "--controller", "ffpd", "--no-progress"]) == 0
    m = re.search(r"warning: saturated on ([0-9.]+) % of the samples \(warning above 1 %\)", capsys.readouterr().out)
    assert m and 1.0 < float(m.group(1)) < 10.0
    # x1e6: thousands of N m commanded from the first samples on
    f.write_text("[gains.ffpd]\nfeedback_scale = 1e6\n")
    assert main(["simulate", str(f), "--controller", "ffpd", "--no-progress"]) == 1
    assert "FAILED: commanded torque above 3x the limit (289 N m) for 10 ms" in capsys.readouterr().out


def test_a_failed_run_names_saturation_and_friction_too_stiff_for_the_robot():
    """A diverged run's message says what the drives did just before (here a 1 N m limit on the spatial Delta,
    whose motion needs more), and when the plant's friction is too stiff for the robot's inertia at the step:
    (b + tau_c/v_s) h / lambda_min(M) beyond RK4's real-axis limit 2.785, computed here from the model."""
    import warnings

    from t3kr_pin import PlantParams, SimulationError, T3KRParams, load_robot
    from t3kr_pin.chain.compiled import ChainDynamics
    from t3kr_pin.control import make_controller
    from t3kr_pin.sim import Plant, simulate
    from t3kr_pin.sim.loop import RK4_REAL_STABILITY, _likely_causes
    from t3kr_pin.trajectories import joint_motion

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        delta = load_robot("delta")
    weak = ChainDynamics.from_chain(delta.chain, torque_limit=1.0)
    h = weak.home
    ref = joint_motion(np.array([h, h + 0.15, h - 0.1, h]), 3.0, 30.0, 600.0, 4e-4, dwell=0.05, points=weak.points)
    with pytest.raises(SimulationError, match=r"the loop diverged; the motors were at their torque limit \(1 N m joint side\) "
                                              r"on 25 of the 25 samples before it"):
        simulate(Plant.of(weak, PlantParams(coulomb_friction=0.0, viscous_friction=0.0)), ref, make_controller("ct", weak))
    pp = PlantParams()
    lam = float(np.linalg.eigvalsh(delta.dynamics().mass_matrix(h)).min())
    ratio = pp.control_period * (pp.viscous_friction + pp.coulomb_friction / pp.friction_velocity_scale) / lam
    assert ratio > RK4_REAL_STABILITY  # 0.4e-3 x 500.2 / 0.031 = 6.4: the T3KR's friction on a 50 g Delta

    class _Rec:
        saturated = np.zeros((10, 3), dtype=bool)

    text = _likely_causes(9, _Rec(), Plant.of(delta, pp), pp, h)
    assert f"= {ratio:.3g} > {RK4_REAL_STABILITY}" in text and "saturat" not in text
    t3kr_plant = Plant.of(T3KRParams(), pp)  # the T3KR: 0.4e-3 x 500.2 / 0.64 = 0.31, nothing to say
    assert _likely_causes(9, _Rec(), t3kr_plant, pp, np.zeros(4) + 0.3) == ""
