"""A sampled reference that a torque held over each control period can follow exactly.

A plan's accelerations sampled at ``t_k`` are not what a zero-order hold can reproduce: the
torque computed at ``t_k`` is held until ``t_{k+1}`` while the plan's acceleration keeps
changing (its jerk), so computed torque with a perfect model still lags, and the release state,
hence the landing, is off (1.4 mm at ω = 60 rad/s on scenario 1, from the hold alone). Interval
averages ``(q̇_{k+1} − q̇_k)/T`` remove the first-order part (0.03–0.05 mm) but not the change of
the plant's own acceleration under a constant torque.

:func:`zoh_consistent` shoots instead: for each period it finds the torque that, held constant
and integrated by the plant's own RK4 from the reference state at ``t_k``, reaches the reference
rate at ``t_{k+1}`` (two Newton steps on ``q̇(t_{k+1})`` in the acceleration ``a`` of ``τ = M a + h``, whose Jacobian is ``T·1``), and gives back the
acceleration ``M⁻¹(τ − h)`` at ``t_k`` that a model-based law turns into that torque. Computed
torque on the same model and plant then tracks it to the plant's rounding and the velocity
estimate's error (tests/sim/test_zoh_reference.py: ≤ 0.003 mm landing at ω = 200 rad/s).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from t3kr_pin.errors import SimulationError
from t3kr_pin.sim.plant import Plant, T3KRPlant

__all__ = ["zoh_consistent"]


def zoh_consistent(reference, plant: Plant, iterations: int = 2):
    """``reference`` with its accelerations replaced by the zero-order-hold-consistent ones (see the module).

    Args:
        reference: A joint reference sampled at the control period (``t``, ``q``, ``qd``, ``qdd``,
            ``X``, ``payload``; a dataclass such as :class:`t3kr_pin.trajectories.JointReference`).
        plant: The T3KR plant whose hold and integration to match (e.g. ``Plant.of(params, PlantParams().nominal())``:
            the nominal robot without friction); its dynamics give ``M`` and ``h`` [SI, joint side].
        iterations: Newton steps per period (2 reach the rounding level).

    Raises:
        SimulationError: the plant leaves its assembly along the reference (a reference the robot cannot follow).
    """
    if not isinstance(plant, T3KRPlant):
        raise SimulationError(f"zoh_consistent: written for the T3KR plant (T3KRPlant); {plant!r} is not supported yet")
    t = np.asarray(reference.t, dtype=float)
    T = float(t[1] - t[0])
    q, qd, X, pay = (np.asarray(a, dtype=float) for a in (reference.q, reference.qd, reference.X, reference.payload))
    qdd = np.array(reference.qdd, dtype=float)
    models = {}
    for k in range(t.size - 1):
        p = float(pay[k])
        model = models.get(p) or models.setdefault(p, plant.dynamics.with_payload(p))
        M, h = model.mass_and_bias(q[k], qd[k], X[k])
        a = (qd[k + 1] - qd[k]) / T
        for _ in range(iterations):
            _, qd1, _, ok = plant.step(q[k], qd[k], X[k], M @ a + h, p, T, plant.pp.substeps)
            if not ok:
                raise SimulationError(f"zoh_consistent: the plant left its assembly from t = {t[k]:.4f} s", t[k])
            a = a + (qd[k + 1] - qd1) / T  # dq̇(T)/da ≈ T·Id: the held torque is M a + h
        qdd[k] = a
    return dataclasses.replace(reference, qdd=qdd)
