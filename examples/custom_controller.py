"""A controller of your own: one compiled law, run by the simulator's compiled loop.

Run: python examples/custom_controller.py
"""

from typing import NamedTuple

from numba import njit

from t3kr_pin import T3KR
from t3kr_pin.control import CompiledLaw, LawController, ModelPoint
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import CycleSpec, Limits, plan_cycle


class PIDGains(NamedTuple):
    kp: float  # [N m/rad], joint side
    ki: float  # [N m/(rad s)]
    kd: float  # [N m s/rad]


@njit(cache=True)
def pid_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """Write the joint torque [N m] into tau; state = (integral of e [rad s] x 4, previous t [s])."""
    if reset:  # the first sample: the law sets up its own state
        state[:4] = 0.0
        state[4] = t
    dt = t - state[4]
    state[4] = t
    for j in range(4):
        state[j] += e[j] * dt
        tau[j] = g.kp * e[j] + g.ki * state[j] + g.kd * ed[j]


class PID(LawController):
    name = "pid"
    law = CompiledLaw(pid_step, state_size=5, model_point=ModelPoint.NONE)

    def __init__(self, kp: float, ki: float, kd: float):
        self._gains = PIDGains(float(kp), float(ki), float(kd))

    def law_gains(self) -> PIDGains:  # the structure the law reads
        return self._gains


if __name__ == "__main__":
    robot = T3KR.load()
    plan = plan_cycle(robot.kinematics, CycleSpec(limits=Limits.at(4.2)), time_step=4e-4)
    ref = plan.sample(4e-4)
    result = simulate(Plant.of(robot), ref, PID(kp=33000.0, ki=1.0e5, kd=220.0))
    print(result.loop, f"RMSE_x = {result.metrics().rmse_x_mm:.3f} mm")  # "compiled": the law ran in the compiled loop
