"""Loop closure of any loaded chain: Levenberg-Marquardt that never increases the residual, best iterate reported."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import ClosedChain, LoopClosureError, load_closed_chain

from .conftest import workspace_samples

DATA = Path(__file__).parent / "data"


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
