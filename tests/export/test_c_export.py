"""The controllers exported as C: built with the system compiler, driven with a recorded closed-loop run.

Reference: the simulator's own compiled loop. Each export is built with
``-std=c99 -O2 -Wall -Wextra -Werror`` and driven through ctypes with the run's measured angles
(``SimResult.q_meas``) and references; its torques must equal the run's ``tau_cmd`` to 1e-9
relative on every sample. The exported object comes from the same numba function but is
re-optimised and emitted by LLVM on its own, so the two may differ by floating-point
reassociation (the kernels allow it, see ``t3kr_pin.jit.FASTMATH``). Measured: the native object
is bit-identical for PD and RISE and within 2.8e-15 relative for the model-based laws; the x86-64
baseline object (no fused multiply-add) within 8.7e-11. 1e-9 is the bar the export promises.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from t3kr_pin.control import PD
from t3kr_pin.errors import ExportError
from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.run import build_controller, plan_scenario, run
from t3kr_pin.export import build, export_controller
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.robot import T3KR

LAWS = ("pd", "ffpd", "pd+", "ct", "rise", "erise+", "erise+b")
_P = ctypes.POINTER(ctypes.c_double)


def _export(sc, name, out, **kw):
    params = T3KRParams()
    ctrl = build_controller(sc, name, params)
    home = np.array([*sc.home, 0.0])
    return export_controller(
        ctrl, out, control_period=sc.plant.control_period, gear_ratio=params.gear_ratio,
        joint_torque_limit=params.joint_torque_limit, velocity_filter_cutoff=sc.plant.velocity_filter_cutoff,
        pose_guess=home, start_angles=T3KR.from_params(params).kinematics.inverse_kinematics(home), **kw,
    )


class Library:
    """An export's shared library through ctypes, one ``t3kr_ctrl`` struct per :meth:`new`."""

    def __init__(self, directory):
        self.lib = ctypes.CDLL(str(directory / "libt3kr_ctrl.so"))
        self.lib.t3kr_ctrl_size.restype = ctypes.c_ulong
        self.size = self.lib.t3kr_ctrl_size()
        for fn in (self.lib.t3kr_ctrl_reset, self.lib.t3kr_ctrl_step):
            fn.restype = ctypes.c_int

    def new(self):
        buf = ctypes.create_string_buffer(self.size)
        self.lib.t3kr_ctrl_init(buf)
        return buf

    def drive(self, buf, t, q_meas, q, qd, qdd):
        """Reset at sample 0, step every later sample: the torque per sample and the status codes."""
        ptr = [np.ascontiguousarray(a) for a in (q_meas, q, qd, qdd)]
        tau = np.empty_like(ptr[0])
        p = lambda a, k: a[k].ctypes.data_as(_P)
        status = [self.lib.t3kr_ctrl_reset(buf, ctypes.c_double(t[0]), *(p(a, 0) for a in ptr))]
        self.lib.t3kr_ctrl_torque(buf, p(tau, 0))
        for k in range(1, t.size):
            status.append(self.lib.t3kr_ctrl_step(buf, ctypes.c_double(t[k]), *(p(a, k) for a in ptr), p(tau, k)))
        return tau, np.array(status)


@pytest.fixture(scope="module")
def compiler():
    if shutil.which("cc") is None or shutil.which("make") is None:
        pytest.fail("the C export test needs cc and make (.ci/run installs them when missing)")
    return shutil.which("cc")


@pytest.fixture(scope="module")
def recorded():
    """Each paper scenario's reference and each law's recorded run on it (the compiled loop)."""
    out = {}
    for scenario in ("scenario1", "scenario2"):
        sc = load_scenario(scenario)
        planned = plan_scenario(sc)
        out[scenario] = (sc, planned[1], {name: run(sc, name, planned=planned) for name in LAWS})
    return out


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
@pytest.mark.parametrize("name", LAWS)
def test_exported_torques_equal_the_simulators(recorded, compiler, tmp_path, scenario, name):
    sc, ref, runs = recorded[scenario]
    rec = runs[name]
    assert not rec.failed, rec.failure
    res = rec.result
    ex = _export(sc, name, tmp_path / name)
    assert_replays(ex, compiler, res, ref, f"{name} on {scenario}")
    assert np.abs(res.tau_cmd).max() > 1.0  # the run commanded real torques (N m), not zeros


def assert_replays(ex, compiler, res, ref, label: str) -> None:
    """The export ``ex``, built and driven with the run ``res``'s measured angles and the reference ``ref``, gives the
    run's commanded torques to 1e-9 relative on every sample (each sample scaled by its largest torque)."""
    build(ex.directory, targets=("lib",), cc=compiler)
    lib = Library(ex.directory)
    tau, status = lib.drive(lib.new(), res.t, res.q_meas, ref.q, ref.qd, ref.qdd)
    assert (status == 0).all(), f"statuses {np.unique(status)}"
    scale = np.maximum(np.abs(res.tau_cmd).max(axis=1), 1e-6 * np.abs(res.tau_cmd).max())
    rel = np.abs(tau - res.tau_cmd).max(axis=1) / scale
    assert rel.max() <= 1e-9, f"{label}: worst relative difference {rel.max():.2e} at sample {rel.argmax()}"


def test_two_controllers_side_by_side_keep_their_own_state(recorded, compiler, tmp_path):
    """Two structs of one export, stepped in alternation on different runs, each give its own run's torques."""
    sc, ref, runs = recorded["scenario1"]
    ex = _export(sc, "erise+", tmp_path / "e")
    build(ex.directory, targets=("lib",), cc=compiler)
    lib = Library(ex.directory)
    res = runs["erise+"].result
    alone, _ = lib.drive(lib.new(), res.t, res.q_meas, ref.q, ref.qd, ref.qdd)
    a, b = lib.new(), lib.new()
    shifted = res.q_meas + 1e-4  # the second controller sees another measurement
    other, _ = lib.drive(b, res.t, shifted, ref.q, ref.qd, ref.qdd)
    lib.drive(lib.new(), res.t[:5], res.q_meas[:5], ref.q[:5], ref.qd[:5], ref.qdd[:5])  # a third, unrelated
    first, _ = lib.drive(a, res.t, res.q_meas, ref.q, ref.qd, ref.qdd)
    np.testing.assert_array_equal(first, alone)
    assert np.abs(other - alone).max() > 1e-3  # 0.1 mrad of offset changes the torque by Kp-sized amounts


def test_export_is_self_contained(recorded, compiler, tmp_path):
    """The object calls only libm; no writable data (no global state); the example and the timer build and run."""
    sc, _, _ = recorded["scenario2"]
    ex = _export(sc, "erise+", tmp_path / "e")
    build(ex.directory, cc=compiler)
    nm = subprocess.run(["nm", str(ex.directory / "t3kr_ctrl_kernel.o")], capture_output=True, text=True, check=True).stdout
    undefined = sorted(line.split()[-1] for line in nm.splitlines() if line.split()[0] == "U")
    libm = {"sin", "cos", "tan", "atan2", "sqrt", "tanh", "asin", "acos", "atan", "sincos", "hypot", "memset", "memcpy"}
    assert set(undefined) <= libm, undefined
    writable = [line for line in nm.splitlines() if len(line.split()) == 3 and line.split()[1] in "DdBbCG"]
    assert not writable, writable
    defined = [line.split()[-1] for line in nm.splitlines() if len(line.split()) == 3 and line.split()[1] == "T"]
    assert defined == ["t3kr_ctrl_kernel"], defined
    out = subprocess.run([str(ex.directory / "example")], capture_output=True, text=True, check=True).stdout
    assert out.count("tau =") == 10
    # example.c holds the home angles at rest, measured = reference: ERISE+'s torque is its model's gravity G(q),
    # here against the Python model (ClosedFormDynamics.terms) of the same controller
    ctrl = build_controller(sc, "erise+")
    q_home = T3KR.from_params(T3KRParams()).kinematics.inverse_kinematics(np.array([*sc.home, 0.0]))
    gravity = ctrl.model.terms(q_home, np.zeros(4))[2]
    last = np.array(out.strip().splitlines()[-1].split("=")[-1].split()[:4], dtype=float)
    np.testing.assert_allclose(last, gravity, rtol=1e-6)  # printed with 6 decimals
    assert np.abs(gravity).min() > 1.0  # N m: a real load
    timing = subprocess.run([str(ex.directory / "bench"), "20000"], capture_output=True, text=True, check=True).stdout
    assert "p99" in timing


def test_codegen_errors_are_named(tmp_path):
    class PythonOnly(PD):
        def compiled_law(self):
            return None

    with pytest.raises(ExportError, match="no compiled law"):
        export_controller(PythonOnly(dof=4), tmp_path, control_period=4e-4, gear_ratio=20.0, joint_torque_limit=578.0)
    with pytest.raises(ExportError, match="control_period"):
        export_controller(PD(dof=4), tmp_path, control_period=0.0, gear_ratio=20.0, joint_torque_limit=578.0)
    with pytest.raises(ExportError, match="not a CPU the export emits for"):
        export_controller(PD(dof=4), tmp_path, control_period=4e-4, gear_ratio=20.0, joint_torque_limit=578.0, cpu="no-such-cpu")
    sc = load_scenario("scenario1")
    with pytest.raises(ExportError, match="pose_guess"):
        ctrl = build_controller(sc, "ct")
        export_controller(ctrl, tmp_path, control_period=4e-4, gear_ratio=20.0, joint_torque_limit=578.0)


def test_cli_export_controller(tmp_path, capsys):
    from t3kr_pin.cli import main

    assert main(["export-controller", "pd", "--out", str(tmp_path / "pd"), "--no-build"]) == 0
    assert (tmp_path / "pd" / "t3kr_ctrl.h").read_text().count("t3kr_ctrl_step") >= 1
    capsys.readouterr()
    assert main(["export-controller", "ct", "--model", "identified:no-such.toml", "--out", str(tmp_path / "x")]) == 2
    assert "no-such.toml' does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main(["export-controller", "ct", "--model", "lumped", "--out", str(tmp_path / "x")]) == 2
    assert "expected codourey, exact or identified:PATH" in capsys.readouterr().err
    # an --out holding results is refused before any work, and left as it was
    before = sorted(p.name for p in (tmp_path / "pd").iterdir())
    assert main(["export-controller", "rise", "--out", str(tmp_path / "pd"), "--no-build"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "pd").iterdir()) == before
    assert "the pd controller (pd_step" in (tmp_path / "pd" / "t3kr_ctrl.h").read_text()
    assert main(["export-controller", "no-such", "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert "no-such" in err and "erise+" in err  # the valid names are listed
    assert not (tmp_path / "y").exists()


def test_baseline_x86_64_object_equals_too(recorded, compiler, tmp_path):
    """The object emitted for the x86-64 baseline (SSE2, no FMA: portable to any x86-64) gives the same torques."""
    import platform

    if platform.machine() != "x86_64":
        pytest.fail(f"this test is written for x86-64 machines, not {platform.machine()}")
    sc, ref, runs = recorded["scenario1"]
    res = runs["erise+"].result
    ex = _export(sc, "erise+", tmp_path / "e", cpu="x86-64")
    assert ex.cpu == "x86-64"
    build(ex.directory, targets=("lib",), cc=compiler)
    lib = Library(ex.directory)
    tau, status = lib.drive(lib.new(), res.t, res.q_meas, ref.q, ref.qd, ref.qdd)
    assert (status == 0).all()
    assert np.abs(tau - res.tau_cmd).max() / np.abs(res.tau_cmd).max() <= 1e-9


def _identified_model_file(tmp_path):
    """A model.toml holding the identification scenario's true robot's constants."""
    from t3kr_pin.t3kr.identified import IdentifiedModel
    from t3kr_pin.t3kr.lumped import LUMPED_NAMES, lumped_constants

    path = tmp_path / "model.toml"
    true = load_scenario("identification").true_robot()
    path.write_text(IdentifiedModel(dict(zip(LUMPED_NAMES, lumped_constants(true), strict=True))).to_toml())
    return f"identified:{path}"


@pytest.mark.parametrize("scenario,model", [("scenario2", "exact"), ("identification", "identified")])
def test_other_models_export_too(compiler, tmp_path, scenario, model):
    """--model exact (point-mass forearm middles) and --model identified:FILE (a model file's constants):
    ERISE+ on that model, against its recorded run."""
    name = _identified_model_file(tmp_path) if model == "identified" else model
    sc = load_scenario(scenario).replace(controller_model=name)
    planned = plan_scenario(sc)
    res = run(sc, "erise+", planned=planned).result
    ex = _export(sc, "erise+", tmp_path / "e")
    assert ex.model == model
    build(ex.directory, targets=("lib",), cc=compiler)
    lib = Library(ex.directory)
    ref = planned[1]
    tau, status = lib.drive(lib.new(), res.t, res.q_meas, ref.q, ref.qd, ref.qdd)
    assert (status == 0).all()
    assert np.abs(tau - res.tau_cmd).max() / np.abs(res.tau_cmd).max() <= 1e-9

