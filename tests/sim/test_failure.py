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
