"""The compiled core: a law written once runs in both loops, the result says which loop ran,
no kernel keeps state between calls, and the installed import names do not clash."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from t3kr_pin import PlantParams
from t3kr_pin.control import PD, make_controller
from t3kr_pin.params import T3KRParams
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle

from ..conftest import workspace_samples

NOMINAL = PlantParams().nominal()


@pytest.fixture(scope="module")
def ref(robot):
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=4e-4)
    return plan.sample(4e-4).head(0.6)


# ---- a controller a user writes in their own file: the README's example -------------------------
def _example():
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "examples" / "custom_controller.py"
    spec = importlib.util.spec_from_file_location("custom_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # its __main__ block (a whole cycle) does not run on import
    return module


PID = _example().PID


def test_a_users_compiled_law_runs_in_the_compiled_loop(ref):
    pid = PID(28630.0, 0.0, 220.0)
    fast = simulate(Plant.of(T3KRParams(), NOMINAL), ref, pid)
    assert fast.loop == "compiled"
    # independent reference: the library's own PD law with the same gains (ki = 0)
    pd = simulate(Plant.of(T3KRParams(), NOMINAL), ref, PD(kp=28630.0, kd=220.0, dof=4))
    # equal but for the last bits: a law linked from numba's cache is not inlined into the loop, so
    # whether kp e + kd ė is fused (FMA) can differ between the two laws; the closed loop carries a
    # last-bit difference to ~3e-11 relative over the cycle (measured), far below any tracking figure
    np.testing.assert_allclose(fast.tau_cmd, pd.tau_cmd, rtol=1e-8, atol=1e-8)
    slow = simulate(Plant.of(T3KRParams(), NOMINAL), ref, pid, compiled=False)
    assert slow.loop == "python" and slow.loop_reason == "compiled=False"
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-12)


def test_the_integral_state_acts(ref):
    """The law's state integrates across calls of the compiled loop: every commanded torque equals the PID
    recomputed here from the run's own recorded errors, its integral a running sum (the law's rectangle
    rule, dt = 0 at the first sample)."""
    kp, ki, kd = 28630.0, 2e5, 220.0
    a = simulate(Plant.of(T3KRParams(), NOMINAL), ref, PID(kp, ki, kd))
    assert a.loop == "compiled"
    n = len(a.t)
    e, ed = ref.q[:n] - a.q_meas, ref.qd[:n] - a.qd_est
    dt = np.diff(a.t, prepend=a.t[0])[:, None]
    integral = ki * np.cumsum(e * dt, axis=0)
    np.testing.assert_allclose(a.tau_cmd, kp * e + integral + kd * ed, rtol=0.0, atol=1e-9 * np.abs(a.tau_cmd).max())
    assert np.abs(integral[-1]).max() > 1e-3 * np.abs(a.tau_cmd).max()  # and the integral is no rounding


class _PythonOnly:
    """A controller with no compiled law: a plain object with reset and __call__."""

    name = "python-pd"

    def reset(self, t0, m, s):
        pass

    def __call__(self, t, m, s):
        return 28630.0 * (s.q - m.q) + 220.0 * (s.qd - m.qd)


def test_simulate_says_which_loop_ran_and_why(robot, ref):
    res = simulate(Plant.of(T3KRParams(), NOMINAL), ref, _PythonOnly())
    assert res.loop == "python" and "no compiled law" in res.loop_reason
    # same law as PD: the two loops agree (the Python loop uses the same sensor, saturation and RK4 kernels)
    pd = simulate(Plant.of(T3KRParams(), NOMINAL), ref, PD(kp=28630.0, kd=220.0, dof=4))
    np.testing.assert_allclose(res.tau_cmd, pd.tau_cmd, rtol=1e-12, atol=1e-9)
    pin_plant = simulate(Plant.of(T3KRParams(), NOMINAL, backend="pinocchio"), ref.head(0.05), PD(kp=28630.0, kd=220.0, dof=4))
    assert pin_plant.loop == "python" and "has no compiled form" in pin_plant.loop_reason
    model = robot.dynamics("exact", backend="pinocchio")
    ffpd = simulate(Plant.of(T3KRParams(), NOMINAL), ref.head(0.05), make_controller("ffpd", model))
    assert ffpd.loop == "python" and "ExactDynamics has no compiled form" in ffpd.loop_reason


def test_exact_means_one_thing_whatever_the_backend(robot, ref):
    # "exact" is the closed chain's rigid-body dynamics; the backend is only how it is computed
    short = ref.head(0.05)
    a = simulate(Plant.of(T3KRParams(), NOMINAL, backend="closed_form"), short, PD(kp=28630.0, kd=220.0, dof=4))
    b = simulate(Plant.of(T3KRParams(), NOMINAL, backend="pinocchio"), short, PD(kp=28630.0, kd=220.0, dof=4))
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    np.testing.assert_allclose(a.X, b.X, atol=1e-12)


# ---- no hidden state -----------------------------------------------------------------------------
def test_forward_kinematics_does_not_depend_on_call_history(robot):
    _, q, _, _ = workspace_samples(robot, 3, seed=90)
    kin = robot.kinematics
    first = kin.forward_kinematics(q[0])
    kin.forward_kinematics(q[1])
    kin.forward_kinematics(q[2], X0=kin.forward_kinematics(q[2]))
    np.testing.assert_array_equal(kin.forward_kinematics(q[0]), first)
    # and the explicit warm start converges to the same pose (to rounding)
    np.testing.assert_allclose(kin.forward_kinematics(q[0], X0=kin.forward_kinematics(q[1])), first, atol=1e-14)


def test_closure_and_dynamics_do_not_depend_on_call_history(robot):
    from t3kr_pin import ClosedChain

    _, q, qd, _ = workspace_samples(robot, 3, seed=91)
    cc = ClosedChain(robot.chain)  # no seed: Newton from the neutral tree
    Q0 = cc.closure(q[0])
    cc.closure(q[1])
    np.testing.assert_array_equal(cc.closure(q[0]), Q0)
    dyn = robot.dynamics("exact", backend="pinocchio")
    M0, h0 = dyn.mass_and_bias(q[0], qd[0])
    dyn.terms(q[1], qd[1])
    dyn.mass_and_bias(q[2], qd[2])
    M1, h1 = dyn.mass_and_bias(q[0], qd[0])
    np.testing.assert_array_equal(M0, M1)
    np.testing.assert_array_equal(h0, h1)


# ---- import names --------------------------------------------------------------------------------
def test_the_project_does_not_install_a_top_level_control_or_trajectories_package(tmp_path):
    # run where a user would: outside the repository (pytest itself puts the repository root on sys.path)
    root = Path(__file__).resolve().parents[2]
    code = (
        "import importlib.util, json, t3kr_pin.control, t3kr_pin.trajectories\n"
        "specs = {n: getattr(importlib.util.find_spec(n), 'origin', None) for n in ('control', 'trajectories')}\n"
        "print(json.dumps([specs, t3kr_pin.control.__file__, t3kr_pin.trajectories.__file__]))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    specs, ctrl_file, traj_file = json.loads(out.stdout)
    for name, origin in specs.items():
        # python-control may be installed (then 'control' is its package); ours never is
        assert origin is None or Path(origin).resolve().parent != root / name, (name, origin)
    # the repository's own folders (imported through the t3kr_pin/control and t3kr_pin/trajectories links)
    assert Path(ctrl_file).resolve().parent == root / "control"
    assert Path(traj_file).resolve().parent == root / "trajectories"


def test_a_laws_fingerprint_follows_the_helpers_of_its_module(tmp_path, monkeypatch):
    """The compiled loop is cached under the law's fingerprint: editing only a helper the law calls (the loop
    inlines it) must give another fingerprint, else the cache would run the old helper."""
    import importlib

    from t3kr_pin.sim.kernels import law_fingerprint

    src = ("from numba import njit\n\n@njit(inline='always')\ndef helper(x):\n    return {k} * x\n\n"
           "@njit\ndef step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):\n"
           "    for j in range(tau.size):\n        tau[j] = helper(e[j])\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    prints = []
    for k in (2.0, 3.0):
        (tmp_path / "my_law.py").write_text(src.format(k=k))
        import my_law

        module = importlib.reload(my_law)
        prints.append(law_fingerprint(module.step))
        assert law_fingerprint(module.step) == prints[-1]  # deterministic
    assert prints[0] != prints[1]
