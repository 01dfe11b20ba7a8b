"""A spatial Delta of our own (``tests/robots.py``): 3-D loops, rods between ball joints, six idle spins.

Independent references: the Delta's closed-form geometry (each parallelogram keeps the platform's
orientation, and its centre is the intersection of three spheres of radius l), and Pinocchio's
``constraintDynamics`` on the tree (which also resolves the rods' spins).
"""

import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from t3kr_pin import ExactDynamics, IdleFreedomWarning
from t3kr_pin.chain.loader import build_closed_chain

from ..robots import DELTA, delta


@pytest.fixture(scope="module")
def chain():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        return build_closed_chain(*delta())


def _platform_centre(q):
    """Closed form: the platform centre P [m] with |P − c_i| = l, c_i = B_i − r e_i (three spheres), the lower one."""
    g = DELTA
    phi = 2 * np.pi * np.arange(3) / 3
    e = np.stack([np.cos(phi), np.sin(phi), np.zeros(3)], axis=1)
    c = g["R"] * e + g["L"] * (np.cos(q)[:, None] * e - np.sin(q)[:, None] * np.array([0, 0, 1])) - g["r"] * e
    # |P - c_j|^2 - |P - c_0|^2 = 0: two planes, whose intersection line meets the first sphere twice
    A = 2 * (c[1:] - c[0])
    b = np.sum(c[1:] ** 2, axis=1) - np.sum(c[0] ** 2)
    d = np.cross(A[0], A[1])
    p0 = np.linalg.lstsq(A, b, rcond=None)[0]  # the point of the line nearest the origin
    u = d / np.linalg.norm(d)
    w = p0 - c[0]
    s = -w @ u + np.array([-1, 1]) * np.sqrt((w @ u) ** 2 - w @ w + g["l"] ** 2)
    P = p0 + s[:, None] * u
    return P[np.argmin(P[:, 2])]


def test_six_idle_spins_one_per_rod(chain):
    assert chain.model.nv == 24 and chain.n_constraints == 15
    assert len(chain.idle) == 6
    rods = sorted(f.joints[0] for f in chain.idle)
    assert rods == sorted(f"rod_{i}_{k}_top" for i in range(3) for k in range(2))
    with pytest.warns(IdleFreedomWarning, match=r"6 idle freedom\(s\)"):
        build_closed_chain(*delta())


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.lists(st.floats(0.2, 1.0), min_size=3, max_size=3))
def test_closure_from_random_motor_angles(chain, q):
    # Levenberg-Marquardt closes the 15 loop rows, warm-started along the segment from home to q in
    # 4 steps (as along a trajectory: from far away it may find one of the Delta's twisted assembly
    # modes, which close the loops as well); the platform stays level (the parallelograms) and its
    # centre is the three-sphere intersection
    dyn = ExactDynamics(chain)
    q = np.array(q)
    Q = dyn.chain.closure(chain.home)
    for s in np.linspace(0.25, 1.0, 4):
        Q = dyn.chain.closure(chain.home + s * (q - chain.home), Q0=Q)
    assert np.abs(dyn.chain.residual(Q)).max() < 1e-10
    data = chain.model.createData()
    pin.framesForwardKinematics(chain.model, data, Q)
    M = data.oMf[chain.model.getFrameId("platform_body")]
    np.testing.assert_allclose(M.rotation, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(M.translation, _platform_centre(q), atol=1e-9)


def _relative_errors(rod_axial_inertia, seed):
    """Largest relative difference of the actuated accelerations from ``constraintDynamics``'s."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        chain = build_closed_chain(*delta(rod_axial_inertia))
    dyn = ExactDynamics(chain)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(4):
        q, qd, tau = rng.uniform(0.3, 0.9, 3), rng.normal(0, 2, 3), rng.normal(0, 3, 3)
        qdd = dyn.forward_dynamics(q, qd, tau)
        out.append(np.abs(qdd - dyn.constraint_forward_dynamics(q, qd, tau)).max() / np.abs(qdd).max())
    return max(out)


@pytest.mark.parametrize("seed", [0, 1])
def test_dynamics_equal_constraint_dynamics(seed):
    # constraintDynamics resolves the rods' spins as well; our velocity has no idle momentum (orthogonal
    # to the spins in the kinetic-energy metric), so the actuated equations do not see the spins'
    # accelerations and the two agree whatever the rods' axial inertia. (With the Euclidean minimum-norm
    # velocity instead, the difference was 2.0 x the axial inertia in kg m^2, relative.) Measured: 1e-13
    for inertia in (1e-9, 1e-6, 1e-4):
        assert _relative_errors(inertia, seed) < 1e-8


def test_balls_written_as_three_revolutes_give_the_same_robot(chain):
    # the collection's newer URDFs (kangaroo_like) write a ball as three revolutes about x, y, z at one
    # point with massless links between them, while the YAML still lists SPHERICAL overrides of joints
    # that then do not exist (ignored, said). Same bodies, same kinematics: the same actuated dynamics as
    # the SPHERICAL Delta (the reference), and constraintDynamics on the revolute tree agrees too
    from t3kr_pin import ModelFileWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        with pytest.warns(ModelFileWarning, match=r"joint_name lists 6 joint\(s\) the URDF does not have"):
            revs = build_closed_chain(*delta(top_balls="revolutes"))
    assert revs.model.nv == chain.model.nv and revs.model.nq == revs.model.nv + 1  # one quaternion left: the platform ball
    assert len(revs.idle) == len(chain.idle) == 6
    ref, dyn = ExactDynamics(chain), ExactDynamics(revs)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = chain.home + rng.uniform(-0.2, 0.2, 3)
        qd, tau = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        np.testing.assert_allclose(dyn.mass_matrix(q), ref.mass_matrix(q), rtol=1e-10, atol=1e-12)
        qdd = dyn.forward_dynamics(q, qd, tau)
        scale = np.abs(qdd).max()
        assert np.abs(qdd - ref.forward_dynamics(q, qd, tau)).max() < 1e-9 * scale
        assert np.abs(qdd - dyn.constraint_forward_dynamics(q, qd, tau)).max() < 1e-9 * scale


def test_coriolis_matrix_with_idle_spins_is_exact():
    # projection_derivative leaves out the rate of change of the no-idle-momentum choice; that part
    # is an idle motion, which S^T M annihilates, so C is exact: C qd + G equals mass_and_bias's h
    # (to rounding) and Mdot - 2C is skew-symmetric, Mdot by central differences along qd (error
    # O(eps^2): 4e-10 relative at eps = 3e-5, 1.5e-9 at 1e-4, measured)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        dyn = ExactDynamics(build_closed_chain(*delta(rod_axial_inertia=1e-4)))
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = dyn.chain.chain.home + rng.uniform(-0.2, 0.2, 3)
        qd = rng.normal(0, 1, 3)
        M, C, G = dyn.terms(q, qd)
        h = dyn.mass_and_bias(q, qd)[1]
        assert np.abs(C @ qd + G - h).max() < 1e-12 * np.abs(h).max()
        eps = 3e-5
        Md = (dyn.mass_and_bias(q + eps * qd, qd)[0] - dyn.mass_and_bias(q - eps * qd, qd)[0]) / (2 * eps)
        N = Md - 2 * C
        assert np.abs(N + N.T).max() < 1e-8 * np.abs(Md).max()
