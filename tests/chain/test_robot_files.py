"""Malformed robot files (URDF, loop YAML) are refused in one line naming the file and the element,
before urdfdom sees them, and nothing of urdfdom's reaches the terminal."""

from __future__ import annotations

import warnings

import hypothesis.strategies as st
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings

from t3kr_pin import ModelFileError, T3KRError, load_closed_chain
from t3kr_pin.chain.loader import build_closed_chain
from t3kr_pin.chain.urdf_checks import native_stderr, urdfdom_reasons
from t3kr_pin.errors import ModelFileWarning

from ..robots import five_bar

_ORIGIN = '<origin xyz="0.25 0 0" rpy="0 0 0"/>'  # elbow_left's, the first joint origin of this form
_AXIS = '<axis xyz="0 0 1"/>'  # motor_left's, the first axis
_LIMIT = '<limit lower="-10" upper="10" effort="100" velocity="100"/>'


@pytest.fixture
def five(tmp_path):
    """Write the planar 5-bar (edited by ``old -> new``) and load it; returns the loader call."""
    urdf, yaml = five_bar()

    def load(old: str | None = None, new: str = "", yaml_text: str | None = None, data: bytes | None = None):
        u, y = tmp_path / "five.urdf", tmp_path / "five.yaml"
        if old is not None:
            assert old in urdf
        u.write_bytes(data if data is not None else (urdf if old is None else urdf.replace(old, new, 1)).encode())
        y.write_text(yaml if yaml_text is None else yaml_text)
        return load_closed_chain(u, y)

    return load


def _refused(load, capfd, pattern, *args, **kwargs):
    capfd.readouterr()
    with pytest.raises(ModelFileError, match=r"five\.urdf'?:? " + pattern) as info:
        load(*args, **kwargs)
    assert "\n" not in str(info.value)
    assert capfd.readouterr().err == "", "urdfdom printed on the terminal"
    return str(info.value)


@pytest.mark.parametrize(
    "old,new,pattern",
    [
        (_AXIS, '<axis xyz="0 0 0"/>', r"joint 'motor_left' <axis> xyz = '0 0 0' has zero length; expected the direction"),
        (_AXIS, '<axis xyz="0 0"/>', r"joint 'motor_left' <axis> xyz = '0 0'; expected 3 finite numbers separated by spaces \[a direction\]"),
        (_ORIGIN, '<origin xyz="nan 0 0" rpy="0 0 0"/>', r"joint 'elbow_left' <origin> xyz = 'nan 0 0'; expected 3 finite numbers"),
        (_ORIGIN, '<origin xyz="0.25 0 0" rpy="0 inf 0"/>', r"joint 'elbow_left' <origin> rpy = '0 inf 0'; expected 3 finite numbers .*\[rad\]"),
        (_ORIGIN, '<origin xyz="1e400 0 0" rpy="0 0 0"/>', r"joint 'elbow_left' <origin> xyz = '1e400 0 0'.* overflows a double"),
        (_LIMIT, '<limit lower="nan" upper="10" effort="100" velocity="100"/>', r"joint 'motor_left' <limit> lower = 'nan'; expected a finite number \[rad\]"),
        (_LIMIT, '<limit lower="-10" upper="10" velocity="100"/>', r"joint 'motor_left' <limit> has no effort"),
        (_LIMIT, '<limit lower="-10" upper="10" effort="-1" velocity="100"/>', r"joint 'motor_left' <limit> effort = '-1'; expected a number >= 0"),
        (_LIMIT, '<limit lower="10" upper="-10" effort="1" velocity="100"/>', r"joint 'motor_left' <limit> lower = 10 > upper = -10 \[rad\]"),
        (_LIMIT, "", r"joint 'motor_left' is revolute but has no <limit>"),
        ('type="revolute"', 'type="hinge"', r"joint 'motor_left' has type 'hinge'; expected one of \['revolute'"),
        ('<link name="end_left"/>', '<link name="end_left"><visual><origin xyz="nan 0 0"/><geometry><sphere radius="0.01"/></geometry></visual></link>',
         r"link 'end_left' <visual> <origin> xyz = 'nan 0 0'; expected 3 finite numbers"),
        ('<link name="end_left"/>', '<link name="end_left"><collision><geometry><box size="1 1"/></geometry></collision></link>',
         r"link 'end_left' <collision> <box> size = '1 1'; expected 3 finite numbers"),
        ('<link name="end_left"/>', '<link name="end_left"><visual><geometry><capsule radius="1" length="1"/></geometry></visual></link>',
         r"link 'end_left' <visual> <geometry> holds <capsule>.*does not read <capsule>"),
        ('<link name="end_left"/>', '<link name="end_left"><visual><geometry><sphere radius="-1"/></geometry></visual></link>',
         r"link 'end_left' <visual> <sphere> radius = '-1'; expected a finite length >= 0 \[m\]"),
        ('<link name="end_left"/>', '<link name="end_left"><visual><geometry><sphere radius="1"/></geometry><material name="m"><color rgba="2 0 0 1"/></material></visual></link>',
         r"link 'end_left' <visual> <material> <color> rgba = '2 0 0 1'; expected 4 numbers in \[0, 1\]"),
        (' izz="', ' izx="', r"link 'prox_left': <inertia> has no izz; expected all of ixx ixy ixz iyy iyz izz"),
        ('<mass value="0.2"/>', "", r"link 'prox_left': <inertial> has no <mass>"),
    ],
    ids=lambda x: x if isinstance(x, str) and x.startswith(("joint", "link")) else None,
)
def test_bad_numbers_are_refused_naming_the_element(five, capfd, old, new, pattern):
    _refused(five, capfd, pattern, old, new)


def test_a_non_unit_axis_is_normalised_with_a_warning_and_gives_the_unit_axis_model(five, tmp_path):
    reference = five()
    with pytest.warns(ModelFileWarning, match=r"joint 'motor_left' <axis> xyz = 0 0 2 has length 2; normalised to 0 0 1"):
        scaled = five(_AXIS, '<axis xyz="0 0 2"/>')
    # the joint stays a z-axis revolute (not Pinocchio's unaligned one) and the dynamics are the same
    assert scaled.model.joints[1].shortname() == reference.model.joints[1].shortname() == "JointModelRZ"
    from t3kr_pin import ExactDynamics

    a, b = ExactDynamics(reference), ExactDynamics(scaled)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = reference.home + rng.uniform(-0.2, 0.2, 2), rng.normal(size=2)
        Ma, Ca, Ga = a.terms(q, qd)
        Mb, Cb, Gb = b.terms(q, qd)
        assert np.allclose(Ma, Mb, rtol=1e-12, atol=1e-14) and np.allclose(Ga, Gb, rtol=1e-12, atol=1e-12)


def test_encodings_utf8_with_or_without_bom_loads_others_are_named(five, capfd):
    urdf, _ = five_bar()
    plain = five()
    bom = five(data=b"\xef\xbb\xbf" + urdf.encode())
    assert plain.model.nq == bom.model.nq and np.allclose(plain.home, bom.home)
    message = _refused(five, capfd, r"", data=urdf.encode("utf-16"))
    assert "is UTF-16 text (it starts with a UTF-16 byte-order mark); expected UTF-8" in message
    latin = urdf.replace("five_bar", "fünf_bar").encode("latin-1")
    message = _refused(five, capfd, r"", data=latin)
    assert "is not UTF-8 text (byte 0xfc at offset" in message


@pytest.mark.parametrize(
    "yaml_text,pattern",
    [
        ("closed_loop:\n  - [end_left, end_right]\ntype: [3d]\nname_mot: [motor_left, motor_left]\n",
         r"name_mot lists joint\(s\) \['motor_left'\] more than once; expected each actuated joint once"),
        ("closed_loop:\n  - [end_left, end_left]\ntype: [3d]\nname_mot: [motor_left, motor_right]\n",
         r"closed_loop\[0\] joins frame 'end_left' to itself; expected two different frames"),
        ("closed_loop:\n  - [end_left, dist_left]\ntype: [3d]\nname_mot: [motor_left, motor_right]\n",
         r"closed_loop\[0\] joins frames 'end_left' and 'dist_left', which are fixed to the same body \(the one moved by joint 'elbow_left'\)"),
        ("closed_loop:\n  - [end_left, end_right]\ntype: [3d]\nname_mot: [motor_left, motor_right]\njoint_name: [elbow_left]\njoint_type: [SPHERICAL, FIXED]\n",
         r"joint_name lists 1 joint\(s\) but joint_type 2 type\(s\); expected one type per joint"),
    ],
)
def test_yaml_semantics_are_named(five, capfd, yaml_text, pattern):
    capfd.readouterr()
    with pytest.raises(ModelFileError, match=r"five\.yaml': " + pattern) as info:
        five(yaml_text=yaml_text)
    assert "\n" not in str(info.value) and capfd.readouterr().err == ""


def test_what_urdfdom_alone_finds_becomes_the_projects_error(monkeypatch, capfd):
    # the capture itself: urdfdom's lines are kept, not printed
    urdf, yaml = five_bar()
    bad = urdf.replace(_ORIGIN, '<origin xyz="nan 0 0" rpy="0 0 0"/>', 1)
    capfd.readouterr()
    with native_stderr() as captured, pytest.raises(ValueError):
        pin.buildModelFromXML(bad)
    assert capfd.readouterr().err == ""
    assert "Unable to parse component [nan] to a double (while parsing a vector value)" in urdfdom_reasons(captured[0])
    # with the project's number check switched off, urdfdom's reasons are the error's
    monkeypatch.setattr("t3kr_pin.chain.loader.check_numbers", lambda root, name: [])
    with pytest.raises(ModelFileError, match=r"URDF file 'x.urdf' could not be read by urdfdom: Unable to parse component \[nan\]"
                       r".*Malformed parent origin element for joint \[elbow_left\]") as info:
        build_closed_chain(bad, yaml, urdf_name="x.urdf")
    assert "\n" not in str(info.value) and "pose.cpp" not in str(info.value)
    assert capfd.readouterr().err == ""


# ---- mutations ---------------------------------------------------------------------------------
_VALUES = st.sampled_from(["", " ", "nan", "inf", "-inf", "-1", "0", "1e400", "abc", "0 0", "0 0 0", "1 2 3 4",
                           "1e-300", "0.5", "revolute", "continuous", "fixed", "prismatic", "end_left", "base"])


def _mutated_urdf(urdf: str, data) -> str:
    import xml.etree.ElementTree as ET

    root = ET.fromstring(urdf)
    elements = [el for el in root.iter()]
    for _ in range(data.draw(st.integers(1, 3))):
        el = data.draw(st.sampled_from(elements))
        action = data.draw(st.sampled_from(["set", "drop-attr", "drop-element", "add-attr"]))
        if action == "set" and el.attrib:
            el.set(data.draw(st.sampled_from(sorted(el.attrib))), data.draw(_VALUES))
        elif action == "drop-attr" and el.attrib:
            del el.attrib[data.draw(st.sampled_from(sorted(el.attrib)))]
        elif action == "drop-element":
            parent = next((p for p in root.iter() if el in list(p)), None)
            if parent is not None:
                parent.remove(el)
        else:
            el.set(data.draw(st.sampled_from(["xyz", "rpy", "type", "link", "value"])), data.draw(_VALUES))
    return ET.tostring(root, encoding="unicode")


_YAML_ENTRIES = st.sampled_from([
    "closed_loop: [[end_left, end_right]]", "closed_loop: [[end_left]]", "closed_loop: []", "closed_loop: 3",
    "closed_loop: [[end_left, nope]]", "closed_loop: [[end_left, end_left]]", "closed_loop: [[1, 2]]",
    "type: [3d]", "type: [6d]", "type: [2d]", "type: []", "type: null", "type: [3d, 3d]",
    "name_mot: [motor_left, motor_right]", "name_mot: [motor_left]", "name_mot: [motor_left, motor_left]",
    "name_mot: []", "name_mot: [elbow_left, motor_right]", "name_mot: [end_left_joint, motor_right]", "name_mot: {a: 1}",
    "joint_name: [elbow_right]", "joint_type: [SPHERICAL]", "joint_type: [UJOINT_QQ]", "joint_type: [FIXED, FIXED]",
    "home: {motor_left: nan}", "home: {motor_left: 1e9}", "home: {nope: 1}", "home: [1, 2]", "home: {motor_left: abc}",
    "motors: {gear_ratio: -1}", "motors: {gear_ratio: .nan}", "motors: {torque_limit: 0}", "motors: {speed: 1}",
    "payload_frame: nope", "payload_frame: end_left", "extra_key: 1", "",
])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_files_load_or_are_refused_in_one_line_and_print_nothing(capfd, data):
    urdf, yaml = five_bar()
    if data.draw(st.booleans()):
        urdf = _mutated_urdf(urdf, data)
    else:  # the YAML as key: value lines, some replaced, added or dropped
        entries = {"closed_loop": "[[end_left, end_right]]", "type": "[3d]", "name_mot": "[motor_left, motor_right]"}
        for _ in range(data.draw(st.integers(1, 3))):
            entry = data.draw(_YAML_ENTRIES)
            if entry:
                key, value = entry.split(":", 1)
                entries[key] = value.strip()
            elif entries:
                entries.pop(data.draw(st.sampled_from(sorted(entries))))
        yaml = "".join(f"{k}: {v}\n" for k, v in entries.items())
    capfd.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            build_closed_chain(urdf, yaml, urdf_name="m.urdf", yaml_name="m.yaml")
        except T3KRError as err:
            assert str(err) and "\n" not in str(err), repr(str(err))
    assert capfd.readouterr().err == ""
