"""Idle freedoms: motions with the motors locked that move no centre of mass (a rod spinning about its axis).

The test robot is the four-bar of ``fourbar.urdf`` with a ball joint at the tip (a 3-D loop) and
the coupler's outer half free to turn about the coupler's own axis (``spin_joint``): one motor,
mobility 2. Two independent references: Pinocchio's ``constraintDynamics`` on the tree (which
resolves the spin itself), and the same robot with the spin joint locked by a FIXED override.
"""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import ExactDynamics, load_closed_chain
from t3kr_pin.errors import IdleFreedomWarning, ModelFileError

from .test_closure import DATA

URDF, YAML = DATA / "fourbar_idle.urdf", DATA / "fourbar_idle.yaml"


def _load(urdf=URDF, yaml=YAML):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        return load_closed_chain(urdf, yaml)


def test_idle_freedom_is_found_and_named():
    with pytest.warns(IdleFreedomWarning, match=r"1 idle freedom.*joints \['spin_joint'\] \(it carries 0.0004 kg m\^2: the model gives it no momentum"):
        chain = load_closed_chain(URDF, YAML)
    (f,) = chain.idle
    assert f.joints == ("spin_joint",)
    assert f.inertia == pytest.approx(4e-4, rel=1e-9)  # the outer half's axial inertia
    assert np.abs(f.direction[chain.idx_v]).max() == 0.0


def _off_axis(tmp_path, dy):
    u = tmp_path / "r.urdf"
    u.write_text(URDF.read_text().replace('<origin xyz="0.3 0 0"/><mass value="0.3"/>', f'<origin xyz="0.3 {dy} 0"/><mass value="0.3"/>'))
    return u


def test_a_spin_that_moves_a_centre_of_mass_by_a_cad_offset_is_a_passive_freedom(tmp_path):
    # the outer half's centre of mass 0.1 mm off the spin axis (mass-weighted, 4e-5 of the motor's motion):
    # gravity drives the spin, so it is reported with its size and its gravity load; the actuated
    # dynamics at zero idle momentum still equal constraintDynamics, which resolves the spin's acceleration
    u = _off_axis(tmp_path, 1e-4)
    with pytest.warns(IdleFreedomWarning, match=r"mobility 2 .* joints \['spin_joint'\] \(it moves the centre of mass of the body after joint 'spin_joint' by 0.1 mm per unit rate, with .* N m of gravity on it at home: a passive freedom"):
        chain = load_closed_chain(u, YAML)
    (f,) = chain.idle
    assert f.moves_mass and f.moved_body == "spin_joint"
    assert f.com_speed == pytest.approx(1e-4, rel=1e-9)  # the offset, m per rad of spin
    # gravity along the spin: central difference of the potential energy along the motion
    dyn = ExactDynamics(chain)
    Q = dyn.chain.closure(chain.home)
    model, data = chain.model, chain.model.createData()
    h = 1e-6
    pot = [pin.computePotentialEnergy(model, data, pin.integrate(model, Q, s * h * f.direction)) for s in (1, -1)]
    assert abs(f.gravity) > 1e-5  # the spin axis is not vertical here: gravity acts on it
    assert f.gravity == pytest.approx((pot[0] - pot[1]) / (2 * h), rel=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, tau = np.array([1.2 + rng.uniform(-0.3, 0.3)]), rng.normal(0, 2, 1), rng.normal(0, 1, 1)
        np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), dyn.constraint_forward_dynamics(q, qd, tau, proximal=True), atol=1e-9)


def test_a_spin_that_moves_a_centre_of_mass_more_than_a_cad_offset_is_refused(tmp_path):
    # 20 mm off the axis: mass-weighted, 7e-3 of the motor's motion, above PASSIVE_MOMENTUM_RATIO
    with pytest.raises(ModelFileError, match=r"mobility 2 .* joints \['spin_joint'\] can still move, and with them the centre of mass .*'spin_joint' \(20 mm per unit rate; mass-weighted, 0.0071 of the motors' motions.*missing loop or motor"):
        load_closed_chain(_off_axis(tmp_path, 0.02), YAML)


def test_velocity_has_no_idle_motion_and_closure_keeps_the_idle_joint():
    chain = _load()
    dyn = ExactDynamics(chain)
    i_spin = chain.model.joints[chain.model.getJointId("spin_joint")].idx_v
    for q in (0.9, 1.2, 1.5):
        Q = dyn.chain.closure(np.array([q]))
        assert abs(Q[chain.model.joints[chain.model.getJointId("spin_joint")].idx_q]) < 1e-12  # stays where it started
        S = dyn.chain.projection(Q)
        K = dyn.chain.constraint_jacobian(Q)
        np.testing.assert_allclose(K @ S, 0, atol=1e-12)
        assert abs(S[i_spin, 0]) < 1e-12  # no idle momentum: here, no spin


@pytest.mark.parametrize("seed", [0, 1])
def test_actuated_dynamics_equal_constraint_dynamics(seed):
    # constraintDynamics (proximal, since the planar loop's z row is redundant) resolves the spin itself
    chain = _load()
    dyn = ExactDynamics(chain)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q, qd, tau = np.array([1.2 + rng.uniform(-0.3, 0.3)]), rng.normal(0, 2, 1), rng.normal(0, 1, 1)
        np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), dyn.constraint_forward_dynamics(q, qd, tau, proximal=True), atol=1e-9)


@pytest.mark.parametrize("massless", [False, True])
def test_actuated_dynamics_equal_the_locked_spin(tmp_path, massless):
    # locking the spin joint (a FIXED override) removes the idle freedom and changes nothing else; with a
    # massless outer half nothing turns with inertia (constraintDynamics cannot take that tree: its M is singular)
    u = URDF
    if massless:
        u = tmp_path / "massless.urdf"
        u.write_text(URDF.read_text().replace(
            '<inertial><origin xyz="0.3 0 0"/><mass value="0.3"/><inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.009" iyz="0" izz="0.009"/></inertial>', ""
        ))
        with pytest.warns(IdleFreedomWarning, match=r"nothing with inertia turns: the actuated dynamics are exact"):
            load_closed_chain(u, YAML)
    y = tmp_path / "locked.yaml"
    y.write_text(YAML.read_text() + "joint_name: [spin_joint]\njoint_type: [FIXED]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdleFreedomWarning)
        locked = load_closed_chain(u, y)
    assert locked.idle == ()
    free, fixed = ExactDynamics(_load(u)), ExactDynamics(locked)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd = np.array([1.2 + rng.uniform(-0.3, 0.3)]), rng.normal(0, 2, 1)
        for a, b in zip(free.mass_and_bias(q, qd), fixed.mass_and_bias(q, qd)):
            np.testing.assert_allclose(a, b, atol=1e-12)
