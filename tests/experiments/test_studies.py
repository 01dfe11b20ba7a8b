"""Studies: cases drawn from (seed, index) only, the same table with 1 or 2 Dask workers, resumable."""

import csv
import signal

import numpy as np
import pytest

from t3kr_pin import ScenarioError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.studies import DEFAULTS, MonteCarloStudy, Perturbations, dask_client, draw_case, montecarlo, summarize

CONTROLLERS = ("rise", "ffpd", "erise+")


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("scenario1")


def _sigint_default() -> None:
    """In the child before exec: SIGINT back to its default (see tests/cli/test_edges.py)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_a_case_depends_on_seed_and_index_only(scenario):
    p = Perturbations.parse({})
    a = draw_case(scenario, p, seed=7, index=3)
    draw_case(scenario, p, seed=7, index=0)  # drawing others in between changes nothing
    b = draw_case(scenario, p, seed=7, index=3)
    assert a.sampled == b.sampled and a.scenario == b.scenario
    c = draw_case(scenario, p, seed=8, index=3)
    assert c.sampled["noise_std"] != a.sampled["noise_std"]
    # every draw lies in its declared default range
    lo, hi = DEFAULTS["noise_std"][0]["loguniform"]
    draws = [draw_case(scenario, p, 0, k) for k in range(200)]
    x = np.array([d.sampled["noise_std"] for d in draws])
    assert lo <= x.min() and x.max() <= hi and x.max() / x.min() > 5  # spread over the decade
    assert all(d.scenario.plant.noise_std == d.sampled["noise_std"] for d in draws)
    assert not any(d.replan for d in draws)  # picks and target fixed by default


@pytest.mark.parametrize(
    "table,pattern",
    [
        ({"noise_std": {"uniform": [-1e-6, 1e-6]}}, r"montecarlo.noise_std.uniform = \[-1e-06, 1e-06\] \[rad\] leaves the admissible range \[0, 0.001\]"),
        ({"arm_inertia_error": {"uniform": [-1.5, 0.2]}}, r"leaves the admissible range \[-0.99, 10\]"),
        ({"masses": {"uniform": [0.3, 0.1]}}, r"expected \[low, high\] with low <= high"),
        ({"picks": {"uniform": [0.0, 0.1]}}, r"uses 'uniform'; expected one of \['jitter', 'fixed'\]"),
        ({"friction": {"fixed": 1.0}}, r"montecarlo.friction is not a perturbation"),
        ({"noise_std": {"loguniform": [0.0, 1e-6]}}, r"expected low > 0"),
    ],
)
def test_a_perturbation_outside_its_range_is_refused(tmp_path, table, pattern):
    lines = ["[montecarlo]"]
    for k, v in table.items():
        (kind, val), = v.items()
        lines.append(f"{k} = {{{kind} = {val!r}}}".replace("'", '"'))
    f = tmp_path / "s.toml"
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(f)


def _table(path):
    return (path / "runs.csv").read_text()


@pytest.fixture(scope="module")
def reference_study(tmp_path_factory, scenario):
    """A tiny study run in this process: the reference table."""
    out = tmp_path_factory.mktemp("mc") / "local"
    study = MonteCarloStudy(scenario, 5, CONTROLLERS, seed=3)
    rows = montecarlo(study, out)
    return study, out, rows


def test_the_rows_a_study_returns_are_typed_as_they_were_written(reference_study):
    # the rows come back from runs.csv: booleans as booleans, counts as int, figures as float, blanks as None
    _, out, rows = reference_study
    r = rows[0]
    assert type(r["failed"]) is bool and type(r["run"]) is int and type(r["controller"]) is str
    assert all(type(x["rmse_x_mm"]) is float for x in rows if not x["failed"])
    text = list(csv.DictReader(open(out / "runs.csv")))
    assert {t["failed"] for t in text} <= {"true", "false"}
    for typed, raw in zip(rows, text):  # the same numbers, to the last digit
        assert typed["rmse_x_mm"] == (None if raw["rmse_x_mm"] == "" else float(raw["rmse_x_mm"]))


def _numbers(path):
    rows = list(csv.DictReader(open(path / "runs.csv")))
    out = []
    for r in rows:
        cells = []
        for k, v in r.items():
            if k == "landing_misses_mm":  # each object's miss, ';'-separated
                cells += [float(x) for x in v.split(";") if x]
            elif v not in ("", "true", "false") and k not in ("controller", "failure", "warnings"):
                cells.append(float(v))
            else:
                cells.append(v)
        out.append(cells)
    return out


def test_a_real_local_cluster_gives_the_same_table_with_1_and_2_workers(reference_study, tmp_path):
    study, ref_out, _ = reference_study
    for workers in (1, 2):
        with dask_client(workers) as client:
            assert len(client.scheduler_info()["workers"]) == workers
            montecarlo(study, tmp_path / f"mc{workers}", client=client)
    # the workers all load the kernels from numba's cache: the same file, bit for bit
    assert _table(tmp_path / "mc1") == _table(tmp_path / "mc2")
    # this process may have compiled them afresh (a cold cache), and numba inlines a kernel compiled
    # with its callers differently from one linked from the cache: the same numbers to ~1e-13
    for a, b in zip(_numbers(tmp_path / "mc1"), _numbers(ref_out)):
        for x, y in zip(a, b):
            assert x == pytest.approx(y, rel=1e-9, abs=1e-15) if isinstance(x, float) else x == y


def test_an_interrupted_study_resumes_to_the_same_table(reference_study, tmp_path):
    study, ref_out, _ = reference_study
    out = tmp_path / "mc"
    out.mkdir()
    (out / "study.json").write_text((ref_out / "study.json").read_text())
    # what an interruption leaves: the first cases streamed out of order, the last one half done
    rows = list(csv.DictReader(open(ref_out / "runs.csv")))
    kept = [r for r in rows if int(r["run"]) in (2, 0)] + [r for r in rows if int(r["run"]) == 4][:1]
    with open(out / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(kept)
    montecarlo(study, out, resume=True)
    assert _table(out) == _table(ref_out)
    with pytest.raises(ScenarioError, match="already holds a study; pass --resume"):
        montecarlo(study, out)
    other = MonteCarloStudy(study.scenario, 6, CONTROLLERS, seed=3)
    with pytest.raises(ScenarioError, match="holds no study or another one"):
        montecarlo(other, out, resume=True)


def test_the_summary_counts_failures_apart_and_the_ordering_on_complete_cases(reference_study):
    _, _, rows = reference_study
    s = {r["controller"]: r for r in summarize(rows, CONTROLLERS)}
    assert all(s[c]["runs"] == 5 and s[c]["failures"] == 0 for c in CONTROLLERS)
    ex = {c: sorted(float(r["rmse_x_mm"]) for r in rows if r["controller"] == c) for c in CONTROLLERS}
    assert s["ffpd"]["rmse_x_mm_median"] == pytest.approx(ex["ffpd"][2])
    by = {}
    for r in rows:
        by.setdefault(r["run"], {})[r["controller"]] = float(r["rmse_x_mm"])
    wins = np.mean([v["erise+"] < v["ffpd"] < v["rise"] for v in by.values()])
    assert s["rise"]["ordering_win_rate"] == pytest.approx(wins)
    # a failed row is counted, and takes no part in the statistics
    failed = [dict(r) for r in rows]
    failed[0].update(failed=True, failure="commanded torque above 3x", rmse_x_mm=None)
    s2 = {r["controller"]: r for r in summarize(failed, CONTROLLERS)}
    assert s2[failed[0]["controller"]]["failures"] == 1 and s2[failed[0]["controller"]]["failure_rate"] == pytest.approx(0.2)


def test_landing_is_in_every_row_and_its_percentiles_are_over_objects(reference_study):
    _, _, rows = reference_study
    for r in rows:
        each = [float(x) for x in r["landing_misses_mm"].split(";")]
        assert len(each) == 3 and r["max_landing_miss_mm"] == max(each)
        assert r["mean_landing_miss_mm"] == pytest.approx(np.mean(each), rel=1e-12)
        assert 0 < r["max_landing_miss_mm"] < 20 and r["throws_per_minute"] == pytest.approx(60 * 3 / 1.511, rel=2e-3)
    # percentiles over objects, by hand: 100 objects missing by 1, 2, ..., 100 mm in 25 runs of 4 throws
    synthetic = [{"run": k, "controller": "pd", "failed": False, "failure": "", "rmse_x_mm": 1.0, "rmse_q_deg": 1.0,
                  "landing_misses_mm": ";".join(str(4 * k + j + 1.0) for j in range(4)), "max_landing_miss_mm": 4 * k + 4.0,
                  "throws_per_minute": 120.0} for k in range(25)]
    (s,) = summarize(synthetic, ("pd",))
    assert (s["landing_mm_p50"], s["landing_mm_p95"], s["landing_mm_p99"]) == pytest.approx((50.5, 95.05, 99.01))
    assert s["max_landing_mm_p95"] == pytest.approx(95.2)  # the runs' worst objects 4, 8, ..., 100: p95 at 22.8 of 24, 92 + 0.8 * 4
    assert s["throws_per_minute"] == 120.0


def test_tuned_ffpd_beats_table_2_on_held_out_cases_and_the_study_resumes(scenario, tmp_path):
    from t3kr_pin.experiments import plan_scenario
    from t3kr_pin.experiments.studies import heldout_cases, heldout_rows, training_cases, tune
    from t3kr_pin.experiments.studies.tuning import table2_gains

    train = training_cases(scenario, 3, seed=0)
    held = heldout_cases(scenario, 5, seed=0)
    assert not {c.sampled["noise_seed"] for c in train} & {c.sampled["noise_seed"] for c in held}  # disjoint sets
    r = tune(scenario, "ffpd", trials=8, train=3, seed=0, out=tmp_path)
    assert r.trials == 8 and r.best_score <= r.default_score  # trial 0 is Table 2
    planned = plan_scenario(scenario)
    t2 = heldout_rows("ffpd", table2_gains("ffpd"), "table2", held, planned)
    tuned = heldout_rows("ffpd", r.best, "tuned", held, planned)
    assert tuned["failure_rate"] == 0 and tuned["mean_score_mm"] < t2["mean_score_mm"], (tuned, t2)
    again = tune(scenario, "ffpd", trials=10, train=3, seed=0, out=tmp_path)  # continued from the journal
    assert again.trials == 10 and again.best_score <= r.best_score


def test_the_study_commands_end_to_end(tmp_path, capsys):
    from t3kr_pin.cli import main

    out = tmp_path / "mc"
    assert main(["montecarlo", "scenario1", "--runs", "3", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    # nothing failed in these 3 cases: no failure plot (it was a flat line at 0 %)
    assert sorted(p.name for p in out.iterdir()) == ["rmse_distributions.png", "runs.csv", "study.json", "summary.csv"]
    assert "ERISE+ < FFPD < RISE in" in capsys.readouterr().out
    import os
    import stat

    mask = os.umask(0)
    os.umask(mask)  # every file is written with the mode open() would give it (runs.csv was 0600)
    assert {p.name: oct(stat.S_IMODE(p.stat().st_mode)) for p in out.iterdir()} == {p.name: oct(0o666 & ~mask) for p in out.iterdir()}
    assert main(["montecarlo", "scenario1", "--runs", "3", "--out", str(out)]) == 2  # a study is there
    assert "holds earlier results" in capsys.readouterr().err
    assert main(["montecarlo", "scenario1", "--runs", "3", "--controllers", "lqr", "--out", str(tmp_path / "x")]) == 2
    tune_dir = tmp_path / "tune"
    # the default controllers (rise, ffpd, erise+): RISE's joint count is no gain (it was, and tune failed on it)
    argv = ["tune", "scenario1", "--trials", "2", "--train", "1", "--heldout", "1", "--workers", "1", "--out", str(tune_dir),
            "--no-progress"]
    assert main(argv) == 0
    assert {"heldout.csv", "gains.toml", "tuning.csv", "optuna.journal"} <= {p.name for p in tune_dir.iterdir()}
    held = list(csv.DictReader((tune_dir / "heldout.csv").open()))
    assert [(h["controller"], h["gains"]) for h in held] == [(c, g) for c in CONTROLLERS for g in ("table2", "tuned")]
    capsys.readouterr()
    # the tuned gains are a gains file the other commands take
    assert main(["simulate", "scenario1", "--controller", "ffpd", "--gains", str(tune_dir / "gains.toml"), "--no-progress"]) == 0
    assert "RMSE_x" in capsys.readouterr().out


def test_the_cmaes_sampler_runs_and_a_wrong_one_is_refused(scenario, tmp_path):
    from t3kr_pin import ArgumentError
    from t3kr_pin.experiments.studies import tune

    r = tune(scenario, "ffpd", trials=4, train=2, seed=1, out=tmp_path, sampler="cmaes")
    assert r.trials == 4 and r.best_score <= r.default_score
    with pytest.raises(ArgumentError, match=r"sampler = 'anneal'; expected one of \['tpe', 'cmaes'\]"):
        tune(scenario, "ffpd", trials=1, train=1, seed=1, out=tmp_path / "x", sampler="anneal")


def test_a_case_that_cannot_be_run_is_one_line_naming_it_and_the_workers_stay_quiet(scenario, capfd):
    """A bad gain that got past the scenario's check (set in code) fails the case: the study's caller gets
    StudyError naming the case and the controller, and no worker prints Dask's 'Compute Failed' report."""
    import dataclasses

    from t3kr_pin.errors import StudyError
    from t3kr_pin.experiments.studies.montecarlo import run_case

    bad = scenario.replace(gains={"ffpd": {"kp": -1.0}})
    case = dataclasses.replace(draw_case(scenario, Perturbations.parse(scenario.montecarlo, scenario.name), 0, 3,
                                         None), scenario=bad)
    with dask_client(1) as client, pytest.raises(StudyError) as info:
        client.gather(client.submit(run_case, case, ("ffpd",)))
    assert str(info.value).startswith("scenario1: case 3 (controller ffpd) could not be run: FFPD gain 'kp' = -1.0")
    assert "Compute Failed" not in capfd.readouterr().err


def test_ctrl_c_keeps_the_finished_cases_and_resume_completes_them(tmp_path):
    import os
    import subprocess
    import sys
    import time

    out = tmp_path / "mc"
    argv = [sys.executable, "-m", "t3kr_pin.cli", "montecarlo", "scenario1", "--runs", "100", "--workers", "2",
            "--controllers", "rise,ffpd,erise+", "--out", str(out), "--no-progress"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_sigint_default)  # Ctrl-C delivered even when this run was started with SIGINT ignored
    deadline = time.time() + 300  # a loaded machine takes long to start the cluster and load the kernels
    while time.time() < deadline and not ((out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) > 10):
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGINT)  # Ctrl-C, to the workers too
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, err
    assert "the cases finished so far are kept in" in err.strip().splitlines()[-1]
    kept = len((out / "runs.csv").read_text().splitlines()) - 1
    assert 0 < kept < 300
    done = subprocess.run(argv + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 300


def test_the_failure_plot_starts_at_zero_and_names_the_unit():
    from t3kr_pin import plots

    rows = [{"controller": "erise+", "noise_std": f"{1e-6 * (1 + k)}", "failed": k % 3 == 0} for k in range(12)]
    fig = plots.failure_rate_against(rows, ["erise+"], "noise_std", bins=3, unit="rad")
    ax = fig.axes[0]
    assert ax.get_ylim()[0] == 0 and ax.get_xlabel() == "noise_std [rad]"
    rates = ax.get_lines()[0].get_ydata()
    assert np.allclose(rates, [100 * 2 / 4, 100 * 1 / 4, 100 * 1 / 4])  # failures at k = 0, 3 | 6 | 9


def test_landing_objectives_and_cvar_against_hand_computed_values():
    from t3kr_pin.experiments.studies.tuning import trial_outcome

    rows = [{"failed": False, "max_landing_miss_mm": v, "rmse_x_mm": 0.01, "saturated_fraction": 0.0} for v in range(1, 21)]
    assert trial_outcome(rows, "landing") == (10.5, 0)
    assert trial_outcome(rows, "cvar-landing") == (19.5, 0)  # the worst 10 % of 20: the mean of 20 and 19
    rows.append({"failed": True, "max_landing_miss_mm": None, "rmse_x_mm": None, "saturated_fraction": None})
    value, failures = trial_outcome(rows, "cvar-landing")
    assert failures == 1 and value == 19.5  # over the 20 cases that ran; the failure is the constraint's business
    from t3kr_pin import ArgumentError

    with pytest.raises(ArgumentError, match=r"objective = 'speed'; expected one of \['rmse', 'landing', 'cvar-landing'\]"):
        trial_outcome(rows, "speed")


def test_a_failed_training_case_makes_the_trial_infeasible(scenario, tmp_path):
    """A trial whose δ (3e13, past ERISE+'s boundary on scenario 1) fails its training cases is recorded as
    infeasible for the sampler (Optuna's constraint, 2 > 0) and is not the result; the Table 2 trial is feasible."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    from t3kr_pin.experiments.studies import tune
    from t3kr_pin.experiments.studies.tuning import table2_gains

    storage = JournalStorage(JournalFileBackend(str(tmp_path / "optuna.journal")))
    name = "scenario1-erise+-train2-seed0-landing"
    study = optuna.create_study(study_name=name, storage=storage, direction="minimize")
    study.enqueue_trial({**table2_gains("erise+"), "delta": 3e13})
    study.enqueue_trial(table2_gains("erise+"))
    r = tune(scenario, "erise+", trials=3, train=2, seed=0, out=tmp_path, objective="landing")
    trials = optuna.load_study(study_name=name, storage=storage).trials
    bad, good = trials[0], trials[1]
    assert bad.user_attrs["failures"] == 2 and bad.constraints == {"failed_cases": 2.0}
    assert good.user_attrs["failures"] == 0 and good.constraints == {"failed_cases": 0.0}
    assert r.best["delta"] != 3e13 and r.trials == 3


def test_the_best_trial_is_the_best_feasible_one():
    import optuna

    from t3kr_pin.experiments.studies.tuning import _best

    study = optuna.create_study()
    dist = {"kp": optuna.distributions.FloatDistribution(1.0, 10.0)}
    for kp, value, failures in ((2.0, 0.1, 1), (3.0, 0.5, 0), (4.0, 0.3, 0)):
        study.add_trial(optuna.trial.create_trial(params={"kp": kp}, distributions=dist, value=value, user_attrs={"failures": failures}))
    assert _best(study, True).params == {"kp": 4.0}  # 0.1 failed a case: infeasible
    assert _best(study, False).params == {"kp": 2.0}  # the rmse objective prices failures into its value instead
