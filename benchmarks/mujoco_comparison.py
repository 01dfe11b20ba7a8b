"""The project's simulator beside MuJoCo on the same robot, law and reference, in one run.

Run: ``python benchmarks/mujoco_comparison.py`` (needs the ``mujoco`` extra: ``pip install -e ".[mujoco]"``).

Both simulators run the scenario-1 cycle (objects of 0 g: MuJoCo's model carries no payload)
under the same joint PD, ``τ = 33000 e + 220 ė`` [N·m/rad, N·m·s/rad, joint side], held over each
0.4 ms period, with the project's velocity estimate (three-point backward difference of the
positions) and saturation at the motor limit. MuJoCo runs the MJCF of :func:`t3kr_pin.export_mjcf`
with its step equal to the control period; its loop is closed by a numba-compiled control
callback (``mjcb_control``) and advanced by one ``mj_step(..., nstep=n)`` call, so no Python runs
inside either loop. Printed per simulator: µs per step and the real-time factor (medians of
interleaved rounds), the largest actuated-angle error against a converged reference (the
project's plant at 64 RK4 substeps), the largest loop gap and the energy-balance residual
``max |E_k − E_0 − W_k|`` (tree energy from Pinocchio, ``W`` the actuators' work ``Σ τ·Δq``), and
MuJoCo's acceleration floor against the exact closed-chain dynamics.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np
import pinocchio as pin
from _machine import machine
from numba import carray, cfunc, types
from numba.extending import intrinsic

from t3kr_pin import T3KR, ClosedChain, PlantParams, export_mjcf
from t3kr_pin.control import PD
from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.params import T3KRParams
from t3kr_pin.sim import Plant, simulate

KP, KD = 33000.0, 220.0  # joint PD [N m/rad], [N m s/rad]
ROUNDS = 7
CALLS_PER_STEP = {"Euler": 1, "implicitfast": 1, "RK4": 4}  # mjcb_control calls per mj_step (checked)


@intrinsic
def _f64_ptr(typingctx, address):
    """An integer address as a float64 pointer (for arrays the callback writes)."""
    sig = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


class MujocoRun:
    """MuJoCo on the exported model of any loaded chain, a joint PD closed by a compiled control callback.

    ``τ = kp e + kd ė`` [N·m/rad, N·m·s/rad, joint side] on the actuated joints with the project's
    velocity estimate, saturated at ``limit`` [N·m], held over each control period ``T`` [s].
    """

    def __init__(self, chain, ref, integrator: str, T: float, limit: float, substeps: int = 1, kp: float = KP, kd: float = KD):
        self.ex = export_mjcf(chain, timestep=T / substeps, integrator=integrator)
        self.m = mujoco.MjModel.from_xml_string(self.ex.xml)
        self.d = mujoco.MjData(self.m)
        self.n = len(ref)
        nq, nv, nu = self.m.nq, self.m.nv, self.m.nu
        na = len(chain.actuated)
        ids = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, a) for a in chain.actuated]
        act = np.array([self.m.jnt_qposadr[i] for i in ids])
        #: MuJoCo qpos indices of the actuated joints.
        self.act_qpos = act
        gear = chain.gear_ratio
        Q0 = ClosedChain(chain).closure(ref.q[0])
        self.qpos0 = Q0[self.ex.tree_index]
        self.rec_q = np.zeros((self.n, nq))
        self.rec_v = np.zeros((self.n, nv))
        self.rec_tau = np.zeros((self.n, nu))
        self.state = np.zeros(1 + 3 * na)  # call counter, velocity-estimate history (2, na), estimate (na)
        self.cps, self.substeps = CALLS_PER_STEP[integrator], substeps
        cps, n, qref, qdref = self.cps * substeps, self.n, np.ascontiguousarray(ref.q), np.ascontiguousarray(ref.qd)
        a_qpos, a_qvel, a_ctrl = (x.ctypes.data for x in (self.d.qpos, self.d.qvel, self.d.ctrl))
        a_rq, a_rv, a_rt, a_st = (x.ctypes.data for x in (self.rec_q, self.rec_v, self.rec_tau, self.state))
        ns = self.state.size

        @cfunc(types.void(types.voidptr, types.voidptr))
        def control(m_ptr, d_ptr):  # ZOH: act on the first call of each control period (RK4 calls 4 times a step)
            st = carray(_f64_ptr(a_st), (ns,))
            c = int(st[0])
            st[0] += 1.0
            if c % cps != 0 or c // cps >= n:
                return
            k = c // cps
            qpos, qvel, ctrl = carray(_f64_ptr(a_qpos), (nq,)), carray(_f64_ptr(a_qvel), (nv,)), carray(_f64_ptr(a_ctrl), (nu,))
            rq, rv, rt = carray(_f64_ptr(a_rq), (n, nq)), carray(_f64_ptr(a_rv), (n, nv)), carray(_f64_ptr(a_rt), (n, nu))
            for i in range(nq):
                rq[k, i] = qpos[i]
            for i in range(nv):
                rv[k, i] = qvel[i]
            for j in range(na):
                qm = qpos[act[j]]
                if k == 0:  # as t3kr_pin.sim.kernels.velocity_reset / velocity_update
                    v = qdref[0, j]
                    st[1 + j], st[1 + na + j] = qm, qm - T * v
                else:
                    v = (3.0 * qm - 4.0 * st[1 + j] + st[1 + na + j]) / (2.0 * T)
                    st[1 + na + j], st[1 + j] = st[1 + j], qm
                tau = kp * (qref[k, j] - qm) + kd * (qdref[k, j] - v)
                tau = min(max(tau, -limit), limit)
                rt[k, j] = tau
                ctrl[j] = tau / gear

        self.callback = control

    def run(self) -> float:
        """Simulate the whole reference; returns the wall time of the ``mj_step`` call [s]."""
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[:] = self.qpos0
        self.state[:] = 0.0
        mujoco.set_mjcb_control(self.callback.ctypes)
        try:
            t0 = time.perf_counter()
            mujoco.mj_step(self.m, self.d, nstep=self.n * self.substeps)
            wall = time.perf_counter() - t0
        finally:
            mujoco.set_mjcb_control(None)
        if int(self.state[0]) != self.cps * self.n * self.substeps:
            raise RuntimeError(
                f"mjcb_control ran {int(self.state[0])} times for {self.n * self.substeps} steps; expected {self.cps} per step"
            )
        return wall


def _energy(chain, Q, Qd):
    """Tree kinetic (Pinocchio's includes the rotors' armature) + potential energy [J] of a closed state."""
    model, data = chain.model, chain.model.createData()
    return pin.computeKineticEnergy(model, data, Q, Qd) + pin.computePotentialEnergy(model, data, Q)


def _balance(chain, Qs, Qds, q_act, tau):
    """``max |E_k − E_0 − W_k|`` [J], ``W`` the work of the torques held over each step."""
    E = np.array([_energy(chain, Q, Qd) for Q, Qd in zip(Qs, Qds)])
    W = np.concatenate([[0.0], np.cumsum(np.sum(tau[:-1] * np.diff(q_act, axis=0), axis=1))])
    return float(np.abs(E - E[0] - W).max())


def _rmse_deg(q, q_ref) -> float:
    """RMSE of the joint-error norm [deg], as :class:`t3kr_pin.sim.Metrics` defines ``rmse_q_deg``."""
    return float(np.degrees(np.sqrt(np.mean(np.sum((q - q_ref) ** 2, axis=1)))))


def _tree_states(robot, q, qd):
    """Closed tree states of actuated trajectories ``q, qd`` (warm-started Newton)."""
    cc = ClosedChain(robot.chain)
    Qs, Qds, Q = [], [], None
    for qi, qdi in zip(q, qd):
        Q = cc.closure(qi, Q0=Q)
        Qs.append(Q)
        Qds.append(cc.projection(Q) @ qdi)
    return np.array(Qs), np.array(Qds)


def _gap(robot, Qs, every=10) -> float:
    """Largest loop-closure residual [m] over every ``every``-th state."""
    cc = ClosedChain(robot.chain)
    return max(float(np.abs(cc.residual(Q)).max()) for Q in Qs[::every])


def acceleration_floor(robot, n_states=20, seed=0) -> float:
    """Median relative error of MuJoCo's actuated accelerations against Pinocchio's constraintDynamics."""
    chain = robot.chain
    ex = export_mjcf(chain)
    m = mujoco.MjModel.from_xml_string(ex.xml)
    d = mujoco.MjData(m)
    act = [ex.joints.index(a) for a in chain.actuated]
    rng = np.random.default_rng(seed)
    cc = ClosedChain(chain)
    lo, hi = robot.kinematics.workspace_box()
    errs = []
    for _ in range(n_states):
        Q = cc.closure(robot.kinematics.inverse_kinematics(lo + (hi - lo) * rng.random(4)))
        Qd = cc.projection(Q) @ rng.uniform(-3, 3, 4)
        tau = rng.uniform(-100, 100, 4)
        exact = cc.constraint_dynamics(Q, Qd, tau)
        d.qpos[:], d.qvel[:], d.ctrl[:] = Q[ex.tree_index], Qd[ex.tree_index], tau / chain.gear_ratio
        mujoco.mj_forward(m, d)
        errs.append(np.linalg.norm(d.qacc[act] - exact) / np.linalg.norm(exact))
    return float(np.median(errs))


def main() -> None:
    print(f"machine: {machine()}; MuJoCo {mujoco.__version__}")
    robot = T3KR.load()
    sc = load_scenario("scenario1").replace(masses=(0.0, 0.0, 0.0))
    _, ref = plan_scenario(sc)
    nominal = PlantParams().nominal()
    T, n = nominal.control_period, len(ref)
    limit = robot.params.joint_torque_limit
    pd = PD(kp=KP, kd=KD, dof=4)
    print(f"scenario 1, {ref.t[-1]:.3f} s, {n} steps of {T * 1e3:g} ms; joint PD {KP:g} / {KD:g}; torque limit {limit:g} N m (joint)")

    print("converged reference: the project's plant with 64 RK4 substeps ...", flush=True)
    conv = simulate(Plant.of(T3KRParams(), dataclasses.replace(nominal, substeps=64)), ref, pd)
    conv32 = simulate(Plant.of(T3KRParams(), dataclasses.replace(nominal, substeps=32)), ref, pd)
    print(f"  (32 vs 64 substeps differ by {1e3 * np.abs(conv32.q - conv.q).max():.1e} mrad)")

    short = ref.head(0.05)
    simulate(Plant.of(T3KRParams(), nominal), ref, pd)  # compile or load from the cache
    # MuJoCo's step = the control period, and 4 steps per period (ctrl held over them)
    variants = [(name, 1) for name in CALLS_PER_STEP] + [("Euler", 4), ("implicitfast", 4)]
    runs = {
        f"{name}, {T / sub * 1e3:g} ms step": MujocoRun(robot.chain, ref, name, T, limit, sub) for name, sub in variants
    }
    for r in runs.values():
        r.run()  # compile the callback
    walls = {name: [] for name in ["project"] + list(runs)}
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        res = simulate(Plant.of(T3KRParams(), nominal), ref, pd)
        t1 = time.perf_counter()
        simulate(Plant.of(T3KRParams(), nominal), short, pd)
        t2 = time.perf_counter()
        walls["project"].append(((t1 - t0) - (t2 - t1)) / (n - len(short)))  # per step, fixed setup removed
        for name, r in runs.items():
            walls[name].append(r.run() / n)

    rows = []
    Qs, Qds = _tree_states(robot, res.q, res.qd)
    rows.append(("project (RK4, exact closed chain)", np.median(walls["project"]), np.abs(res.q - conv.q).max(),
                 _gap(robot, Qs), _balance(robot.chain, Qs, Qds, res.q, res.tau), _rmse_deg(res.q, ref.q)))
    for name, r in runs.items():
        q_act = r.rec_q[:, r.act_qpos]
        order = np.argsort(r.ex.tree_index)  # MuJoCo order -> Pinocchio's tree order
        Qs, Qds = r.rec_q[:, order], r.rec_v[:, order]
        rows.append((f"MuJoCo {name}", np.median(walls[name]), np.abs(q_act - conv.q).max(), _gap(robot, Qs),
                     _balance(robot.chain, Qs, Qds, q_act, r.rec_tau), _rmse_deg(q_act, ref.q)))
    cycle = float(ref.t[-1])
    print(f"\n{'simulator':36s} {'us/period':>9s} {'x real time':>12s} {'error [mrad]':>13s} {'loop gap [um]':>14s} "
          f"{'energy res. [J]':>16s} {'PD RMSE_q [deg]':>16s}")
    for name, per_step, err, gap, energy, rmse in rows:
        print(f"{name:36s} {per_step * 1e6:9.2f} {T / per_step:12.1f} {err * 1e3:13.2e} {gap * 1e6:14.2e} "
              f"{energy:16.2e} {rmse:16.5f}")
    print(f"(medians of {ROUNDS} interleaved rounds; cycle {cycle:.3f} s; error = largest actuated-angle difference "
          "from the converged reference)")
    print(f"\nMuJoCo's loops are soft: at the impedance cap 0.9999 its actuated accelerations differ from the exact "
          f"closed-chain ones by {acceleration_floor(robot):.1e} (median relative, 20 random states)")


if __name__ == "__main__":
    main()
