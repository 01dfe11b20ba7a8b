"""At the edges: bad scenario files and options give one line and exit 2, and no result is ever lost."""

import math
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from t3kr_pin.cli import main
from t3kr_pin.experiments.schema import Controllers, Motion, Plant


def _run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    "text,pattern",
    [
        ("motion = 5\n", r"motion = 5; expected a table"),
        ("gains = 3\n", r"gains = 3; expected a table"),
        ('controllers = "x"\n', r"controllers = 'x'; expected a table"),
        ('[plant]\nnoise_std = "x"\n', r"plant.noise_std = 'x'; expected a number"),
        ("[motion]\ntarget = [nan, 0.1, -0.8]\n", r"motion.target\[0\] = nan; expected a finite number"),
        ("[motion]\ndwell = 1e9\n", r"motion.dwell = 1000000000.0; expected a number <= 10"),
        ("[motion]\nacceleration_g = true\n", r"motion.acceleration_g = True; expected a number"),
        ("[motion]\npicks = [[0.0, 0.0, -0.8]]\n", r"motion.masses has 3 entries for 1 picks; expected one mass per pick"),
        ("[plant]\nsubsteps = 1.5\n", r"plant.substeps = 1.5; expected an integer"),
        ("[plant]\nseed = -1\n", r"plant.seed = -1; expected a number >= 0"),
        ("[gains.ffpd]\nkp = -1.0\n", r"\[gains.ffpd\]: FFPD gain 'kp' = -1.0"),
        ("[gains.rise]\nalpha = 1.0\n", r"\[gains.rise\]: controller 'rise' has no gain \['alpha'\]"),
        ("[gains.\"erise+\"]\nbeta = [1.0, 2.0]\n", r"\[gains.erise\+\]: ERISE\+ gain 'beta' = \[1.0, 2.0\] has shape \(2,\); expected a finite non-negative scalar or 4 "
         r"per-joint values"),
    ],
)
def test_bad_scenario_files_give_one_line(tmp_path, capsys, text, pattern):
    import re

    f = tmp_path / "s.toml"
    f.write_text(text)
    rc, out, err = _run(["check", str(f)], capsys)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"t3kr: error: scenario file '{f}': ") and re.search(pattern, err), err


def test_a_file_that_is_not_utf8(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes('description = "d\xe9j\xe0 vu"\n'.encode("latin-1"))
    rc, _, err = _run(["check", str(f)], capsys)
    assert rc == 2 and "is not UTF-8 text" in err


def test_a_planner_failure_names_the_limits(tmp_path, capsys):
    # 1e-6 G: ruckig's binding raises for an error code it has no name for (-101); the cycle cannot be
    # planned and the user is told why, in one line
    f = tmp_path / "slow.toml"
    f.write_text("[motion]\nacceleration_g = 1e-6\n")
    rc, _, err = _run(["check", str(f)], capsys)
    assert rc == 2 and err.count("\n") == 1 and "m/s per axis" in err, err


def test_check_reports_every_file_in_one_line_each_naming_it(tmp_path, capsys):
    bad, outside, good = tmp_path / "bad.toml", tmp_path / "outside.toml", tmp_path / "good.toml"
    bad.write_text("[motion]\nacceleration_g = 'fast'\n")
    outside.write_text("[motion]\npicks = [[-0.5, -0.1, -0.78], [-0.15, 0.2, -0.8], [0.1, -0.15, -0.8]]\n")
    good.write_text("")
    rc, out, err = _run(["check", str(bad), str(outside), "scenario1", str(good)], capsys)
    assert rc == 2
    assert [line.split(":")[0] for line in out.splitlines()] == ["scenario1", str(good)]
    lines = err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"t3kr: error: scenario file '{bad}': motion.acceleration_g = 'fast'")
    # the planner's own error (a pick outside the workspace) names the file too
    assert lines[1].startswith(f"t3kr: error: scenario file '{outside}': pick P1") and "outside the workspace box" in lines[1]
    rc, out, err = _run(["check", "scenario1", "scenario2"], capsys)
    assert rc == 0 and err == "" and len(out.splitlines()) == 2


@pytest.mark.parametrize(
    "argv,pattern",
    [
        (["view", "scenario1", "--slow-down", "nan"], "expected a finite number > 0"),
        (["view", "scenario1", "--slow-down", "0"], "expected a finite number > 0"),
        (["view", "scenario1", "--slow-down", "-2"], "expected a finite number > 0"),
        (["reproduce", "--workers", "0"], "expected at least 1 worker process"),
        (["budget", "--workers", "x"], "is not an integer"),
    ],
)
def test_bad_options_are_refused_by_the_parser(argv, pattern, capsys):
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 2 and pattern in capsys.readouterr().err


def test_output_paths_are_checked_before_any_work(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    t0 = time.perf_counter()
    for argv, pattern in [
        (["reproduce", "--out", str(afile)], "is a file; expected a directory"),
        (["budget", "--out", str(afile)], "is a file; expected a directory"),
        (["reproduce", "--out", str(tmp_path / "no" / "out")], "does not exist"),
        (["view", "scenario1", "--html", str(tmp_path / "no" / "a.html")], "does not exist"),
        (["view", "scenario1", "--html", str(afile)], "exists; pass --force"),
        (["reproduce", "--out", str(afile / "sub")], "does not exist"),
    ]:
        rc, _, err = _run(argv, capsys)
        assert rc == 2 and pattern in err, (argv, err)
    assert time.perf_counter() - t0 < 10  # no run started (one reproduction alone takes longer)


def test_earlier_results_are_never_replaced_silently(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _run(["reproduce", "--quick", "--no-figures", "--no-progress"], capsys)[0] == 0
    assert sorted(os.listdir("out-quick")) == ["table3.csv", "table3.json"]  # --quick has its own place
    assert not os.path.exists("out")
    first = (tmp_path / "out-quick" / "table3.csv").read_text()
    rc, _, err = _run(["reproduce", "--quick", "--no-figures", "--no-progress"], capsys)
    assert rc == 2 and "holds earlier results (table3.csv, table3.json); pass --force" in err
    (tmp_path / "out-quick" / "stale.png").write_text("old figure")
    assert _run(["reproduce", "--quick", "--no-figures", "--no-progress", "--force"], capsys)[0] == 0
    # replaced as a whole: nothing of the earlier run is left beside the new one, nothing staged is left over
    assert sorted(os.listdir("out-quick")) == ["table3.csv", "table3.json"]
    assert (tmp_path / "out-quick" / "table3.csv").read_text() == first
    assert [p for p in os.listdir(tmp_path) if p.startswith(".")] == []


def _sigint_default() -> None:
    """In the child before exec: Ctrl-C as a terminal delivers it. A launcher without job control (a shell's
    ``cmd &``, some CI runners) starts the tests with SIGINT ignored, which the child would inherit, and
    Python then installs no KeyboardInterrupt handler at all."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _importing_pinocchio(proc) -> bool:
    """The command has loaded Pinocchio's library: it is inside ``main``, importing what it runs."""
    return any("pinocchio" in m.path for m in proc.memory_maps())


def _running_workers(proc) -> bool:
    """The command's process pool has started: planning is done and the runs are under way."""
    return len(proc.children()) >= 2


@pytest.mark.parametrize("moment", [_importing_pinocchio, _running_workers], ids=["start-up", "runs"])
def test_ctrl_c_exits_130_and_leaves_earlier_results(tmp_path, moment):
    # the error budget (42 runs, ~12 s here) rather than the 12-run reproduction, which a fast
    # machine finishes before the signal arrives; the signal is sent once the command has reached
    # the moment, not after a fixed sleep, so that a slow machine interrupts the same phase
    out = tmp_path / "out"
    out.mkdir()
    (out / "error_budget.json").write_text("earlier")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    p = subprocess.Popen(
        [sys.executable, "-m", "t3kr_pin.cli", "budget", "--out", str(out), "--force", "--no-progress", "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=env,
        preexec_fn=_sigint_default,
    )
    proc = psutil.Process(p.pid)
    deadline = time.monotonic() + 120.0
    while not moment(proc):
        if p.poll() is not None or time.monotonic() > deadline:
            os.killpg(p.pid, signal.SIGKILL)
            raise AssertionError(f"the command never reached {moment.__name__} (return code {p.poll()})")
        time.sleep(0.005)
    os.killpg(p.pid, signal.SIGINT)  # what Ctrl-C sends: the whole process group, workers too
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # output pipes held open: a worker outlived the command
        os.killpg(p.pid, signal.SIGKILL)
        raise
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == (
        "t3kr: interrupted; nothing was written, earlier results are unchanged"
    )
    assert os.listdir(out) == ["error_budget.json"] and (out / "error_budget.json").read_text() == "earlier"
    assert [p for p in os.listdir(tmp_path) if p != "out"] == []
    # no worker outlives the command (they ignore SIGINT, so the command stops them)
    deadline = time.monotonic() + 10.0
    while True:
        try:
            os.killpg(p.pid, 0)
        except ProcessLookupError:
            break
        if time.monotonic() > deadline:
            os.killpg(p.pid, signal.SIGKILL)
            raise AssertionError("worker processes of the interrupted command were still running 10 s after it exited")
        time.sleep(0.1)


# ---- every key, random types and values: the CLI never prints a traceback ------------------------
_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-10**12, max_value=10**12),
    st.booleans(),
    st.text(max_size=6),
)
_values = st.one_of(
    _scalars,
    st.lists(_scalars, max_size=5),
    st.lists(st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=4), min_size=0, max_size=3),
)
_SECTIONS = {
    "motion": sorted(Motion.model_fields),
    "plant": sorted(Plant.model_fields),
    "controllers": sorted(Controllers.model_fields),
}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


@st.composite
def _scenario_files(draw) -> str:
    lines = []
    if draw(st.booleans()):
        lines.append(f"name = {_toml_value(draw(_scalars))}")
    for section, keys in _SECTIONS.items():
        chosen = draw(st.lists(st.sampled_from(keys + ["unknown_key"]), unique=True, max_size=4))
        if not chosen:
            continue
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml_value(draw(_values))}" for k in chosen]
    if draw(st.booleans()):
        ctrl = draw(st.sampled_from(["rise", "ffpd", "erise+", "pd", "lqr"]))
        lines.append(f'[gains."{ctrl}"]')
        key = draw(st.sampled_from(["kp", "kd", "beta", "delta", "feedback_scale", "lambda1", "zzz"]))
        lines.append(f"{key} = {_toml_value(draw(_values))}")
    return "\n".join(lines) + "\n"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=_scenario_files())
def test_random_scenario_files_never_give_a_traceback(tmp_path_factory, capsys, text):
    f = tmp_path_factory.mktemp("fuzz") / "s.toml"
    f.write_text(text)
    rc = main(["check", str(f)])  # any exception other than the project's own would escape here
    out, err = capsys.readouterr()
    assert rc in (0, 2), (text, out, err)
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("t3kr: error: "), (text, err)


def test_the_first_planning_command_announces_the_planner_compile_once(tmp_path):
    # an empty numba cache: `t3kr check` (which plans, never simulates) says it compiles the planner,
    # with its estimate; the second run loads it and says nothing
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONWARNINGS="ignore")
    runs = [subprocess.run([sys.executable, "-m", "t3kr_pin.cli", "check", "scenario1"], capture_output=True, text=True,
                           env=env, timeout=600) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0]
    from t3kr_pin.trajectories.release_search import COMPILE_ESTIMATE_S

    assert runs[0].stderr.strip() == (
        f"t3kr: compiling the release planner once, ~{COMPILE_ESTIMATE_S} s (numba caches it for later runs)"
    )
    assert runs[1].stderr.strip() == "" and runs[0].stdout == runs[1].stdout
