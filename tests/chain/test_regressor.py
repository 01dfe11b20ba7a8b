"""The closed chain's torque regressor and its base parameters, against independent references.

References: for the T3KR, its closed-form exact dynamics (kinematics and point-mass equivalents
written by hand, no Pinocchio); for the spatial Delta (idle rod spins), the compiled chain
kernels (our own CRBA/RNEA, not Pinocchio's regressor); for the base set, a planar two-link arm
whose base parameters are derived by hand (the textbook grouping). Tolerances: the regressor is
algebra on exact quantities, so 1e-10 relative leaves four orders of magnitude over the
rounding seen (3e-16 on the T3KR, ~1e-13 on the Delta, its closure converged to 1e-12).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from t3kr_pin import T3KR, ParameterError
from t3kr_pin.chain import ExactDynamics
from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.loader import build_closed_chain
from t3kr_pin.chain.regressor import ChainRegressor, base_parameters
from t3kr_pin.t3kr.closed_form import ClosedFormDynamics

from ..robots import _inertial, _revolute, delta

FC, FV, VS = 1.5, 0.3, 0.05  # friction [N m], [N m s/rad] and its velocity scale [rad/s]


def _t3kr_states(robot, rng, m):
    out = []
    for _ in range(m):
        X = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.85, -0.7), rng.uniform(-0.5, 0.5)])
        out.append((robot.inverse_kinematics(X), rng.normal(0, 2, 4), rng.normal(0, 30, 4)))
    return [np.array(a) for a in zip(*out, strict=True)]


def test_t3kr_regressor_equals_the_closed_form_dynamics():
    robot = T3KR.load()
    dyn = robot.dynamics("exact", payload=0.1, arm_inertia_error=0.25, backend="pinocchio")
    ref = ClosedFormDynamics(robot.params, 0.1, 0.25)
    reg = ChainRegressor(dyn, coulomb_velocity_scale=VS)
    pi = reg.standard(coulomb=FC, viscous=FV)
    rng = np.random.default_rng(3)
    for q, qd, qdd in zip(*_t3kr_states(robot, rng, 8), strict=True):
        M, h = ref.mass_and_bias(q, qd)
        tau = M @ qdd + h + FC * np.tanh(qd / VS) + FV * qd
        assert np.abs(reg.matrix(q, qd, qdd) @ pi - tau).max() <= 1e-10 * np.abs(tau).max()


def test_payload_and_rotor_columns_are_what_they_name():
    robot = T3KR.load()
    reg = ChainRegressor(robot.dynamics("exact", backend="pinocchio"))
    light, heavy = (ClosedFormDynamics(robot.params, m) for m in (0.0, 0.4))
    q, qd, qdd = (a[0] for a in _t3kr_states(robot, np.random.default_rng(5), 1))
    W = reg.matrix(q, qd, qdd)
    tau = [d.mass_and_bias(q, qd)[0] @ qdd + d.mass_and_bias(q, qd)[1] for d in (light, heavy)]
    np.testing.assert_allclose(W[:, reg.names.index("payload.m")] * 0.4, tau[1] - tau[0], rtol=1e-9, atol=1e-12)
    for i, motor in enumerate(robot.chain.actuated):
        col = W[:, reg.names.index(f"{motor}.rotor")]
        np.testing.assert_array_equal(col, np.eye(4)[i] * qdd[i])
    # and the standard rotor value is the reflected rotor inertia plus the model's I_arm error
    pi = ChainRegressor(robot.dynamics("exact", arm_inertia_error=0.25, backend="pinocchio")).standard()
    expected = robot.params.reflected_rotor_inertia + 0.25 * robot.params.i_arm
    assert pi[reg.names.index("mot_1.rotor")] == pytest.approx(expected, rel=1e-12)


def test_delta_with_idle_rods_equals_the_compiled_chain_kernels():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the idle rod spins are announced
        chain = build_closed_chain(*delta())
    dyn = ExactDynamics(chain)
    ref = ChainDynamics.from_chain(chain, torque_limit=100.0)  # the limit plays no part in M, h
    reg = ChainRegressor(dyn)
    pi = reg.standard()
    rng = np.random.default_rng(7)
    for _ in range(6):
        q = chain.home + rng.uniform(-0.2, 0.2, 3)
        qd, qdd = rng.normal(0, 1, 3), rng.normal(0, 10, 3)
        M, h = ref.mass_and_bias(q, qd)
        tau = M @ qdd + h
        assert np.abs(reg.matrix(q, qd, qdd) @ pi - tau).max() <= 1e-10 * np.abs(tau).max()


def _arm2r(l1=0.3):
    """A two-link arm in the vertical x-z plane (both joints about y, gravity along -z), no loops."""
    parts = ['<?xml version="1.0"?>', '<robot name="arm2r">', '<link name="base"/>',
             _revolute("motor_1", "base", "link1", (0, 0, 0), (0, 0, 0), (0, 1, 0)),
             f'<link name="link1">{_inertial(1.2, (0.15, 0.01, 0.02), (0.002, 0.011, 0.012))}</link>',
             _revolute("motor_2", "link1", "link2", (l1, 0, 0), (0, 0, 0), (0, 1, 0)),
             f'<link name="link2">{_inertial(0.7, (0.12, -0.01, 0.015), (0.001, 0.006, 0.007))}</link>', "</robot>"]
    yaml = "closed_loop: []\ntype: []\nname_mot: [motor_1, motor_2]\nmotors:\n  gear_ratio: 5\n  rotor_inertia: 0.0002\n"
    return build_closed_chain("\n".join(parts), yaml)


def test_base_parameters_of_a_two_link_arm_are_the_textbook_grouping():
    """By hand: joints about y, so only Iyy, the in-plane first moments mx, mz, and link 2's mass through
    link 1 (a point mass l1 from joint 1: l1² m2 onto Iyy1, l1 m2 onto mx1) act; rotor 1 turns with link 1."""
    reg = ChainRegressor(ExactDynamics(_arm2r()), coulomb_velocity_scale=0.02)
    rng = np.random.default_rng(1)
    samples = rng.uniform(-2, 2, (60, 2)), rng.normal(0, 2, (60, 2)), rng.normal(0, 20, (60, 2))
    b = reg.base_parameters(*samples)
    assert b.names == (
        "link1.Iyy + 0.09 link2.m + motor_1.rotor", "link1.mx + 0.3 link2.m", "link1.mz", "link2.Iyy", "link2.mx",
        "link2.mz", "motor_1.fc", "motor_1.fv", "motor_2.rotor", "motor_2.fc", "motor_2.fv",
    )
    assert set(b.unidentifiable) == {f"link{i}.{p}" for i in (1, 2) for p in ("my", "Ixx", "Ixy", "Ixz", "Iyz", "Izz")} | {"link1.m"}
    # the base set reproduces the torques at other states
    pi = reg.standard(coulomb=0.4, viscous=0.05)
    q, qd, qdd = rng.uniform(-2, 2, (5, 2)), rng.normal(0, 2, (5, 2)), rng.normal(0, 20, (5, 2))
    W = reg.stacked(q, qd, qdd)
    np.testing.assert_allclose(b.reduce(W) @ b.of(pi), W @ pi, rtol=0, atol=1e-12 * np.abs(W @ pi).max())


def test_t3kr_base_set_reproduces_the_torques_and_does_not_depend_on_the_samples():
    robot = T3KR.load()
    reg = ChainRegressor(robot.dynamics("exact", payload=0.1, backend="pinocchio"), coulomb_velocity_scale=VS)
    rng = np.random.default_rng(11)
    small = reg.base_parameters(*_t3kr_states(robot, rng, 60))
    large = reg.base_parameters(*_t3kr_states(robot, rng, 120))
    assert small.names == large.names and 0 < small.size < reg.size
    pi = reg.standard(coulomb=FC, viscous=FV)
    W = reg.stacked(*_t3kr_states(robot, rng, 5))
    np.testing.assert_allclose(small.reduce(W) @ small.of(pi), W @ pi, rtol=0, atol=1e-10 * np.abs(W @ pi).max())


def test_bad_input_is_named():
    robot = T3KR.load()
    with pytest.raises(ParameterError, match="needs an ExactDynamics"):
        ChainRegressor(robot.dynamics("codourey"))
    reg = ChainRegressor(robot.dynamics("exact", backend="pinocchio"))
    with pytest.raises(ParameterError, match="expected 4 finite values"):
        reg.matrix(np.zeros(3), np.zeros(4), np.zeros(4))
    with pytest.raises(ParameterError, match="coulomb_velocity_scale"):
        ChainRegressor(robot.dynamics("exact", backend="pinocchio"), coulomb_velocity_scale=-1.0)
    with pytest.raises(ParameterError, match="permutation"):
        base_parameters(np.ones((4, 3)), ["a", "b", "c"], order=[0, 0, 1])
