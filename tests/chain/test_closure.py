"""Loop closure of any loaded chain: Levenberg-Marquardt that never increases the residual, best iterate reported."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import ClosedChain, LoopClosureError, load_closed_chain

from ..conftest import workspace_samples

DATA = Path(__file__).parents[1] / "data"


def test_generic_closure_matches_the_closed_form_one(robot):
    # the T3KR's closure without its closed-form seed, started 0.1 rad / 0.01 m off the closed-form
    # closure at random reachable poses, comes back to it (an independent construction)
    generic = ClosedChain(robot.chain)
    _, q, _, _ = workspace_samples(robot, 12, seed=21)
    rng = np.random.default_rng(2)
    pas = generic.idx_v_pas
    for qk in q:
        Q_true = robot.closure(qk)
        move = np.zeros(generic.model.nv)
        move[pas] = rng.uniform(-1, 1, pas.size) * generic._restart_scale / 3
        Q0 = pin.integrate(generic.model, Q_true, move)
        Q = generic.closure(qk, Q0=Q0)
        assert np.abs(generic.residual(Q)).max() < 1e-12
        np.testing.assert_allclose(Q, Q_true, atol=1e-9)
        # from the neutral tree it closes too (with restarts), possibly in another assembly mode
        assert np.abs(generic.residual(generic.closure(qk, restarts=5))).max() < 1e-12


def test_the_residual_never_grows_and_the_best_iterate_is_reported(robot):
    cc = ClosedChain(robot.chain)
    seen = []
    original = cc.residual

    def spy(Q):
        r = original(Q)
        seen.append(float(np.max(np.abs(r))))
        return r

    cc.residual = spy
    with pytest.raises(LoopClosureError) as err:
        cc.closure(np.array([1.2, -1.2, 1.2, -1.2]))  # arms splayed alternately: no assembly
    msg = str(err.value)
    assert "worst loop psi_link_end = plate_b (3d" in msg
    best = float(msg.split("best residual ")[1].split(" ")[0])
    assert best > 0.1  # really unreachable
    assert best == pytest.approx(min(seen), rel=1e-3)  # the best point seen is the one reported
    assert seen[-1] == pytest.approx(best, rel=1e-3)  # and where it stopped (no growth at the end)


def test_restarts_are_seeded_and_reproducible():
    chain = load_closed_chain(DATA / "fourbar.urdf", DATA / "fourbar.yaml")
    cc = ClosedChain(chain)
    a = cc.closure(np.array([0.9]), restarts=2, seed=4)
    b = cc.closure(np.array([0.9]), restarts=2, seed=4)
    np.testing.assert_array_equal(a, b)
    assert np.abs(cc.residual(a)).max() < 1e-12
    with pytest.raises(LoopClosureError, match=r"after 1 Levenberg-Marquardt steps x 3 attempt\(s\)"):
        cc.closure(np.array([0.9]), max_iter=1, restarts=2, seed=4, tol=1e-300)


def _fourbar():
    return ClosedChain(load_closed_chain(DATA / "fourbar.urdf", DATA / "fourbar.yaml"))


def test_residual_jacobian_is_exact_far_from_closure():
    # the closure's Gauss-Newton rows for a 6-D loop are d log3(R1 R2^T) / dQ, not J1 - J2 (their value
    # at closure): checked against central differences (eps 1e-5: error O(eps^2) ~ 1e-10) at random
    # configurations whose loop frames are 1-3 rad apart in orientation
    cc = _fourbar()
    model = cc.model
    rng = np.random.default_rng(4)
    checked = 0
    while checked < 5:
        Q = pin.integrate(model, pin.neutral(model), rng.uniform(-2.5, 2.5, model.nv))
        angle = np.linalg.norm(cc.residual(Q)[3:])
        if not 1.0 < angle < 3.0:
            continue
        K = cc._residual_jacobian(Q)
        eps = 1e-5
        fd = np.column_stack([
            (cc.residual(pin.integrate(model, Q, eps * e)) - cc.residual(pin.integrate(model, Q, -eps * e))) / (2 * eps)
            for e in np.eye(model.nv)
        ])
        assert np.abs(K - fd).max() < 1e-8
        np.testing.assert_allclose(cc._residual_jacobian(cc.closure(np.array([1.2]))), cc.constraint_jacobian(cc.closure(np.array([1.2]))), atol=1e-12)
        checked += 1


def test_closure_from_far_starts():
    # passive joints started up to 2.5 rad from the closure (the loop frames up to ~3 rad apart): the
    # damped steps on the exact Jacobian come back to a closure of the same crank angle, no restarts
    cc = _fourbar()
    model = cc.model
    rng = np.random.default_rng(8)
    q = np.array([1.2])
    for _ in range(20):
        Q0 = pin.integrate(model, pin.neutral(model), rng.uniform(-2.5, 2.5, model.nv))
        Q0[cc.idx_q_act] = q
        Q = cc.closure(q, Q0=Q0)
        assert np.abs(cc.residual(Q)).max() < 1e-12 and Q[cc.idx_q_act] == pytest.approx(q)
