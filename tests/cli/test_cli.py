"""The command line end to end: reproduce (short), simulate, and bad input's exit code and message."""

import json

import pytest

from t3kr_pin.cli import main


def test_reproduce_quick_writes_the_table_and_figures_with_the_paper_s_ordering(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress", "--workers", "2"]) == 0
    for name in ("table3.csv", "table3.json", "fig2_trajectory.png", "fig3_errors_scenario1.png",
                 "fig4_torques_scenario1.png", "fig5_errors_scenario2.png", "fig6_torques_scenario2.png",
                 "animation.html"):
        assert (tmp_path / name).stat().st_size > 1000, name
    data = json.loads((tmp_path / "table3.json").read_text())
    # the paper's central claim under the default assumptions: ERISE+ < FFPD < RISE, both spaces
    assert all(o["holds"] for o in data["ordering_erise_lt_ffpd_lt_rise"])
    rows = {(r["scenario"], r["row"]): r for r in data["table3"]}
    for s in ("scenario1", "scenario2"):
        e, f, r = (rows[s, c]["rmse_x_mm"] for c in ("erise+", "ffpd", "rise"))
        assert e < f < r
        assert rows[s, "erise+"]["ratio_x"] == pytest.approx(rows[s, "erise+"]["rmse_x_mm"] / rows[s, "erise+"]["paper_rmse_x_mm"])
    for run in data["runs"]:
        assert len(run["throws"]) == 3
        for th in run["throws"]:
            assert th["planned_miss_mm"] < 1.0 and th["simulated_miss_mm"] > 0
    out = capsys.readouterr().out
    assert "Proposed ERISE+" in out and "holds" in out


def test_simulate_prints_metrics(capsys):
    assert main(["simulate", "scenario1", "--controller", "ffpd", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "RMSE_x =" in out and "object 3 (150 g)" in out
    assert "energy" in out and "the work of the applied joint torques" in out  # defined where it is printed


def test_reproduce_with_other_gains_says_the_paper_columns_compare_other_gains(tmp_path, capsys):
    gains = tmp_path / "gains.toml"
    gains.write_text("[gains.ffpd]\nkp = 5000.0\n")
    assert main(["reproduce", "--quick", "--no-figures", "--gains", str(gains), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"note: gains from {gains} over Table 2's; the 'paper' and 'ratio' columns compare them")
    assert "saturated [joint-samples]" in out
    assert main(["reproduce", "--quick", "--no-figures", "--out", str(tmp_path / "p"), "--no-progress"]) == 0
    assert "note: gains" not in capsys.readouterr().out


def test_version_and_a_short_chain_repr(capsys):
    from importlib import metadata

    from t3kr_pin import T3KR

    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.strip() == f"t3kr (t3kr-pin) {metadata.version('t3kr-pin')}"
    text = repr(T3KR.load().chain)
    assert len(text) < 300 and "nq 19, nv 19, 5 loops (15 rows), 4 motors [mot_1, mot_2, mot_3, mot_4]" in text


@pytest.mark.parametrize(
    "argv,pattern",
    [
        (["simulate", "scenario1", "--controller", "lqr", "--no-progress"], "unknown controller 'lqr'; valid controllers"),
        (["simulate", "nope.toml", "--controller", "pd", "--no-progress"], "scenario file 'nope.toml' does not exist"),
    ],
)
def test_bad_input_exits_nonzero_with_one_line(argv, pattern, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern in err[0]


def test_malformed_scenario_names_the_key(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[motion]\nacceleration_g = 'fast'\n")
    assert main(["simulate", str(f), "--controller", "pd", "--no-progress"]) == 2
    assert "motion.acceleration_g = 'fast'" in capsys.readouterr().err


def test_unreachable_target_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "far.toml"
    f.write_text("[motion]\ntarget = [4.0, 0.0, -0.8]\n")
    assert main(["simulate", str(f), "--controller", "pd", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "farthest reachable" in err[0]


def test_view_writes_a_static_page(tmp_path, capsys):
    page = tmp_path / "view.html"
    assert main(["view", "scenario1", "--controller", "ffpd", "--html", str(page), "--no-progress"]) == 0
    text = page.read_text()
    assert len(text) > 1e5 and "<html" in text.lower()


def test_simulate_out_writes_the_runs_series_metrics_and_figures(tmp_path, capsys):
    import csv

    import numpy as np

    from t3kr_pin.experiments.report import TIMESERIES_COLUMNS

    out = tmp_path / "run"
    assert main(["simulate", "scenario1", "--controller", "erise+", "--out", str(out), "--no-progress"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["errors.png", "metrics.json", "path.png", "timeseries.csv", "torques.png"]
    assert f"wrote {out}/: timeseries.csv, metrics.json" in capsys.readouterr().out
    rows = list(csv.reader(open(out / "timeseries.csv")))
    assert tuple(rows[0]) == tuple(TIMESERIES_COLUMNS)
    table = np.array([[float(x) for x in r[:-4]] for r in rows[1:]])
    col = {name: k for k, name in enumerate(rows[0])}
    metrics = json.loads((out / "metrics.json").read_text())
    # eq. 13 recomputed from the written columns equals the run's own figure
    ex = np.column_stack([table[:, col[f"X_d_{a}_m"]] - table[:, col[f"X_{a}_m"]] for a in "xyz"])
    assert 1e3 * np.sqrt(np.mean(np.sum(ex**2, axis=1))) == pytest.approx(metrics["metrics"]["rmse_x_mm"], rel=1e-12)
    assert abs(table[1, 0] - table[0, 0] - 4e-4) < 1e-15 and {r[-1] for r in rows[1:]} <= {"True", "False"}
    assert [t["index"] for t in metrics["throws"]] == [0, 1, 2] and all(t["simulated_miss_mm"] > 0 for t in metrics["throws"])
    assert metrics["controller"] == "erise+" and metrics["failed"] is False
    for name in ("errors.png", "torques.png", "path.png"):
        assert (out / name).stat().st_size > 20000
    # earlier results are kept unless --force, and that is known before the run
    assert main(["simulate", "scenario1", "--controller", "pd", "--out", str(out), "--no-progress"]) == 2
    assert "holds earlier results" in capsys.readouterr().err


def test_a_warning_reaches_the_user_as_one_line_without_its_source(tmp_path):
    """The spatial Delta's idle rod spins are announced by the loader (IdleFreedomWarning): the installed
    command prints each warning as one ``t3kr: warning:`` line, not Python's format with the file, the line
    number and the entry point's source line."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    robot = Path(__file__).resolve().parents[2] / "examples" / "robots" / "delta"
    exe = shutil.which("t3kr", path=str(Path(sys.executable).parent))
    r = subprocess.run([exe, "export-mjcf", str(tmp_path / "delta.xml"), "--urdf", str(robot / "robot.urdf"),
                        "--yaml", str(robot / "robot.yaml")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    warned = [ln for ln in lines if ln.startswith("t3kr: warning: ")]
    assert warned and "idle" in warned[0], r.stderr
    assert not [ln for ln in lines if not ln.startswith("t3kr: ")], r.stderr  # nothing else: no source line
