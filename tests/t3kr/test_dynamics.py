"""Exact (Pinocchio) and Codourey dynamics: structure, energy, and each other."""

import pickle

import numpy as np
import pytest

from t3kr_pin import ParameterError

from ..conftest import workspace_samples

MODELS = ("exact", "codourey")


def make(robot, name, **kw):
    """'exact' (Pinocchio), 'closed_form' (exact in closed form) or 'codourey'."""
    if name == "closed_form":
        return robot.dynamics("exact", backend="closed_form", **kw)
    return robot.dynamics(name, **kw)


ALL = ("exact", "closed_form", "codourey")


def rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


def test_lumped_mass_limit_equals_codourey(dumbbell_robot):
    # Forearms as point masses at both ends (rod inertia m l^2/4, no axial inertia) and the
    # symmetric articulated nacelle make the exact model *be* the Codourey model (see README):
    # agreement to rounding, asserted at 1e-9 relative on 60 random workspace states.
    exact = dumbbell_robot.dynamics("exact", backend="pinocchio")
    cod = dumbbell_robot.dynamics("codourey")
    _, q, qd, _ = workspace_samples(dumbbell_robot, 60, seed=10)
    for k in range(len(q)):
        Me, Ce, Ge = exact.terms(q[k], qd[k])
        Mc, Cc, Gc = cod.terms(q[k], qd[k])
        assert rel(Me, Mc) < 1e-9
        assert rel(Ce @ qd[k], Cc @ qd[k]) < 1e-9
        assert rel(Ge, Gc) < 1e-9
        assert rel(Ce, Cc) < 1e-9  # even the Coriolis matrices coincide


@pytest.mark.parametrize("forearm", ["rod", "dumbbell"])
def test_closed_form_exact_equals_pinocchio(robot, dumbbell_robot, forearm):
    # two independent derivations of the same rigid-body dynamics: Pinocchio on the URDF tree
    # projected through the loop Jacobian, and the three-point-mass rod equivalence in closed form
    r = robot if forearm == "rod" else dumbbell_robot
    pin_dyn = r.dynamics("exact", payload=0.1, arm_inertia_error=0.25, backend="pinocchio")
    cf = r.dynamics("exact", payload=0.1, arm_inertia_error=0.25, backend="closed_form")
    _, q, qd, qdd = workspace_samples(r, 50, seed=9)
    for k in range(len(q)):
        for a, b in zip(pin_dyn.terms(q[k], qd[k]), cf.terms(q[k], qd[k])):
            assert rel(b, a) < 1e-12
        assert rel(cf.inverse_dynamics(q[k], qd[k], qdd[k]), pin_dyn.inverse_dynamics(q[k], qd[k], qdd[k])) < 1e-12


def test_lumped_mass_limit_with_payload(dumbbell_robot):
    _, q, qd, qdd = workspace_samples(dumbbell_robot, 20, seed=11)
    exact = dumbbell_robot.dynamics("exact", payload=0.15, backend="pinocchio")
    cod = dumbbell_robot.dynamics("codourey", payload=0.15)
    for k in range(len(q)):
        assert rel(exact.inverse_dynamics(q[k], qd[k], qdd[k]), cod.inverse_dynamics(q[k], qd[k], qdd[k])) < 1e-9


def test_payload_gravity_is_its_weight_through_the_jacobian(robot):
    # closed form: a point mass m at the TCP adds m g J_z^T to G
    _, q, _, _ = workspace_samples(robot, 10, seed=12)
    for name in MODELS:
        bare, loaded = robot.dynamics(name), robot.dynamics(name, payload=0.1)
        for k in range(len(q)):
            J = robot.jacobian(q[k])
            np.testing.assert_allclose(loaded.gravity(q[k]) - bare.gravity(q[k]), 0.1 * 9.81 * J[2], atol=1e-11)


def test_realistic_forearm_codourey_overestimates_inertia(robot):
    # A uniform rod (m l^2/12) has less inertia than Codourey's dumbbell (m l^2/4), so the
    # Codourey M exceeds the exact M by a positive semi-definite matrix, G is identical
    # (same mass distribution along the rod's axis), and the gap is a few percent.
    exact, cod = robot.dynamics("exact", backend="pinocchio"), robot.dynamics("codourey")
    _, q, _, _ = workspace_samples(robot, 40, seed=13)
    gaps = []
    for k in range(len(q)):
        Me, Mc = exact.mass_matrix(q[k]), cod.mass_matrix(q[k])
        assert np.linalg.eigvalsh(Mc - Me).min() > -1e-12
        np.testing.assert_allclose(exact.gravity(q[k]), cod.gravity(q[k]), atol=1e-11)
        gaps.append(rel(Mc, Me))
    assert 0.01 < max(gaps) < 0.15


@pytest.mark.parametrize("name", ALL)
def test_mass_matrix_symmetric_positive_definite(robot, name):
    dyn = make(robot, name, payload=0.05, arm_inertia_error=0.25)
    _, q, _, _ = workspace_samples(robot, 30, seed=14)
    for k in range(len(q)):
        M = dyn.mass_matrix(q[k])
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0.1  # >= I_arm ~ 0.33 kg m^2 in this layout


@pytest.mark.parametrize("name", ALL)
def test_coriolis_matrix_makes_mdot_minus_2c_skew(robot, name):
    dyn = make(robot, name)
    _, q, qd, _ = workspace_samples(robot, 15, seed=15)
    h = 1e-6
    for k in range(len(q)):
        Mdot = (dyn.mass_matrix(q[k] + h * qd[k]) - dyn.mass_matrix(q[k] - h * qd[k])) / (2 * h)
        M, C, G = dyn.terms(q[k], qd[k])
        N = Mdot - 2 * C
        scale = np.abs(Mdot).max()
        np.testing.assert_allclose(N + N.T, 0, atol=1e-7 * scale)
        # hence qd^T C qd = 1/2 qd^T Mdot qd
        assert abs(qd[k] @ C @ qd[k] - 0.5 * qd[k] @ Mdot @ qd[k]) < 1e-7 * scale * (qd[k] @ qd[k])
        # and the matrix form agrees with the bias used by forward dynamics
        np.testing.assert_allclose(C @ qd[k] + G, dyn.mass_and_bias(q[k], qd[k])[1], atol=1e-10)


def test_gravity_is_gradient_of_pinocchio_potential(robot):
    exact = robot.dynamics("exact", payload=0.1, backend="pinocchio")
    _, q, _, _ = workspace_samples(robot, 15, seed=16)
    h = 1e-6
    for k in range(len(q)):
        grad = np.array(
            [(exact.potential_energy(q[k] + h * e) - exact.potential_energy(q[k] - h * e)) / (2 * h) for e in np.eye(4)]
        )
        np.testing.assert_allclose(exact.gravity(q[k]), grad, atol=1e-6)


@pytest.mark.parametrize("name", ALL)
def test_forward_dynamics_inverts_inverse_dynamics(robot, name):
    dyn = make(robot, name, payload=0.1)
    _, q, qd, qdd = workspace_samples(robot, 10, seed=17)
    for k in range(len(q)):
        tau = dyn.inverse_dynamics(q[k], qd[k], qdd[k])
        np.testing.assert_allclose(dyn.forward_dynamics(q[k], qd[k], tau), qdd[k], atol=1e-9 * np.abs(qdd[k]).max())


def test_exact_model_conserves_energy_under_known_torque(robot):
    # E(T) - E(0) = ∫ qd·tau dt along an RK4 integration (fixed step 0.1 ms) of the exact model
    # driven by gravity compensation plus a sinusoid. RK4's global error at this step is ~1e-10 J;
    # the work exchanged is ~1 J, so 1e-6 relative leaves margin for the trapezoid rule on the work.
    dyn = robot.dynamics("exact", payload=0.1, backend="pinocchio")
    q = robot.inverse_kinematics([0.05, -0.05, -0.74, 0.0])
    qd = np.zeros(4)
    amp = np.array([4.0, -3.0, 2.0, -1.0])

    hold = robot.dynamics("exact", payload=0.1, backend="pinocchio")

    def torque(t, q):
        return hold.gravity(q) + amp * np.sin(2 * np.pi * 3 * t)

    def f(t, x):
        return np.concatenate([x[4:], dyn.forward_dynamics(x[:4], x[4:], torque(t, x[:4]))])

    def energy(x):
        return dyn.kinetic_energy(x[:4], x[4:]) + dyn.potential_energy(x[:4])

    dt, n = 1e-4, 1500
    x = np.concatenate([q, qd])
    E0 = energy(x)
    work, p_prev = 0.0, x[4:] @ torque(0.0, x[:4])
    for i in range(n):
        t = i * dt
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        p = x[4:] @ torque(t + dt, x[:4])
        work += 0.5 * dt * (p + p_prev)
        p_prev = p
    gained = energy(x) - E0
    assert abs(gained) > 0.1  # the test exchanges real energy
    assert abs(gained - work) < 1e-6 * abs(work) + 1e-9
    assert np.abs(x[4:]).max() > 0.1  # and really moved (peak joint rate ~0.3 rad/s)


@pytest.mark.parametrize("name", ALL)
def test_dynamics_pickle_round_trip(robot, name):
    dyn = make(robot, name, payload=0.05, arm_inertia_error=0.25)
    clone = pickle.loads(pickle.dumps(dyn))
    _, q, qd, qdd = workspace_samples(robot, 3, seed=18)
    for k in range(3):
        np.testing.assert_array_equal(clone.inverse_dynamics(q[k], qd[k], qdd[k]), dyn.inverse_dynamics(q[k], qd[k], qdd[k]))
    heavier = dyn.with_payload(0.1)
    assert heavier.payload == 0.1 and type(heavier) is type(dyn)
    np.testing.assert_allclose(heavier.gravity(q[0]) - dyn.gravity(q[0]), 0.05 * 9.81 * robot.jacobian(q[0])[2], atol=1e-11)


def test_arm_inertia_error_adds_to_the_diagonal(robot):
    _, q, _, _ = workspace_samples(robot, 3, seed=19)
    for name in ALL:
        a, b = make(robot, name), make(robot, name, arm_inertia_error=0.25)
        for k in range(3):
            np.testing.assert_allclose(b.mass_matrix(q[k]) - a.mass_matrix(q[k]), 0.25 * robot.params.i_arm * np.eye(4), atol=1e-12)


def test_bad_model_name_and_payload(robot):
    with pytest.raises(ParameterError, match=r"unknown dynamics model 'rigid'; valid models: \['exact', 'codourey'\]"):
        robot.dynamics("rigid")
    with pytest.raises(ParameterError, match="payload = -1"):
        robot.dynamics("exact", payload=-1.0, backend="pinocchio")
    with pytest.raises(ParameterError, match="payload = nan"):
        robot.dynamics("codourey", payload=float("nan"))


def test_a_copied_or_pickled_model_keeps_its_backend(robot):
    """The default backend is the closed form; a Pinocchio-backed model stays Pinocchio-backed when copied or pickled."""
    import copy
    import pickle

    from t3kr_pin.chain.dynamics import ExactDynamics
    from t3kr_pin.t3kr.closed_form import ClosedFormDynamics

    assert isinstance(robot.dynamics("exact"), ClosedFormDynamics)
    pin_model = robot.dynamics("exact", payload=0.1, backend="pinocchio")
    for twin in (copy.deepcopy(pin_model), pickle.loads(pickle.dumps(pin_model))):
        assert isinstance(twin, ExactDynamics) and twin.payload == 0.1
