"""The zero-order-hold-consistent reference: computed torque on the plant's own model follows it exactly.

Reference: the ballistic landing of each object from the simulated (true) release state, against
the target the plan aims at (itself exact to ~1e-9 m). On scenario 1's cycle, with the unperturbed
exact plant (no friction, no noise) and CT told the payload, the landing miss measures nothing
but how well a held torque can follow the sampled reference: 0.08–0.09 mm with the plan's sampled
accelerations at ω = 200 rad/s, 0.002–0.003 mm with the consistent ones (0.01 mm asked; the
rest is the three-point velocity estimate's O(T²) error through the gains).
"""

from __future__ import annotations

import numpy as np
import pytest

from t3kr_pin.control import make_controller
from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.params import T3KRParams
from t3kr_pin.sim import Plant, simulate, zoh_consistent
from t3kr_pin.t3kr.closed_form import ClosedFormDynamics
from t3kr_pin.trajectories import fly


@pytest.fixture(scope="module")
def cycle():
    sc = load_scenario("scenario1")
    plan, ref = plan_scenario(sc)
    return sc, plan, ref


def _landing_mm(sc, plan, res):
    target = np.asarray(sc.target)
    return np.array([fly(r.X[:3], r.Xd[:3], target, gravity=9.81).miss * 1e3 for r in res.releases])


def test_computed_torque_follows_the_consistent_reference_to_the_target(cycle):
    sc, plan, ref = cycle
    params = T3KRParams()
    nominal = sc.plant.nominal()
    consistent = zoh_consistent(ref, Plant.of(params, nominal))
    w = 200.0
    ctrl = make_controller("ct", ClosedFormDynamics(params), kp=w * w, kd=2 * w)
    runs = {name: simulate(Plant.of(params, nominal), r, ctrl, inform_payload=True) for name, r in
            (("sampled", ref), ("consistent", consistent))}
    assert len(runs["consistent"].releases) == len(plan.releases) == 3
    assert _landing_mm(sc, plan, runs["consistent"]).max() <= 0.01
    assert _landing_mm(sc, plan, runs["sampled"]).min() >= 0.05  # what the hold alone costs otherwise
    # the positions and rates are the plan's; only the accelerations move, by about half a period of jerk
    # (the held torque's acceleration at t_k is its interval's middle value), within a whole period's
    np.testing.assert_array_equal(consistent.q, ref.q)
    np.testing.assert_array_equal(consistent.qd, ref.qd)
    T = sc.plant.control_period
    jerk = np.abs(np.diff(ref.qdd, axis=0)).max() / T  # [rad/s³], 7.4e3 here
    assert 0.2 * T * jerk <= np.abs(consistent.qdd - ref.qdd).max() <= T * jerk
