"""The collection's joint overrides (joint_name / joint_type): the same robot written another way has the same dynamics."""

import re
from pathlib import Path

import numpy as np
import pytest

from t3kr_pin import ExactDynamics, IdleFreedomWarning, LoopClosureError, ModelFileError, ModelFileWarning
from t3kr_pin.chain.loader import build_closed_chain

from ..conftest import workspace_samples

ROOT = Path(__file__).resolve().parents[2]
URDF = (ROOT / "urdf" / "t3kr.urdf").read_text()
YAML = (ROOT / "urdf" / "t3kr.yaml").read_text()


def _single_elbows(urdf: str) -> str:
    """The T3KR with each universal elbow written as ONE revolute joint ``elbow_n`` (no cross link)."""
    for n in range(1, 5):
        pat = re.compile(
            rf'  <joint name="elbow_{n}_a".*?</joint>\n  <link name="elbow_{n}_cross">.*?</link>\n'
            rf'  <joint name="elbow_{n}_b" type="revolute">\n    <parent link="elbow_{n}_cross"/>\n'
            rf'    <child link="forearm_{n}"/>\n    <origin [^>]*/>',
            re.S,
        )
        m = pat.search(urdf)
        assert m, n
        origin = re.search(r"<origin [^>]*/>", m.group(0)).group(0)  # the first joint's placement
        urdf = urdf.replace(
            m.group(0),
            f'  <joint name="elbow_{n}" type="revolute">\n    <parent link="rear_arm_{n}"/>\n'
            f'    <child link="forearm_{n}"/>\n    {origin}',
        )
    return urdf


def test_ujoint_overrides_rebuild_the_universal_elbows(robot):
    urdf = _single_elbows(URDF)
    yaml = YAML + "joint_name: [elbow_1, elbow_2, elbow_3, elbow_4]\njoint_type: [UJOINT_ZX, UJOINT_ZX, UJOINT_ZX, UJOINT_ZX]\n"
    chain = build_closed_chain(urdf, yaml)
    assert chain.model.nq == 19 and chain.model.existJointName("elbow_1_Z") and chain.model.existJointName("elbow_1_X")
    # without the overrides the forearms hang on one revolute each and the loops cannot close
    with pytest.raises(LoopClosureError, match="cannot be closed"):
        build_closed_chain(urdf, YAML)
    ours, ref = ExactDynamics(chain), ExactDynamics(robot.chain)
    _, q, qd, _ = workspace_samples(robot, 5, seed=31)
    for k in range(len(q)):
        M, h = ours.mass_and_bias(q[k], qd[k])
        M0, h0 = ref.mass_and_bias(q[k], qd[k])
        np.testing.assert_allclose(M, M0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-10)


def test_a_fixed_override_locks_a_joint(robot):
    # the TCP's fixed joint written as a revolute, locked again by the YAML
    urdf = URDF.replace('<joint name="tcp_joint" type="fixed">', '<joint name="tcp_joint" type="revolute">', 1)
    urdf = urdf.replace(
        '    <child link="tcp"/>\n    <origin xyz="0.05 0.0 0.0" rpy="0.0 0.0 0.0"/>\n  </joint>',
        '    <child link="tcp"/>\n    <origin xyz="0.05 0.0 0.0" rpy="0.0 0.0 0.0"/>\n    <axis xyz="1 0 0"/>\n'
        '    <limit lower="-1" upper="1" effort="1" velocity="1"/>\n  </joint>', 1)
    chain = build_closed_chain(urdf, YAML + "joint_name: [tcp_joint]\njoint_type: [FIXED]\n")
    assert chain.model.nq == robot.chain.model.nq
    q = robot.inverse_kinematics([0.1, 0.05, -0.75, -0.1])
    np.testing.assert_allclose(ExactDynamics(chain).mass_matrix(q), ExactDynamics(robot.chain).mass_matrix(q), atol=1e-12)


@pytest.mark.parametrize(
    "extra,pattern",
    [
        ("joint_name: [elbow_1_a]\njoint_type: [UJOINT_QQ]\n", r"joint_type 'UJOINT_QQ' for 'elbow_1_a'; expected one of .*'SPHERICAL'"),
        ("joint_name: [elbow_1_a, elbow_2_a]\njoint_type: [FIXED]\n", r"joint_name lists 2 joint\(s\) but joint_type 1 type\(s\); expected one type per joint"),
    ],
)
def test_bad_overrides_are_refused(extra, pattern):
    with pytest.raises(ModelFileError, match=pattern):
        build_closed_chain(URDF, YAML + extra)


def test_an_override_of_a_joint_the_urdf_does_not_have_is_ignored_and_said(robot):
    # the collection's loader looks each URDF joint up in joint_name, so an entry naming no joint is
    # ignored there; here too (with a ModelFileWarning), and the chain is the T3KR's, exactly
    with pytest.warns(ModelFileWarning, match=r"joint_name lists 1 joint\(s\) the URDF does not have, ignored .*\['nothere'\]"):
        chain = build_closed_chain(URDF, YAML + "joint_name: [nothere]\njoint_type: [SPHERICAL]\n")
    assert chain.model.nq == robot.chain.model.nq and not chain.model.existJointName("nothere")
    q = robot.inverse_kinematics([0.1, 0.05, -0.75, -0.1])
    np.testing.assert_allclose(ExactDynamics(chain).mass_matrix(q), ExactDynamics(robot.chain).mass_matrix(q), atol=1e-12)


def test_spherical_override_is_a_ball_joint_with_idle_freedoms(robot):
    # chain 1's second elbow revolute as a ball joint: the elbow then has four rotations in series.
    # Two of them are idle: the forearm spinning about its own axis (an ideal rod: no axial inertia)
    # and the massless link between the two elbow joints turning. Neither carries inertia, so the
    # actuated dynamics are the T3KR's (an independent reference: the unmodified chain)
    with pytest.warns(IdleFreedomWarning, match=r"2 idle freedom.*nothing with inertia turns"):
        chain = build_closed_chain(URDF, YAML + "joint_name: [elbow_1_b]\njoint_type: [SPHERICAL]\n")
    jm = chain.model.joints[chain.model.getJointId("elbow_1_b")]
    assert (jm.nq, jm.nv) == (4, 3) and chain.model.nq == chain.model.nv + 1
    assert all(set(f.joints) <= {"elbow_1_a", "elbow_1_b"} for f in chain.idle) and len(chain.idle) == 2
    ball, ref = ExactDynamics(chain), ExactDynamics(robot.chain)
    rng = np.random.default_rng(8)
    for X in ([0.1, 0.05, -0.75, -0.1], [-0.2, 0.15, -0.7, 0.2]):
        q = robot.inverse_kinematics(X)
        Q = ball.chain.closure(q)
        assert np.abs(ball.chain.residual(Q)).max() < 1e-12
        qd = rng.normal(0, 2, 4)
        for a, b in zip(ball.mass_and_bias(q, qd), ref.mass_and_bias(q, qd)):
            np.testing.assert_allclose(a, b, atol=1e-9)
