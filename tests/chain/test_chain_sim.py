"""Any loaded chain simulated and controlled: the compiled chain dynamics against Pinocchio, energy,
the two loops against each other, five controllers on robots of our own, and ruckig's joint motion."""

import pickle
import warnings

import numpy as np
import pytest

from t3kr_pin import PlantParams, load_closed_chain
from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.dynamics import ExactDynamics
from t3kr_pin.chain.loader import build_closed_chain
from t3kr_pin.control import make_controller
from t3kr_pin.errors import ArgumentError, ParameterError, PlanningError
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import joint_motion

from ..robots import delta, five_bar

_DATA = __import__("pathlib").Path(__file__).parents[1] / "data"
_EXAMPLES = __import__("pathlib").Path(__file__).parents[2] / "examples" / "robots"


def _files(name):
    if name.startswith("fourbar"):
        return (_DATA / f"{name}.urdf").read_text(), (_DATA / f"{name}.yaml").read_text()
    return {"delta": delta(), "five_bar": five_bar(), "five_bar_ball": five_bar(spherical_elbow=True)}[name]


def _chain(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # idle freedoms are announced by the loader; expected here
        return build_closed_chain(*_files(name))


ROBOTS = ["delta", "five_bar", "five_bar_ball", "fourbar", "fourbar_idle"]


@pytest.fixture(scope="module", params=ROBOTS)
def pair(request):
    ch = _chain(request.param)
    return request.param, ChainDynamics.from_chain(ch, torque_limit=50.0), ExactDynamics(ch)


def _states(dyn, rng, k=4, spread=0.08):
    for _ in range(k):
        yield dyn.home + spread * rng.standard_normal(dyn.n), rng.standard_normal(dyn.n)


def test_compiled_chain_equals_pinocchio(pair):
    """M, h = C q̇ + G, G and C q̇ of the kernels equal ExactDynamics (Pinocchio) to 1e-10 relative
    (both are exact; rounding of the closure at 1e-12 and of the projections leaves ~1e-13)."""
    name, dyn, ex = pair
    rng = np.random.default_rng(3)
    for q, qd in _states(dyn, rng):
        M, h = dyn.mass_and_bias(q, qd)
        Me, he = ex.mass_and_bias(q, qd)
        scale = max(np.abs(he).max(), np.abs(Me).max() * max(1.0, np.abs(qd).max() ** 2))
        np.testing.assert_allclose(M, Me, rtol=0, atol=1e-10 * np.abs(Me).max(), err_msg=name)
        np.testing.assert_allclose(h, he, rtol=0, atol=1e-10 * scale, err_msg=name)
        Mc, C, G = dyn.terms(q, qd)
        np.testing.assert_allclose(G, ex.gravity(q), rtol=0, atol=1e-10 * max(np.abs(G).max(), 1e-3), err_msg=name)
        np.testing.assert_allclose(C @ qd + G, he, rtol=0, atol=1e-10 * scale, err_msg=name)


@pytest.mark.parametrize("name, proximal", [("delta", False), ("five_bar", True)])
def test_forward_dynamics_equal_pinocchio_constraint_dynamics(name, proximal):
    """A second route: Pinocchio's own constraintDynamics on the tree (no projection; the rods' spins
    resolved by it) gives the same accelerations (proximal for the planar loop's redundant row)."""
    ch = _chain(name)
    dyn, ex = ChainDynamics.from_chain(ch, torque_limit=50.0), ExactDynamics(ch)
    rng = np.random.default_rng(5)
    for q, qd in _states(dyn, rng):
        tau = rng.standard_normal(dyn.n)
        a = dyn.forward_dynamics(q, qd, tau)
        ref = ex.constraint_forward_dynamics(q, qd, tau, proximal=proximal)
        np.testing.assert_allclose(a, ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["delta", "five_bar"])
def test_christoffel_coriolis_makes_mdot_minus_2c_skew(name):
    """``Ṁ − 2C`` is skew, to 1e-6 of ``Ṁ`` (Ṁ by central differences of M along q̇, step 1e-5 s: truncation
    ~1e-10, and the 1e-12 closure tolerance over the step up to ~1e-7; measured 4e-10 to 4e-8)."""
    dyn = ChainDynamics.from_chain(_chain(name), torque_limit=50.0)
    rng = np.random.default_rng(7)
    for q, qd in _states(dyn, rng, k=3):
        eps = 1e-5
        Md = (dyn.mass_matrix(q + eps * qd) - dyn.mass_matrix(q - eps * qd)) / (2 * eps)
        _, C, _ = dyn.terms(q, qd)
        N = Md - 2 * C
        assert np.abs(N + N.T).max() <= 1e-6 * np.abs(Md).max()


def _free_run(dyn, duration=0.1, substeps=4):
    """Zero torque (PD with zero gains), no friction, no noise: the chain starts at 0.5 rad/s per motor
    (the reference's first rate) and moves freely under gravity."""
    from t3kr_pin.trajectories import JointReference

    pp = PlantParams(noise_std=0.0, coulomb_friction=0.0, viscous_friction=0.0, substeps=substeps)
    n = int(round(duration / pp.control_period)) + 1
    t = pp.control_period * np.arange(n)
    q = np.tile(dyn.home + 0.05, (n, 1))
    z, X = np.zeros_like(q), np.zeros((n, 3))
    ref = JointReference(t, q, z + 0.5, z, X, X, X, np.zeros(n), [])
    return simulate(Plant.of(dyn, pp), ref, make_controller("pd", None, kp=0.0, kd=0.0, dof=dyn.n), max_error=10.0)


@pytest.mark.parametrize("name", ["delta", "five_bar"])
def test_free_motion_conserves_energy(name):
    """Kinetic (½ q̇ᵀ M q̇, the compiled M) plus potential energy (Pinocchio's, of the closed tree)
    stays constant to 1e-9 of the largest kinetic energy over 0.1 s of free motion (RK4 at 0.1 ms:
    its error per step is ~(ω h)⁵; measured 1e-12 on the Delta)."""
    ch = _chain(name)
    dyn, ex = ChainDynamics.from_chain(ch, torque_limit=50.0), ExactDynamics(ch)
    r = _free_run(dyn)
    E = np.array([0.5 * qd @ dyn.mass_matrix(q) @ qd + ex.potential_energy(q) for q, qd in zip(r.q[::50], r.qd[::50])])
    kinetic = max(0.5 * qd @ dyn.mass_matrix(q) @ qd for q, qd in zip(r.q[::50], r.qd[::50]))
    assert kinetic > 1e-3  # it moved
    assert np.abs(E - E[0]).max() <= 1e-9 * kinetic


def _cycle(dyn, dwell=0.05):
    h = dyn.home
    return joint_motion(np.array([h, h + 0.15, h - 0.1, h]), 3.0, 30.0, 600.0, 0.4e-3, dwell=dwell, points=dyn.points)


@pytest.mark.parametrize("name", ["five_bar", "delta"])
def test_compiled_and_python_loops_compute_the_same_run(name):
    """Without friction (whose tanh at 1e-3 rad/s amplifies rounding near rest), the compiled loop and
    the Python loop (the controller in Python, the plant advanced by ``chain_advance``) agree to 1e-11."""
    dyn = ChainDynamics.from_chain(_chain(name), torque_limit=20.0)
    ref = _cycle(dyn).head(0.3)
    pp = PlantParams(coulomb_friction=0.0, viscous_friction=0.0)
    for ctrl in (make_controller("pd", None, kp=200.0, kd=5.0, dof=dyn.n), make_controller("erise+", dyn, lambda1=50, lambda2=5, ks=2, beta=0.5, delta=0.0)):
        a = simulate(Plant.of(dyn, pp), ref, ctrl)
        b = simulate(Plant.of(dyn, pp), ref, ctrl, compiled=False)
        assert (a.loop, b.loop) == ("compiled", "python")
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-11)
        np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=0, atol=1e-9 * np.abs(a.tau_cmd).max())


GAINS = {
    "pd": dict(kp=200.0, kd=5.0), "pd+": dict(kp=200.0, kd=5.0), "ct": dict(),
    "rise": dict(lambda1=50.0, lambda2=5.0, ks=2.0, beta=0.5), "erise+": dict(lambda1=50.0, lambda2=5.0, ks=2.0, beta=0.5, delta=0.0),
}


@pytest.mark.parametrize("name", ["five_bar", "delta"])
def test_five_controllers_track_a_loaded_chain(name):
    """PD, PD+, CT, RISE and ERISE+ run on the exact plant with the default friction and noise without
    failing; without them, the laws that use the exact model (PD+, CT, ERISE+) track at least 20x better
    than PD, whose error is the dynamics it ignores (measured: 75-1900x; a wrong M, C or G breaks this)."""
    dyn = ChainDynamics.from_chain(_chain(name), torque_limit=20.0)
    ref = _cycle(dyn)
    quiet = PlantParams(noise_std=0.0, coulomb_friction=0.0, viscous_friction=0.0)
    rmse = {}
    for c, g in GAINS.items():
        model = dyn if c in ("pd+", "ct", "erise+") else None
        ctrl = make_controller(c, model, **g, **({} if model is not None else {"dof": dyn.n}))
        r = simulate(Plant.of(dyn, PlantParams()), ref, ctrl)
        assert r.loop == "compiled" and not r.failed, (c, r.failure)
        rmse[c] = simulate(Plant.of(dyn, quiet), ref, ctrl).metrics().rmse_q_deg
    assert max(rmse["pd+"], rmse["ct"], rmse["erise+"]) < rmse["pd"] / 20, rmse


def test_payload_moves_the_recorded_point_and_pickles():
    """The payload frame's position is recorded as X (equal to the kernels' point at the true q), and a
    ChainDynamics survives pickling (it holds arrays only)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ch = load_closed_chain(_EXAMPLES / "delta" / "robot.urdf", _EXAMPLES / "delta" / "robot.yaml")
    dyn = ChainDynamics.from_chain(ch, torque_limit=20.0, payload=0.05)
    back = pickle.loads(pickle.dumps(dyn))
    q = dyn.home + 0.03
    np.testing.assert_array_equal(back.mass_matrix(q), dyn.mass_matrix(q))
    heavier = dyn.with_payload(0.5)
    assert heavier.mass_matrix(q)[0, 0] > dyn.mass_matrix(q)[0, 0]
    ref = _cycle(dyn).head(0.2)
    r = simulate(Plant.of(dyn, PlantParams()), ref, make_controller("ct", dyn))
    X, _ = dyn.points(r.q[-3:])
    np.testing.assert_allclose(r.X[-3:], X, atol=1e-12)


def test_example_robot_files_are_the_test_generators():
    """``examples/robots/*`` are tests/robots.py's robots plus a payload frame (one source of their geometry)."""
    for name, files in (("delta", delta()), ("five_bar", five_bar())):
        assert (_EXAMPLES / name / "robot.urdf").read_text() == files[0]
        assert (_EXAMPLES / name / "robot.yaml").read_text().startswith(files[1].rstrip("\n"))


def test_bad_chain_inputs_are_named():
    ch = _chain("five_bar")
    with pytest.raises(ParameterError, match=r"torque_limit = -1.*expected a finite limit > 0"):
        ChainDynamics.from_chain(ch, torque_limit=-1.0)
    dyn = ChainDynamics.from_chain(ch, torque_limit=20.0)
    with pytest.raises(ParameterError, match=r"declares no payload_frame"):
        dyn.with_payload(0.1)
    with pytest.raises(ParameterError, match=r"q = .*expected 2 finite values \['motor_left', 'motor_right'\]"):
        dyn.mass_matrix(np.zeros(3))
    ref = _cycle(ChainDynamics.from_chain(_chain("delta"), torque_limit=20.0)).head(0.05)
    with pytest.raises(ArgumentError, match=r"reference.q has 3 columns; the plant chain .* has 2 actuated joints"):
        simulate(Plant.of(dyn), ref, make_controller("pd", None, dof=3))
    with pytest.raises(ParameterError, match=r"floating base cannot be simulated"):
        from t3kr_pin.chain.kernels import chain_data

        chain_data(__import__("dataclasses").replace(ch, floating_base=True))


def test_joint_motion_respects_its_limits_and_rests_at_the_waypoints():
    W = np.array([[0.0, 0.0], [0.4, -0.2], [0.1, 0.3]])
    vmax, amax, jmax = np.array([2.0, 1.5]), 20.0, 400.0
    ref = joint_motion(W, vmax, amax, jmax, 1e-3, dwell=0.02)
    assert np.all(np.abs(ref.qd) <= vmax * (1 + 1e-9)) and np.all(np.abs(ref.qdd) <= amax * (1 + 1e-9))
    # the samples integrate: q̇ is the derivative of q to the profile's O(dt²) (trapezoid on a jerk-limited profile)
    np.testing.assert_allclose(np.diff(ref.q, axis=0), 0.5 * 1e-3 * (ref.qd[1:] + ref.qd[:-1]), atol=1e-3 ** 3 * jmax)
    np.testing.assert_array_equal(ref.q[0], W[0])
    np.testing.assert_allclose(ref.q[-1], W[-1], atol=1e-12)
    assert np.all(ref.qd[-20:] == 0.0)
    with pytest.raises(PlanningError, match=r"max_jerk = -1; expected a positive scalar or 2 positive values"):
        joint_motion(W, 1.0, 1.0, -1, 1e-3)
    with pytest.raises(PlanningError, match=r"waypoints have shape \(1, 2\)"):
        joint_motion(W[:1], 1.0, 1.0, 1.0, 1e-3)


def test_pinocchio_exact_dynamics_as_the_controllers_model_runs_as_the_compiled_one():
    """A chain's Pinocchio ExactDynamics (no recipe) as computed torque's model: simulate copies it (it used to
    fail on pickling), runs the Python loop, and tracks as the compiled chain model does, the two models being
    equal to ~1e-13 (the runs then differ by the loop's rounding, fed back: 1e-9 rad is 1e4 times it)."""
    ch = _chain("five_bar")
    dyn = ChainDynamics.from_chain(ch, torque_limit=20.0)
    ref = _cycle(dyn).head(0.2)
    pp = PlantParams(noise_std=0.0, coulomb_friction=0.0, viscous_friction=0.0)
    a = simulate(Plant.of(dyn, pp), ref, make_controller("ct", ExactDynamics(ch)))
    b = simulate(Plant.of(dyn, pp), ref, make_controller("ct", dyn))
    assert a.loop == "python" and "not a compiled chain model" in a.loop_reason and b.loop == "compiled"
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    with pytest.raises(TypeError, match=r"cannot be pickled .* use the chain's compiled ChainDynamics"):
        pickle.dumps(ExactDynamics(ch))


def test_a_chain_without_a_tool_frame_has_no_cartesian_metrics_rather_than_zero():
    """The collection's files name no payload frame: the run records the base origin, so its Cartesian error is
    refused (None), never the 0.000 mm it used to read; the joint metrics are those of the same chain with one."""
    import dataclasses

    with_tool = load_closed_chain(_EXAMPLES / "five_bar" / "robot.urdf", _EXAMPLES / "five_bar" / "robot.yaml")
    assert with_tool.payload_frame == "end_left"
    bare = dataclasses.replace(with_tool, payload_frame=None)
    pp = PlantParams(noise_std=0.0)
    runs = []
    for ch in (with_tool, bare):
        dyn = ChainDynamics.from_chain(ch, torque_limit=20.0)
        ref = _cycle(dyn).head(0.2)
        runs.append(simulate(Plant.of(dyn, pp), ref, make_controller("pd", dyn, kp=200.0, kd=5.0)).metrics())
    assert runs[0].rmse_x_mm > 0 and runs[1].rmse_x_mm is None and runs[1].max_x_mm is None
    assert runs[1].rmse_q_deg == pytest.approx(runs[0].rmse_q_deg, rel=1e-9)
