"""Floating bases: the tree rooted on a free-flyer, the base pose given like the motors.

The test robot is the four-bar of ``fourbar.urdf`` (a 6-D loop) as a leg under a free base.
References: the same four-bar with a fixed base (the passive joints do not depend on where the
base is) and Pinocchio's ``constraintDynamics`` on the floating tree (the base is unactuated).
"""

import numpy as np
import pytest

from t3kr_pin import ExactDynamics, LoopClosureError, load_closed_chain

from .test_closure import DATA

URDF, YAML = DATA / "fourbar.urdf", DATA / "fourbar.yaml"


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    # the tip link gets a mass: with it massless the tree's M is singular, which constraintDynamics cannot take
    u = tmp_path_factory.mktemp("leg") / "leg.urdf"
    u.write_text(URDF.read_text().replace(
        '<link name="tip"/>',
        '<link name="tip"><inertial><origin xyz="0 0 0"/><mass value="0.05"/>'
        '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>',
    ))
    return load_closed_chain(u, YAML, floating_base=True), load_closed_chain(u, YAML)


def _base_pose(rng):
    quat = rng.normal(size=4)
    return np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat)])


def test_the_base_leads_the_given_coordinates(chains):
    floating, fixed = chains
    assert floating.model.nq == fixed.model.nq + 7 and floating.model.nv == fixed.model.nv + 6
    assert len(floating.idx_q) == 8 and len(floating.idx_v) == 7 and floating.actuated == ["crank_joint"]
    np.testing.assert_array_equal(floating.home[:7], [0, 0, 0, 0, 0, 0, 1])


def test_closure_does_not_depend_on_the_base_pose(chains):
    floating, fixed = chains
    f_dyn, r_dyn = ExactDynamics(floating), ExactDynamics(fixed)
    rng = np.random.default_rng(1)
    for _ in range(4):
        crank = np.array([1.2 + rng.uniform(-0.3, 0.3)])
        Q = f_dyn.chain.closure(np.concatenate([_base_pose(rng), crank]))
        assert np.abs(f_dyn.chain.residual(Q)).max() < 1e-12
        np.testing.assert_allclose(Q[7:], r_dyn.chain.closure(crank), atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1])
def test_dynamics_equal_constraint_dynamics(chains, seed):
    # the base is not actuated: zero force on its 6 velocities, the crank torque on the motor
    floating, _ = chains
    dyn = ExactDynamics(floating)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        q = np.concatenate([_base_pose(rng), [1.2 + rng.uniform(-0.3, 0.3)]])
        qd = rng.normal(0, 1, 7)
        tau = np.concatenate([np.zeros(6), rng.normal(0, 2, 1)])
        # proximal: the planar loop's out-of-plane rows are redundant, which the plain KKT solve cannot take
        ref = dyn.constraint_forward_dynamics(q, qd, tau, proximal=True)
        np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), ref, rtol=1e-8, atol=1e-9)


def test_base_orientation_must_be_a_unit_quaternion(chains):
    floating, _ = chains
    with pytest.raises(LoopClosureError, match=r"not a unit quaternion .* \|q\| = 2"):
        ExactDynamics(floating).chain.closure(np.array([0, 0, 0, 0, 0, 0, 2.0, 1.2]))
