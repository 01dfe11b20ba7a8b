"""Closed-form kinematics against finite differences, Pinocchio's tree and round trips."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from t3kr_pin import ArgumentError, WorkspaceError

from ..conftest import workspace_samples
from ..oracles import t3kr_kinematics as oracle


def test_workspace_box_is_well_conditioned(robot):
    # the requirement: the workspace is reachable with margin from singularities
    X, q, _, _ = workspace_samples(robot, 4000, seed=1)
    cond = robot.kinematics.condition_number(q, X)
    assert cond.max() < 50.0


@settings(max_examples=200, deadline=None, derandomize=True)  # reproducible in CI
@given(
    st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.84, -0.64), st.floats(-0.3, 0.3)
)
def test_fk_inverts_ik(robot, x, y, z, psi):
    X = np.array([x, y, z, psi])
    q = robot.inverse_kinematics(X)
    np.testing.assert_allclose(robot.forward_kinematics(q), X, atol=1e-12)


def test_jacobian_matches_finite_differences(robot):
    _, q, qd, _ = workspace_samples(robot, 30, seed=2)
    h = 1e-6
    for k in range(len(q)):
        J = robot.jacobian(q[k])
        Jfd = np.column_stack(
            [
                (robot.forward_kinematics(q[k] + h * e) - robot.forward_kinematics(q[k] - h * e)) / (2 * h)
                for e in np.eye(4)
            ]
        )
        # central differences: truncation ~h^2 * |X'''| ~ 1e-10, rounding ~1e-16/h ~ 1e-10
        np.testing.assert_allclose(J, Jfd, atol=1e-7 * np.abs(J).max())


def test_acceleration_bias_matches_finite_differences(robot):
    _, q, qd, _ = workspace_samples(robot, 30, seed=3)
    kin = robot.kinematics
    h = 1e-6
    for k in range(len(q)):
        Jd_fd = (kin.jacobian(q[k] + h * qd[k]) - kin.jacobian(q[k] - h * qd[k])) / (2 * h)
        bias = kin.acceleration_bias(q[k], qd[k])
        np.testing.assert_allclose(bias, Jd_fd @ qd[k], atol=1e-6 * max(1.0, np.abs(bias).max()))
        J, Jd = oracle.jacobian_derivative(kin, q[k], qd[k], kin.forward_kinematics(q[k]))
        np.testing.assert_allclose(Jd @ qd[k], bias, atol=1e-10 * max(1.0, np.abs(bias).max()))


def test_batched_ik_matches_single(robot):
    X, q, qd, _ = workspace_samples(robot, 50, seed=4)
    kin = robot.kinematics
    for k in range(50):
        J, bias = kin.velocity_terms(q[k], qd[k], X[k])  # compiled single-configuration kernel
        np.testing.assert_allclose(J, kin.jacobian(q[k:k + 1], X[k:k + 1])[0], atol=1e-13)
        np.testing.assert_allclose(bias, kin.acceleration_bias(q[k:k + 1], qd[k:k + 1], X[k:k + 1])[0], atol=1e-12)
        # the single-pose (compiled) and batched (NumPy) paths are separate implementations
        np.testing.assert_allclose(robot.inverse_kinematics(X[k]), q[k], atol=1e-14)


def test_closure_closes_the_loops_and_puts_the_tcp_at_fk(robot):
    X, q, _, _ = workspace_samples(robot, 50, seed=5)
    model = robot.pinocchio_model
    data = model.createData()
    tcp = model.getFrameId("tcp")
    for k in range(len(q)):
        Q = robot.closure(q[k])
        assert np.abs(robot.closed_chain.residual(Q)).max() < 1e-10
        pin.framesForwardKinematics(model, data, Q)
        # the Pinocchio tree (an independent path from the joint angles) puts the TCP at FK's pose
        np.testing.assert_allclose(data.oMf[tcp].translation, X[k, :3], atol=1e-12)


def test_closure_velocity_and_acceleration_match_finite_differences(robot):
    _, q, qd, qdd = workspace_samples(robot, 10, seed=6)
    cc = robot.closed_chain
    model = robot.pinocchio_model
    h = 1e-5
    for k in range(len(q)):
        Q = robot.closure(q[k])
        Qd = robot.closure_velocity(q[k], qd[k])
        assert np.abs(cc.constraint_jacobian(Q) @ Qd).max() < 1e-12
        Qp, Qm = robot.closure(q[k] + h * qd[k]), robot.closure(q[k] - h * qd[k])
        np.testing.assert_allclose(pin.difference(model, Qm, Qp) / (2 * h), Qd, atol=1e-7 * np.abs(Qd).max())
        # acceleration: second difference along the curve q(t) = q + qd t + qdd t^2 / 2
        Qdd = robot.closure_acceleration(q[k], qd[k], qdd[k])
        qp = q[k] + h * qd[k] + 0.5 * h * h * qdd[k]
        qm = q[k] - h * qd[k] + 0.5 * h * h * qdd[k]
        fd = (robot.closure(qp) - 2 * Q + robot.closure(qm)) / h**2
        np.testing.assert_allclose(Qdd, fd, atol=1e-4 * np.abs(Qdd).max())


def test_drift_equals_jacobian_time_variation_times_velocity(robot):
    # K̇Q̇ from classical accelerations and from Pinocchio's dJ/dt: two independent code paths
    _, q, qd, _ = workspace_samples(robot, 10, seed=7)
    cc = robot.closed_chain
    for k in range(len(q)):
        Q = robot.closure(q[k])
        S = cc.projection(Q)
        Qd = S @ qd[k]
        np.testing.assert_allclose(cc.jacobian_time_variation(Q, Qd) @ Qd, cc.drift(Q, Qd), atol=1e-10)


def test_pinocchio_constraint_models_have_the_same_null_space(robot):
    model = robot.pinocchio_model
    data = model.createData()
    cmodels = robot.constraint_models
    cdatas = pin.StdVec_RigidConstraintData()
    for cm in cmodels:
        cdatas.append(cm.createData())
    _, q, _, _ = workspace_samples(robot, 5, seed=8)
    for k in range(len(q)):
        Q = robot.closure(q[k])
        pin.forwardKinematics(model, data, Q)
        pin.computeJointJacobians(model, data, Q)
        for cm, cd in zip(cmodels, cdatas):
            cm.calc(model, data, cd)
        Kpin = pin.getConstraintsJacobian(model, data, cmodels, cdatas)
        assert Kpin.shape == (15, 19)
        assert np.linalg.matrix_rank(Kpin, tol=1e-9) == 15  # mobility 19 - 15 = 4
        S = robot.closed_chain.projection(Q)
        assert np.abs(Kpin @ S).max() < 1e-12


def test_unreachable_pose_names_the_chain(robot):
    with pytest.raises(WorkspaceError, match=r"chain \d: attachment point at .* m") as err:
        robot.inverse_kinematics([1.2, 0.0, -0.74, 0.0])
    assert err.value.chain is not None


def test_near_singular_pose_reports_the_condition_number(robot):
    # psi = 1.5 rad turns the psi link almost along chains 1/3's arms: reachable but cond(J) ~ 340
    with pytest.raises(WorkspaceError, match=r"test pose: .* cond\(J\) = 3\d\d\.\d > max_condition_number"):
        robot.kinematics.check_pose(np.array([0.0, 0.0, -0.74, 1.5]), what="test pose")
    with pytest.raises(WorkspaceError, match=r"cond\(J\) = .* > max_condition_number"):
        robot.jacobian(robot.inverse_kinematics([0.0, 0.0, -0.74, 1.5]))


def test_fk_without_assembly_raises(robot):
    with pytest.raises(WorkspaceError, match="did not converge"):
        robot.forward_kinematics(np.array([1.5, -1.5, 1.5, -1.5]))


def _random_motion(kin, seed, n):
    """``n`` poses uniform in the workspace box with random rates (σ 2) and accelerations (σ 50)."""
    rng = np.random.default_rng(seed)
    lo, hi = kin.workspace_box()
    return rng.uniform(lo, hi, (n, 4)), rng.normal(0, 2, (n, 4)), rng.normal(0, 50, (n, 4))


def test_joint_motion_equals_the_jacobian_route(robot):
    # q̇, q̈ from the loop equations row by row against J⁻¹ Ẋ and J⁻¹ (Ẍ − J̇ q̇) with J solved for
    kin = robot.kinematics
    X, Xd, Xdd = _random_motion(kin, 12, 50)
    q = kin.inverse_kinematics(X)
    qd, qdd, J = oracle.joint_motion(kin, q, X, Xd, Xdd)
    np.testing.assert_allclose(J, kin.jacobian(q, X), atol=1e-12)
    qd_ref = np.linalg.solve(J, Xd[..., None])[..., 0]
    np.testing.assert_allclose(qd, qd_ref, rtol=1e-12, atol=1e-12)
    qdd_ref = np.linalg.solve(J, (Xdd - kin.acceleration_bias(q, qd_ref, X))[..., None])[..., 0]
    np.testing.assert_allclose(qdd, qdd_ref, rtol=1e-10, atol=1e-9)


def test_compiled_joint_path_equals_ik_and_joint_motion(robot):
    # the planner's compiled pass against the NumPy batch route; its condition bound against
    # the Frobenius norms of J and J⁻¹ solved by LAPACK, and above the exact cond₂(J)
    kin = robot.kinematics
    X, Xd, Xdd = _random_motion(kin, 13, 200)
    q, qd, qdd, bound = kin.joint_path(X, Xd, Xdd)
    q_ref = kin.inverse_kinematics(X)
    qd_ref, qdd_ref, J = oracle.joint_motion(kin, q_ref, X, Xd, Xdd)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(qd, qd_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(qdd, qdd_ref, rtol=1e-11, atol=1e-10)
    frob = np.linalg.norm(J, axis=(-2, -1)) * np.linalg.norm(np.linalg.inv(J), axis=(-2, -1))
    np.testing.assert_allclose(bound, frob, rtol=1e-12)
    assert np.all(bound >= np.linalg.cond(J) * (1 - 1e-12))


def test_joint_path_names_the_time_and_chain_of_an_unreachable_sample(robot):
    kin = robot.kinematics
    X = np.tile([0.0, 0.0, -0.7, 0.0], (5, 1))
    X[3, 2] = -2.0  # far below the reach
    t = 0.0004 * np.arange(5)
    with pytest.raises(WorkspaceError, match=r"^path at t = 0\.0012 s: chain \d: attachment point at") as err:
        kin.joint_path(X, np.zeros((5, 4)), np.zeros((5, 4)), t)
    assert err.value.chain is not None
    with pytest.raises(WorkspaceError, match=r"^sample 3 of the path: chain"):
        kin.joint_path(X, np.zeros((5, 4)), np.zeros((5, 4)))
    with pytest.raises(ArgumentError, match=r"joint_path: X, Xd, Xdd have shapes \(5, 4\), \(4, 4\), \(5, 4\)"):
        kin.joint_path(X, np.zeros((4, 4)), np.zeros((5, 4)))
