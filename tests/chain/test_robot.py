"""Any robot as a value (``Robot``): the T3KR and loaded chains behind one interface, and the registry.

References: Pinocchio's own frame placement at the closed tree configuration (the tool's position), central
finite differences of the forward kinematics (the Jacobian), round trips (inverse kinematics), and the
T3KR's closed forms."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import ROBOTS, T3KR, ChainRobot, ClosedChain, Robot, load_closed_chain, load_robot
from t3kr_pin.control import make_controller
from t3kr_pin.errors import ModelFileError, ParameterError, WorkspaceError
from t3kr_pin.robots import robot_files


def _load(name, **kw):
    with warnings.catch_warnings():  # the Delta's idle rod spins are announced
        warnings.simplefilter("ignore")
        return load_robot(name, **kw)


@pytest.fixture(scope="module", params=["delta", "five_bar"])
def chain_robot(request):
    return _load(request.param)


def _near_home(robot, seed, scale=0.05):
    return robot.home + scale * np.random.default_rng(seed).standard_normal(robot.dof)


def test_the_registry_names_every_robot_and_each_is_a_robot():
    assert ROBOTS == ("t3kr", "delta", "five_bar")
    assert isinstance(_load("t3kr"), T3KR) and isinstance(_load("delta"), ChainRobot)
    for name in ROBOTS:
        r = _load(name)
        assert isinstance(r, Robot) and r.name == name and r.dof == len(r.actuated) == r.home.size


def test_the_tool_is_where_pinocchio_puts_its_frame_on_the_closed_tree(chain_robot):
    r = chain_robot
    axes = ["xyz".index(a) for a in r.task_axes]
    closure = ClosedChain(r.chain)
    data = r.chain.model.createData()
    fid = r.chain.model.getFrameId(r.tool_frame)
    for seed in range(4):
        q = _near_home(r, seed)
        Q = closure.closure(q, Q0=r.chain.home_tree)
        pin.framesForwardKinematics(r.chain.model, data, Q)
        np.testing.assert_allclose(r.forward_kinematics(q), data.oMf[fid].translation[axes], atol=1e-12)


def test_the_jacobian_is_the_derivative_of_the_forward_kinematics(chain_robot):
    r = chain_robot
    h = 1e-4
    for seed in range(3):
        q = _near_home(r, seed)
        J = r.jacobian(q)
        fd = np.stack([(r.forward_kinematics(q + h * e) - r.forward_kinematics(q - h * e)) / (2 * h) for e in np.eye(r.dof)], 1)
        # central differences: truncation h^2 |X'''|/6 ~ 2e-9 (|X'''| ~ 1 m/rad^3); the closure behind each
        # evaluation converges to ~1e-13 m, which the quotient turns into ~1e-9
        np.testing.assert_allclose(J, fd, rtol=0.0, atol=1e-8)


def test_inverse_kinematics_returns_the_pose_it_was_given(chain_robot):
    r = chain_robot
    for seed in range(4):
        q = _near_home(r, 10 + seed, 0.08)
        X = r.forward_kinematics(q)
        q_ik = r.inverse_kinematics(X)
        np.testing.assert_allclose(r.forward_kinematics(q_ik), X, atol=1e-10)
        np.testing.assert_allclose(q_ik, q, atol=1e-8)  # square and near home: the same branch


def test_a_planar_robot_has_a_planar_task_and_a_spatial_one_a_spatial_task():
    five, delta = _load("five_bar"), _load("delta")
    assert five.task_axes == ("x", "y") and delta.task_axes == ("x", "y", "z")
    J3 = five._full_jacobian(five.home)  # the full 3-row Jacobian: the dropped axis does not move
    assert np.abs(J3[2]).max() < 1e-15 * np.abs(J3).max() + 1e-300


def test_the_t3kr_is_a_robot_through_its_closed_forms():
    r = _load("t3kr")
    assert r.task_axes == ("x", "y", "z", "psi") and r.tool_frame == "tcp" and r.dof == T3KR.DOF
    np.testing.assert_allclose(r.forward_kinematics(r.home), r.kinematics.home, atol=1e-14)
    lim = r.limits
    assert lim.joint_torque == pytest.approx(r.params.motor_torque_limit * r.params.gear_ratio)
    lo, hi = lim.workspace
    assert np.all(lo < r.kinematics.home) and np.all(r.kinematics.home < hi)
    X = r.kinematics.home + np.array([0.05, -0.03, 0.02, 0.1])
    np.testing.assert_allclose(r.forward_kinematics(r.inverse_kinematics(X, guess=r.home)), X, atol=1e-12)


def test_a_controller_takes_its_joint_count_and_model_from_the_robot():
    five, delta = _load("five_bar"), _load("delta")
    assert make_controller("pd", five).gains()["kp"].shape == (2,)
    ctrl = make_controller("erise+", delta, lambda1=50.0)
    assert ctrl.model.n == 3 and ctrl.model is delta.dynamics("exact")


def test_files_load_the_same_robot_as_the_name():
    urdf, yaml = robot_files("five_bar")
    a, b = _load("five_bar"), _load(str(urdf), yaml=yaml)
    assert b.name == "five_bar" and b.actuated == a.actuated
    np.testing.assert_array_equal(a.forward_kinematics(a.home), b.forward_kinematics(b.home))


def test_what_a_robot_cannot_do_is_refused_in_one_line():
    with pytest.raises(ModelFileError, match=r"no robot 'kuka': expected one of \['t3kr', 'delta', 'five_bar'\]"):
        load_robot("kuka")
    with pytest.raises(ModelFileError, match=r"tool_frame 'gripper' is not a frame of the URDF; its links: \["):
        _load("five_bar", tool_frame="gripper")
    with pytest.raises(ModelFileError, match=r"holding the home pose against gravity takes .* N m at joint 'motor_\d', "
                                             r"beyond the torque limit 0\.001 N m"):
        _load("delta", torque_limit=1e-3)
    urdf, yaml = robot_files("five_bar")
    bare = load_closed_chain(urdf, yaml)
    bare.payload_frame = None
    with pytest.raises(ParameterError, match=r"has no tool frame, so forward_kinematics has nothing to compute"):
        ChainRobot(bare, name="bare").forward_kinematics(bare.home)
    five = _load("five_bar")
    with pytest.raises(WorkspaceError, match=r"five_bar: inverse_kinematics cannot reach X = \[5\. 5\.\] m"):
        five.inverse_kinematics([5.0, 5.0])
    with pytest.raises(ModelFileError, match="takes no yaml, tool_frame or torque_limit"):
        load_robot("t3kr", tool_frame="tcp")


def test_another_frame_of_the_urdf_can_be_the_tool():
    """tool_frame= makes any URDF frame the tool: its position is Pinocchio's placement of that frame on the
    closed tree, and its payload sits there (the dynamics with a payload differ from those without)."""
    robot = _load("five_bar", tool_frame="end_right")
    assert robot.tool_frame == "end_right"
    closure, data = ClosedChain(robot.chain), robot.chain.model.createData()
    q = _near_home(robot, 3)
    pin.framesForwardKinematics(robot.chain.model, data, closure.closure(q, Q0=robot.chain.home_tree))
    np.testing.assert_allclose(robot.forward_kinematics(q), data.oMf[robot.chain.model.getFrameId("end_right")].translation[:2],
                               atol=1e-12)
    heavy = robot.dynamics("exact", payload=0.5)
    assert np.abs(heavy.mass_matrix(q) - robot.dynamics("exact").mass_matrix(q)).max() > 1e-3
