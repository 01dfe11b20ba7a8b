"""A planar 5-bar of our own (``tests/robots.py``), with and without a SPHERICAL elbow.

References: the 5-bar's closed form (the end point is an intersection of two circles), the same
5-bar with a revolute elbow (the ball joint adds only an idle spin of the rod about its axis), and
Pinocchio's ``constraintDynamics`` (proximal: the planar loop's out-of-plane row is redundant).
"""

import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from t3kr_pin import ExactDynamics, IdleFreedomWarning
from t3kr_pin.chain.loader import build_closed_chain

from ..robots import five_bar


def _load(spherical):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        return build_closed_chain(*five_bar(spherical))


@pytest.fixture(scope="module")
def chains():
    return _load(False), _load(True)


def _end_point(q):
    """Closed form: the end point (x, y) [m] of the 5-bar, the intersection of two circles of radius 0.4 m (upper)."""
    E = [np.array([x, 0.0]) + 0.25 * np.array([np.cos(q0 + qk), np.sin(q0 + qk)]) for x, q0, qk in ((-0.15, 1.9, q[0]), (0.15, 1.2, q[1]))]
    d = E[1] - E[0]
    half = np.linalg.norm(d) / 2
    mid = E[0] + d / 2
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    h = np.sqrt(0.4**2 - half**2)
    return max(mid + h * n, mid - h * n, key=lambda p: p[1])


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_closure_matches_the_closed_form(chains, a, b):
    q = np.array([a, b])
    for chain in chains:
        cc = ExactDynamics(chain).chain
        Q = cc.closure(q)
        assert np.abs(cc.residual(Q)).max() < 1e-10
        data = chain.model.createData()
        pin.framesForwardKinematics(chain.model, data, Q)
        p = data.oMf[chain.model.getFrameId("end_left")].translation
        np.testing.assert_allclose(p[:2], _end_point(q), atol=1e-9)
        assert abs(p[2]) < 1e-12


def test_ball_elbow_adds_one_idle_spin_and_changes_no_dynamics(chains):
    rev, ball = chains
    assert rev.idle == () and [f.joints for f in ball.idle] == [("elbow_right",)]
    assert ball.model.nq == rev.model.nq + 3 and ball.model.nv == rev.model.nv + 2
    d_rev, d_ball = ExactDynamics(rev), ExactDynamics(ball)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-0.3, 0.3, 2), rng.normal(0, 2, 2)
        for a, b in zip(d_ball.mass_and_bias(q, qd), d_rev.mass_and_bias(q, qd)):
            np.testing.assert_allclose(a, b, atol=1e-10)


@pytest.mark.parametrize("spherical", [False, True])
def test_dynamics_equal_constraint_dynamics(chains, spherical):
    chain = chains[spherical]
    dyn = ExactDynamics(chain)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd, tau = rng.uniform(-0.3, 0.3, 2), rng.normal(0, 2, 2), rng.normal(0, 0.5, 2)
        qdd = dyn.forward_dynamics(q, qd, tau)
        ref = dyn.constraint_forward_dynamics(q, qd, tau, proximal=True)
        np.testing.assert_allclose(qdd, ref, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())
