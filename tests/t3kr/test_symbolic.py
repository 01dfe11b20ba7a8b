"""The CasADi form of the closed-form dynamics against Pinocchio's closed-chain model."""

import numpy as np
import pytest

from t3kr_pin.t3kr.symbolic import loop_form

from ..oracles.t3kr_symbolic import tcp_inverse_dynamics


def _random_states(kin, rng, n):
    """Reachable poses in the workspace box, random joint rates and accelerations, as TCP motion."""
    lo, hi = kin.workspace_box()
    for _ in range(n):
        X = rng.uniform(lo, hi)
        q = kin.inverse_kinematics(X)
        qd, qdd = rng.normal(0, 3, 4), rng.normal(0, 100, 4)  # rad/s, rad/s²: beyond the cycles' peaks
        J, Jdqd = kin.velocity_terms(q, qd, X)
        yield X, q, qd, qdd, J @ qd, J @ qdd + Jdqd


@pytest.mark.parametrize("seed", [0, 1])
def test_tcp_inverse_dynamics_equals_pinocchio(robot, seed):
    # τ from the TCP motion (IK, its AD derivatives and virtual work) against Pinocchio's exact
    # closed-chain inverse dynamics at the same joint state; rounding only (τ up to ~500 N·m)
    rng = np.random.default_rng(seed)
    f = tcp_inverse_dynamics(robot.dynamics("exact", backend="closed_form"))
    pin = robot.dynamics("exact", backend="pinocchio")
    for X, q, qd, qdd, Xd, Xdd in _random_states(robot.kinematics, rng, 15):
        m = rng.uniform(0.0, 0.3)
        tau, q_s, qd_s, qdd_s, c = (np.array(v).ravel() for v in f(X, Xd, Xdd, m))
        np.testing.assert_allclose(q_s, q, atol=1e-12)
        np.testing.assert_allclose(qd_s, qd, atol=1e-11)
        np.testing.assert_allclose(qdd_s, qdd, atol=1e-9)
        np.testing.assert_allclose(tau, pin.with_payload(m).inverse_dynamics(q, qd, qdd), atol=1e-9)
        assert np.all(np.abs(c) < 1)


def test_tcp_inverse_dynamics_of_the_codourey_model(robot):
    # with half of each rod at each end there is no middle mass: the Codourey model's torques
    rng = np.random.default_rng(5)
    cod = robot.dynamics("codourey")
    f = tcp_inverse_dynamics(cod)
    for X, q, qd, qdd, Xd, Xdd in _random_states(robot.kinematics, rng, 5):
        tau = np.array(f(X, Xd, Xdd, 0.1)[0]).ravel()
        np.testing.assert_allclose(tau, cod.with_payload(0.1).inverse_dynamics(q, qd, qdd), atol=1e-9)


@pytest.mark.parametrize("model", ["exact", "codourey"])
def test_loop_form_equals_pinocchio(robot, model):
    # the loop-closure form: at the joint motion of the pose the closure residuals vanish, and with
    # the multipliers that balance the platform the torques are Pinocchio's (Codourey: the closed form's)
    rng = np.random.default_rng(3)
    dyn = robot.dynamics(model, backend="closed_form") if model == "exact" else robot.dynamics(model)
    ref = robot.dynamics("exact", backend="pinocchio") if model == "exact" else dyn
    f = loop_form(dyn)
    for X, q, qd, qdd, Xd, Xdd in _random_states(robot.kinematics, rng, 10):
        m = rng.uniform(0.0, 0.3)
        lam = np.array(f(X, Xd, Xdd, q, qd, qdd, np.zeros(4), m)[4]).ravel()
        closure, balance, tau, serial, _ = (np.array(v).ravel() for v in f(X, Xd, Xdd, q, qd, qdd, lam, m))
        # Φ [m²] to rounding; Φ̇, Φ̈ scale with the rates (up to ~3 m/s, ~300 m/s² at the rod)
        assert np.abs(closure[:4]).max() < 1e-14 and np.abs(closure[4:8]).max() < 1e-13 and np.abs(closure[8:]).max() < 1e-11
        assert np.abs(balance).max() < 1e-10
        np.testing.assert_allclose(tau, ref.with_payload(m).inverse_dynamics(q, qd, qdd), atol=1e-9)
        assert np.all(serial > 0)  # elbow out
    # a joint motion that is not the pose's is seen: one joint 1 mrad off
    q_bad = q + np.array([1e-3, 0, 0, 0])
    closure = np.array(f(X, Xd, Xdd, q_bad, qd, qdd, lam, m)[0]).ravel()
    assert abs(closure[0]) > 1e-5 and np.abs(closure[1:4]).max() < 1e-14
