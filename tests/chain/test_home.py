"""Universal joints in all six axis orders, and a home found with the motors free where the given one
cannot close."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize_scalar

from t3kr_pin import ExactDynamics, LoopClosureError
from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.loader import build_closed_chain
from t3kr_pin.errors import ModelFileWarning

from ..robots import _fixed, _inertial, _revolute

_AXES = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}


def _pendulum(order: str | None, first: str = "X", second: str = "Y") -> tuple[str, str]:
    """A motor turning an arm, a rod hung from the arm's end on a universal joint ``u``: written as one
    revolute with a ``UJOINT_{first}{second}`` override (``order`` given), or as the two revolutes
    ``u_{first}``, ``u_{second}`` with a massless link between them (``order`` None). No loop: every
    joint is given (``name_mot``), so the two writings can be compared at any state."""
    parts = ['<?xml version="1.0"?>', '<robot name="u_pendulum">', '<link name="base"/>',
             _revolute("motor", "base", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 1)),
             f'<link name="arm">{_inertial(0.4, (0.1, 0, 0), (1e-4, 2e-3, 2e-3))}</link>']
    rod = f'<link name="rod">{_inertial(0.3, (0.02, -0.01, -0.15), (3e-3, 2.8e-3, 4e-4))}</link>'
    placement = ((0.2, 0.0, 0.05), (0.3, -0.2, 0.4))
    if order is not None:
        parts += [_revolute("u", "arm", "rod", *placement, (1, 0, 0)), rod]
    else:
        parts += [_revolute(f"u_{first}", "arm", "cross", *placement, _AXES[first]), '<link name="cross"/>',
                  _revolute(f"u_{second}", "cross", "rod", (0, 0, 0), (0, 0, 0), _AXES[second]), rod]
    parts += [_fixed("tip_joint", "rod", "tip", (0.03, 0.02, -0.3)), '<link name="tip"/>', "</robot>"]
    yaml = f"closed_loop: []\ntype: []\nname_mot: [motor, u_{first}, u_{second}]\n"
    if order is not None:
        yaml += f"joint_name: [u]\njoint_type: [{order}]\n"
    return "\n".join(parts), yaml


@pytest.mark.parametrize("order", ["UJOINT_XY", "UJOINT_XZ", "UJOINT_YX", "UJOINT_YZ", "UJOINT_ZX", "UJOINT_ZY"])
def test_every_universal_joint_order_equals_the_two_revolutes_it_stands_for(order):
    a, b = order[-2], order[-1]
    override = build_closed_chain(*_pendulum(order, a, b))
    written = build_closed_chain(*_pendulum(None, a, b))
    assert [override.model.names[j] for j in range(1, override.model.njoints)] == ["motor", f"u_{a}", f"u_{b}"]
    assert override.model.joints[2].shortname() == f"JointModelR{a}" and override.model.joints[3].shortname() == f"JointModelR{b}"
    ours, ref = ExactDynamics(override), ExactDynamics(written)
    tip_o, tip_w = override.model.getFrameId("tip"), written.model.getFrameId("tip")
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, qd = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        M, h = ours.mass_and_bias(q, qd)
        M0, h0 = ref.mass_and_bias(q, qd)
        np.testing.assert_allclose(M, M0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-12)
        # the rod's far end is where both writings put it
        placed = []
        for chain, fid in ((override, tip_o), (written, tip_w)):
            data = chain.model.createData()
            pin.framesForwardKinematics(chain.model, data, q)
            placed.append(data.oMf[fid].translation.copy())
        np.testing.assert_allclose(placed[0], placed[1], rtol=0, atol=1e-15)
    # the orders differ: XY is not YX
    if order == "UJOINT_XY":
        other = ExactDynamics(build_closed_chain(*_pendulum("UJOINT_YX", "Y", "X")))
        q = np.array([0.3, 0.7, -0.4])
        assert np.abs(other.mass_matrix(q) - ours.mass_matrix(q)).max() > 1e-4


# ---- the home with the motors free -----------------------------------------------------------
_A, _B = 0.3, 0.2  # crank and rod lengths [m]


def _slider_crank(home: float) -> tuple[str, str]:
    """A crank of length 0.3 m (the motor, about z at the origin) and a rod of 0.2 m on a passive pivot
    riding a passive slider along x: the crank's end and the rod's end meet (a 3-D loop). The loops
    close for crank angles with |sin θ| ≤ 2/3 only, so a home of π/2 cannot close."""
    prismatic = ('<joint name="slider" type="prismatic"><parent link="base"/><child link="carriage"/>'
                 '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>'
                 '<limit lower="-1" upper="1" effort="100" velocity="10"/></joint>')
    parts = ['<?xml version="1.0"?>', '<robot name="slider_crank">', '<link name="base"/>',
             _revolute("crank", "base", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 1)),
             f'<link name="arm">{_inertial(0.2, (_A / 2, 0, 0), (1e-5, 1.5e-3, 1.5e-3))}</link>',
             _fixed("arm_end_joint", "arm", "arm_end", (_A, 0, 0)), '<link name="arm_end"/>',
             prismatic, f'<link name="carriage">{_inertial(0.1, (0, 0, 0), (1e-5, 1e-5, 1e-5))}</link>',
             _revolute("pivot", "carriage", "rod", (0, 0, 0), (0, 0, 0), (0, 0, 1)),
             f'<link name="rod">{_inertial(0.05, (_B / 2, 0, 0), (1e-6, 1.7e-4, 1.7e-4))}</link>',
             _fixed("rod_end_joint", "rod", "rod_end", (_B, 0, 0)), '<link name="rod_end"/>', "</robot>"]
    yaml = f"closed_loop: [[arm_end, rod_end]]\ntype: [3d]\nname_mot: [crank]\nhome: {{crank: {home!r}}}\n"
    return "\n".join(parts), yaml


def _nearest_by_hand(theta0: float) -> np.ndarray:
    """(θ, s, φ) nearest to (θ0, 0, 0) on the closed set, from its closed form along the crank angle:
    sin φ = a sin θ / b, s = a cos θ − b cos φ (both branches of φ), minimised over θ alone."""
    best = None
    for branch in (0, 1):
        def parts(th):
            x = np.clip(_A * np.sin(th) / _B, -1, 1)
            phi = np.arcsin(x) if branch == 0 else np.pi - np.arcsin(x)
            return phi, _A * np.cos(th) - _B * np.cos(phi)

        def cost(th):
            if abs(_A * np.sin(th) / _B) > 1:
                return 1e9
            phi, s = parts(th)
            return (th - theta0) ** 2 + s**2 + phi**2

        grid = np.linspace(-np.pi, np.pi, 4001)
        t0 = grid[int(np.argmin([cost(t) for t in grid]))]
        res = minimize_scalar(cost, bounds=(t0 - 2e-3, t0 + 2e-3), method="bounded", options={"xatol": 1e-13})
        phi, s = parts(res.x)
        if best is None or res.fun < best[0]:
            best = (res.fun, np.array([res.x, s, phi]))
    return best[1]


def test_a_home_that_cannot_close_moves_to_the_nearest_closed_configuration():
    urdf, yaml = _slider_crank(np.pi / 2)
    with pytest.raises(LoopClosureError, match=r"the loops cannot be closed for actuated q = \[1\.5708\]"):
        build_closed_chain(urdf, yaml, move_home=False)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        chain = build_closed_chain(urdf, yaml)
    moved = [str(w.message) for w in said if issubclass(w.category, ModelFileWarning)]
    assert len(moved) == 1 and "cannot be closed at the home motor values [1.5708]" in moved[0]
    assert "taken as the home (move_home=False refuses instead)" in moved[0]
    reference = _nearest_by_hand(np.pi / 2)  # θ 0.4203, s 0.0687, φ 0.6592
    Q = chain.home_tree
    order = [chain.model.joints[chain.model.getJointId(n)].idx_q for n in ("crank", "slider", "pivot")]
    np.testing.assert_allclose(Q[order], reference, rtol=0, atol=1e-7)
    assert chain.home[0] == pytest.approx(reference[0], abs=1e-7)
    assert f"has them at [{reference[0]:.4f}]" in moved[0]
    cc = ClosedChain(chain)
    assert np.abs(cc.residual(Q)).max() < 1e-12
    # the closure now starts from the closed home: any crank angle near it closes
    for th in (0.3, 0.45, 0.6):
        assert np.abs(cc.residual(cc.closure(np.array([th])))).max() < 1e-12


def test_a_home_that_closes_is_kept_and_is_not_announced():
    urdf, yaml = _slider_crank(0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelFileWarning)
        chain = build_closed_chain(urdf, yaml)
    assert chain.home[0] == 0.3
    assert np.abs(ClosedChain(chain).residual(chain.home_tree)).max() < 1e-12


def test_a_chain_that_closes_nowhere_is_refused_with_the_best_residual_and_the_worst_loop():
    urdf, yaml = _slider_crank(np.pi / 2)
    # the slider 1 m above the crank: the ends (0.3 m and 0.2 m from their joints) never meet
    urdf = urdf.replace('<child link="carriage"/><origin xyz="0 0 0"', '<child link="carriage"/><origin xyz="0 1.0 0"')
    with pytest.raises(LoopClosureError) as info:
        build_closed_chain(urdf, yaml)
    message = str(info.value)
    assert "Nor with every coordinate free: best residual" in message
    best = float(message.split("free: best residual ")[1].split(" ")[0])
    assert best == pytest.approx(0.5, rel=1e-6)  # 1 m − 0.3 m − 0.2 m, the gap at the best point
    assert "worst loop arm_end = rod_end" in message
