"""The generic loader: committed files, a serial robot, and every bad input's message."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import T3KR, ExactDynamics, LoopClosureError, ModelFileError, T3KRParams, load_closed_chain
from t3kr_pin.errors import ModelFileWarning
from t3kr_pin.t3kr.urdf_gen import urdf_text, yaml_text

ROOT = Path(__file__).resolve().parents[2]
URDF = ROOT / "urdf" / "t3kr.urdf"
YAML = ROOT / "urdf" / "t3kr.yaml"


def test_committed_files_equal_generator_output():
    assert URDF.read_text() == urdf_text()
    assert YAML.read_text() == yaml_text()


def test_loading_the_files_equals_the_packaged_default(robot):
    from_files = T3KR.load(URDF, YAML)
    assert from_files.pinocchio_model.nq == 19 and from_files.pinocchio_model.nv == 19
    assert len(from_files.constraint_models) == 5
    q = robot.inverse_kinematics([0.1, 0.2, -0.7, 0.1])
    a, b = from_files.dynamics("exact", backend="pinocchio"), robot.dynamics("exact", backend="pinocchio")
    np.testing.assert_array_equal(a.mass_matrix(q), b.mass_matrix(q))
    # the rotor inertia from the yaml's motors section sits on the actuated joints
    arm = np.array(from_files.pinocchio_model.armature)
    np.testing.assert_allclose(arm[from_files.chain.idx_v], 10.0**2 * 0.000969)
    assert np.count_nonzero(arm) == 4


def _serial_urdf():
    import importlib.metadata as md  # example-robot-data 6 ships the files but no Python module

    dist = md.distribution("example-robot-data")
    for f in dist.files:
        if str(f).endswith("ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f))
    raise FileNotFoundError("ur5_robot.urdf not found in example-robot-data")


def test_interface_on_a_serial_robot_matches_pinocchio():
    path = _serial_urdf()
    chain = load_closed_chain(path)
    assert chain.loops == [] and len(chain.actuated) == 6
    dyn = ExactDynamics(chain)
    model, data = pin.buildModelFromUrdf(str(path)), None
    data = model.createData()
    rng = np.random.default_rng(20)
    for _ in range(10):
        q, v, a = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(dyn.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, v, a), pin.rnea(model, data, q, v, a), atol=1e-10)
        np.testing.assert_allclose(dyn.gravity(q), pin.computeGeneralizedGravity(model, data, q), atol=1e-12)
        C = pin.computeCoriolisMatrix(model, data, q, v)
        np.testing.assert_allclose(dyn.coriolis(q, v), C, atol=1e-12)


# ---- bad input ----------------------------------------------------------------------------
@pytest.fixture()
def files(tmp_path):
    u, y = tmp_path / "r.urdf", tmp_path / "r.yaml"
    u.write_text(URDF.read_text())
    y.write_text(YAML.read_text())
    return u, y


def test_missing_urdf(tmp_path):
    with pytest.raises(ModelFileError, match=r"URDF file '.*nothere.urdf' does not exist"):
        load_closed_chain(tmp_path / "nothere.urdf", YAML)


def test_malformed_urdf(files):
    u, y = files
    u.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelFileError, match=r"URDF file '.*r.urdf' could not be parsed"):
        load_closed_chain(u, y)


_TREE = (
    "<robot name='x'>{links}"
    "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/><limit effort='1' velocity='1' lower='-1' upper='1'/></joint>"
    "{joints}</robot>"
)
_LINK = "<link name='{}'><inertial><mass value='1'/><inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link>"


@pytest.mark.parametrize(
    "links, joints, message",
    [
        ("ab" "b", "", r"link 'b' is defined twice; link names must be unique"),
        ("abc", "<joint name='j1' type='fixed'><parent link='b'/><child link='c'/></joint>", r"joint 'j1' is defined twice"),
        ("ab", "<joint name='j2' type='fixed'><parent link='z'/><child link='b'/></joint>", r"joint 'j2' has parent link 'z', which is not a <link>"),
        ("abc", "<joint name='j2' type='fixed'><parent link='c'/><child link='b'/></joint>", r"link 'b' is the child of both joint 'j1' and joint 'j2'.*loop in the YAML"),
        ("abc", "", r"2 root links \['a', 'c'\]; a URDF tree has exactly one"),
    ],
)
def test_urdf_structure_errors_name_the_element(tmp_path, links, joints, message):
    # urdfdom refuses these too, but says only "not a valid URDF model" (its reason goes to stderr)
    u = tmp_path / "r.urdf"
    u.write_text(_TREE.format(links="".join(_LINK.format(n) for n in links), joints=joints))
    with pytest.raises(ModelFileError, match=rf"URDF file '.*r.urdf': {message}"):
        load_closed_chain(u)


def test_missing_yaml(files):
    u, y = files
    with pytest.raises(ModelFileError, match=r"loop-closure YAML file '.*none.yaml' does not exist"):
        load_closed_chain(u, y.parent / "none.yaml")


def test_malformed_yaml(files):
    u, y = files
    y.write_text("closed_loop: [[a, b]\n type: :")
    with pytest.raises(ModelFileError, match=r"loop-closure YAML '.*r.yaml' is malformed"):
        load_closed_chain(u, y)


def test_yaml_without_required_key(files):
    u, y = files
    y.write_text(YAML.read_text().replace("name_mot:", "motors_list:"))
    with pytest.raises(ModelFileError, match=r"has no key 'name_mot'"):
        load_closed_chain(u, y)


def test_loop_frame_that_does_not_exist(files):
    u, y = files
    y.write_text(YAML.read_text().replace("[forearm_2_end, plate_a_att_2]", "[forearm_2_tip, plate_a_att_2]"))
    with pytest.raises(ModelFileError, match=r"closed_loop\[1\] names frame 'forearm_2_tip', which URDF '.*r.urdf' does not have"):
        load_closed_chain(u, y)


def test_unknown_loop_type(files):
    u, y = files
    y.write_text(YAML.read_text().replace("type: [3d, 3d, 3d, 3d, 3d]", "type: [3d, 3d, ball, 3d, 3d]"))
    with pytest.raises(ModelFileError, match=r"closed_loop\[2\] has type 'ball'; expected one of \['3d', '6d'\]"):
        load_closed_chain(u, y)


def test_unknown_actuated_joint(files):
    u, y = files
    y.write_text(YAML.read_text().replace("name_mot: [mot_1, mot_2, mot_3, mot_4]", "name_mot: [mot_1, mot_2, mot_3, mot_5]"))
    with pytest.raises(ModelFileError, match=r"name_mot names joint 'mot_5', which URDF .* does not have"):
        load_closed_chain(u, y)


def test_mobility_differs_from_actuators(files):
    u, y = files
    # without the psi-link closure the nacelle has 7 DOF for 4 actuators
    text = YAML.read_text().replace("  - [psi_link_end, plate_b]\n", "").replace("[3d, 3d, 3d, 3d, 3d]", "[3d, 3d, 3d, 3d]")
    y.write_text(text)
    with pytest.raises(ModelFileError, match=r"mobility 7 .* name_mot lists 4 actuated joints"):
        load_closed_chain(u, y)


def test_home_pose_where_loops_cannot_close(files):
    u, y = files
    y.write_text(YAML.read_text().replace("mot_3: -0.04156916800762023", "mot_3: 1.4"))
    with pytest.raises(LoopClosureError, match=r"the loops cannot be closed for actuated q = .*1\.4"):
        load_closed_chain(u, y, move_home=False)
    # by default the home moves to the nearest closed configuration, said once
    with pytest.warns(ModelFileWarning, match=r"cannot be closed at the home motor values .* taken as the home") as said:
        chain = load_closed_chain(u, y)
    assert len([w for w in said if issubclass(w.category, ModelFileWarning)]) == 1
    from t3kr_pin.chain.closure import ClosedChain

    assert np.abs(ClosedChain(chain).residual(chain.home_tree)).max() < 1e-12
    assert chain.home[2] < 1.4 and np.allclose(chain.home_tree[chain.idx_q], chain.home)


def test_t3kr_load_needs_both_files():
    with pytest.raises(ModelFileError, match="needs both the URDF and its loop-closure YAML"):
        T3KR.load(URDF)


def test_files_that_do_not_match_the_parameters_are_refused(tmp_path):
    import dataclasses

    from t3kr_pin import T3KRParams
    from t3kr_pin.t3kr.urdf_gen import write_files

    u, y = write_files(tmp_path, dataclasses.replace(T3KRParams(), base_radius=0.27))
    with pytest.raises(ModelFileError, match=r"does not match the geometry of the given T3KRParams: .* residual of"):
        T3KR.load(u, y)  # default params: R = 0.25 m
    T3KR.load(u, y, params=dataclasses.replace(T3KRParams(), base_radius=0.27))  # consistent: loads


_REAR_ARM_INERTIAL = '<mass value="3.28"/>'
_REAR_ARM_INERTIA = 'ixx="0.0014759999999999999" ixy="0" ixz="0" iyy="0.04252299999999998" iyz="0" izz="0.04252299999999998"'


@pytest.mark.parametrize(
    "old,new,pattern",
    [
        (_REAR_ARM_INERTIAL, '<mass value="nan"/>', r"link 'rear_arm_1' <mass> value = 'nan'; expected a finite number \[kg\]"),
        (_REAR_ARM_INERTIAL, '<mass value="heavy"/>', r"link 'rear_arm_1' <mass> value = 'heavy'; expected a finite number \[kg\]"),
        (_REAR_ARM_INERTIAL, '<mass value="-3.0"/>', r"link 'rear_arm_1': mass value = '-3.0'; expected a finite mass >= 0 \[kg\]"),
        (_REAR_ARM_INERTIA, 'ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"', r"link 'rear_arm_1': inertia .* is not positive semi-definite"),
        (_REAR_ARM_INERTIA, 'ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.01"', r"link 'rear_arm_1': principal moments .* violate the triangle inequality"),
        (_REAR_ARM_INERTIA, 'ixx="inf" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"', r"link 'rear_arm_1' <inertia> ixx = 'inf'; expected a finite number \[kg m\^2\]"),
    ],
)
def test_implausible_inertials_are_refused_naming_the_link(files, old, new, pattern):
    u, y = files
    text = u.read_text()
    assert old in text
    u.write_text(text.replace(old, new, 1))
    with pytest.raises(ModelFileError, match=r"URDF file '.*r.urdf': " + pattern):
        load_closed_chain(u, y)


def test_wrong_shapes_at_the_api_are_the_projects_errors(robot):
    from t3kr_pin import ArgumentError
    from t3kr_pin.sim import Plant, simulate

    with pytest.raises(ArgumentError, match=r"inverse_kinematics: X has shape \(3,\); expected \(4,\) or \(n, 4\)"):
        robot.inverse_kinematics([0.1, 0.1, -0.7])
    with pytest.raises(ValueError):  # also a ValueError, as NumPy users expect
        robot.forward_kinematics(np.zeros(3))
    with pytest.raises(TypeError, match=r"simulate: controller 'x' \(str\) has no reset\(\) and __call__\(\)"):
        simulate(Plant.of(T3KRParams()), object.__new__(type("R", (), {"t": np.zeros(3), "q": np.zeros((3, 4)), "qd": np.zeros((3, 4)),
                                               "qdd": np.zeros((3, 4)), "X": np.zeros((3, 4)), "payload": np.zeros(3)})), "x")
    with pytest.raises(ArgumentError, match=r"simulate: reference list has no \['t'"):
        simulate(Plant.of(T3KRParams()), [1, 2, 3], "x")


def test_unknown_and_unsupported_yaml_keys_are_refused_by_name(files):
    u, y = files
    text = y.read_text()
    y.write_text(text + "gear: 3\n")
    with pytest.raises(ModelFileError, match=r"unknown key\(s\) \['gear'\]; known: \['closed_loop', 'home'"):
        load_closed_chain(u, y)
