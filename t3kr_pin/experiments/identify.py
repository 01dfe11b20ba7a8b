"""Dynamic identification of the T3KR from simulated measurements: excite, measure, estimate, validate.

:func:`identify` runs the whole procedure on a scenario whose ``[robot]`` table makes the simulated
(true) robot differ from the nominal one:

1. **Excitation** — the Fourier motion minimising ``cond(W)`` of the lumped regressor in SI units
   (:func:`~t3kr_pin.identification.excitation.optimise_excitation`), inside the workspace box and
   the speed, acceleration and torque limits, planned on the nominal robot.
2. **Measurement** — the true robot tracks it in the simulated plant (its friction and encoder
   noise; the controller :class:`~t3kr_pin.params.IdentificationParams` names); the torques are the
   applied commands with drive noise; zero-phase filtering, derivatives and decimation
   (:func:`~t3kr_pin.identification.processing.prepare`).
3. **Estimation** — IDIM weighted least squares with %σ on the lumped set (5 constants and 8 friction
   values, the model the controllers run), the bounded (physically consistent) solution; and, at the
   chain level, the same on the closed chain's 63 base parameters (:class:`~t3kr_pin.chain.regressor.ChainRegressor`)
   with the pseudo-inertia LMIs on its 203 standard parameters.
4. **Validation** — the pick-and-throw cycle of the scenario (a motion not used for identification),
   measured the same way: the torque error of each model; and the mass matrix against the true robot's
   over the workspace box.

Everything is seeded by ``seed``; the result is data (:class:`Identification`), the CLI writes the files.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from t3kr_pin.chain.regressor import ChainRegressor
from t3kr_pin.errors import SimulationError
from t3kr_pin.experiments.run import build_controller, plan_scenario
from t3kr_pin.experiments.scenario import Scenario
from t3kr_pin.identification.estimation import (
    ConsistentSolution,
    Estimate,
    bounded_least_squares,
    consistent_chain_parameters,
    torque_shares,
    weighted_least_squares,
)
from t3kr_pin.identification.excitation import ExcitationLimits, OptimisedExcitation, optimise_excitation
from t3kr_pin.identification.processing import Samples, prepare
from t3kr_pin.params import IdentificationParams, T3KRParams
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.t3kr.closed_form import ClosedFormDynamics
from t3kr_pin.t3kr.identified import IdentifiedModel
from t3kr_pin.t3kr.lumped import LUMPED_NAMES, LumpedDynamics, LumpedRegressor, constants_of
from t3kr_pin.t3kr.robot import T3KR

#: The T3KRParams fields the lumped constants absorb exactly (masses, inertias, centres of mass, their split);
#: a true robot differing in any other field (lengths, layout, drive) is identified on the nominal geometry.
INERTIAL_FIELDS = frozenset({"rear_arm_mass", "forearm_mass", "nacelle_mass", "actuator_inertia", "rear_arm_inertia",
                             "rear_arm_com", "plate_mass_fraction", "forearm_model", "rear_arm_radius"})

__all__ = ["INERTIAL_FIELDS", "Identification", "ChainIdentification", "identify", "measure", "mass_matrix_error", "report_rows", "report_markdown"]


@dataclass(frozen=True)
class ChainIdentification:
    """The closed chain's own identification, on its base parameters (for any loaded chain).

    Attributes:
        names: The base parameters written out; estimate: IDIM-WLS on them (``values`` are the base parameters).
        true_values: The true robot's base parameters; condition_number: ``cond(W_base)`` in SI units.
        consistent: The LMI-consistent standard parameters and the residual they cost.
        validation_error_pct: Cycle torque RMS error of the base-parameter model, % of the RMS torque.
        consistent_validation_error_pct: The same for the LMI-consistent solution.
    """

    names: tuple
    estimate: Estimate
    true_values: np.ndarray
    condition_number: float
    consistent: ConsistentSolution
    validation_error_pct: float
    consistent_validation_error_pct: float


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found (SI units; torques joint side).

    Attributes:
        scenario: The scenario's name; seed: the seed of every draw.
        names, units: The lumped set's parameters (13).
        excitation: The optimised excitation; condition_number: ``cond(W)`` of the measured data (SI units);
            scaled_condition_number: the same with columns scaled by the nominal values (relative parameters).
        estimate: IDIM-WLS on the measured excitation; consistent: the bounded solution (masses, inertias, friction ≥ 0).
        true_values, nominal_values: The lumped set of the true robot and of the nominal one.
        shares: Each parameter's share of the torque energy.
        validation: ``{model: (rms error [N·m] per joint, % of the RMS torque)}`` on the cycle.
        mass_matrix_error: ``{model: (median, max)}`` of ``‖M − M_true‖₂ / ‖M_true‖₂`` over the workspace box.
        chain: The chain-level identification.
        figures_data: Validation torques ``(t, measured, predicted)`` for the figure.
        seconds: Wall time [s] of each stage.
        notes: What the reader must know about this identification (one line each), e.g. a true robot whose
            geometry differs from the nominal one (see :data:`INERTIAL_FIELDS`).
    """

    scenario: str
    seed: int
    names: tuple
    units: tuple
    excitation: OptimisedExcitation
    condition_number: float
    scaled_condition_number: float
    estimate: Estimate
    consistent: np.ndarray
    true_values: np.ndarray
    nominal_values: np.ndarray
    shares: np.ndarray
    validation: dict
    mass_matrix_error: dict
    chain: ChainIdentification
    figures_data: tuple
    seconds: dict
    notes: tuple = ()

    def model(self) -> IdentifiedModel:
        """The identified model (the consistent solution) as ``model.toml`` holds it."""
        v = self.consistent
        rel = dict(zip(self.names, (float(x) for x in self.estimate.rel_std_pct), strict=True))
        return IdentifiedModel(
            dict(zip(LUMPED_NAMES, (float(x) for x in v[:5]), strict=True)), rel,
            tuple(float(x) for x in v[5::2]), tuple(float(x) for x in v[6::2]),
            {"scenario": self.scenario, "seed": str(self.seed), "method": "IDIM-WLS, bounded (masses, inertias, friction >= 0)",
             "condition_number": f"{self.condition_number:.1f}"},
        )


def measure(reference, scenario: Scenario, true: T3KRParams, nominal: T3KRParams, ip: IdentificationParams, seed: int) -> Samples:
    """Track ``reference`` with the ``true`` robot in the ``scenario``'s plant; the processed measurements.

    The controller is ``ip.controller`` on the ``nominal`` robot's model (:func:`~t3kr_pin.experiments.run.build_controller`).

    The encoders' noise is the plant's (seeded by ``seed``); the drives' torque noise is
    ``ip.torque_noise_std`` (motor side, seeded by ``seed + 1``).

    Raises:
        SimulationError: the tracking run failed (an excitation the controller cannot follow).
    """
    ctrl = build_controller(scenario, ip.controller, nominal)
    res = simulate(Plant.of(true, scenario.plant, scenario.plant_model), reference, ctrl, seed=seed,
                   inform_payload=scenario.inform_payload)
    if res.failed:
        raise SimulationError(f"identification run: {res.failure}", res.failure_time)
    rng = np.random.default_rng([seed, 1])
    tau = res.tau + rng.normal(0.0, ip.torque_noise_std * true.gear_ratio, res.tau.shape)
    return prepare(res.t, res.q_meas, tau, res.payload, cutoff=ip.filter_cutoff, decimation=ip.decimation, order=ip.filter_order,
                   coulomb_velocity_scale=scenario.plant.friction_velocity_scale)


def mass_matrix_error(model, true_model, kinematics, points_per_axis: int = 4) -> tuple[float, float]:
    """``(median, max)`` of ``‖M − M_true‖₂ / ‖M_true‖₂`` on a grid over the workspace box (corners included).

    Args:
        model, true_model: T3KR dynamics taking a known pose (``mass_and_bias(q, qd, X)``).
        kinematics: The robot's kinematics (its workspace box and inverse kinematics).
        points_per_axis: Grid values per pose coordinate.
    """
    lo, hi = kinematics.workspace_box()
    axes = [np.linspace(lo[i], hi[i], points_per_axis) for i in range(4)]
    X = np.array(list(itertools.product(*axes)))
    q = kinematics.inverse_kinematics(X)
    err = []
    for k in range(X.shape[0]):
        M = model.mass_and_bias(q[k], np.zeros(4), X[k])[0]
        Mt = true_model.mass_and_bias(q[k], np.zeros(4), X[k])[0]
        err.append(np.linalg.norm(M - Mt, 2) / np.linalg.norm(Mt, 2))
    return float(np.median(err)), float(np.max(err))


def _error_pct(tau, pred, joints) -> tuple[np.ndarray, float]:
    e = tau - pred
    per = np.array([np.sqrt(np.mean(e[joints == j] ** 2)) for j in range(4)])
    return per, float(100.0 * np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(tau**2)))


def identify(scenario: Scenario, params: T3KRParams | None = None, ip: IdentificationParams | None = None, seed: int = 0,
             progress=None) -> Identification:
    """Identify the scenario's true robot (see the module's docstring).

    Args:
        scenario: Its ``[robot]`` table is the true robot (the nominal one when empty), its plant the measurement.
        params: The nominal robot (default :class:`~t3kr_pin.params.T3KRParams`): planning and the prior.
        ip: Excitation and processing settings (default: the scenario's, :meth:`~t3kr_pin.experiments.scenario.Scenario.identification_params`).
        seed: Seeds the excitation's starting guess, the encoder noise and the torque noise.
        progress: Called with a one-line description as each stage starts (e.g. ``print``); ``None`` for silence.
    """
    say = progress or (lambda _msg: None)
    nominal = params or T3KRParams()
    true = scenario.true_robot(nominal)
    ip = ip or scenario.identification_params()
    pp = scenario.plant
    T = pp.control_period
    robot = T3KR.from_params(nominal)
    kin = robot.kinematics
    reg = LumpedRegressor(nominal, pp.friction_velocity_scale)
    nominal_values = reg.parameters(nominal, pp.coulomb_friction, pp.viscous_friction)
    true_values = reg.parameters(true, pp.coulomb_friction, pp.viscous_friction)
    nominal_model = ClosedFormDynamics(nominal)
    seconds = {}
    other = sorted(k for k, v in scenario.robot.items() if k not in INERTIAL_FIELDS and v != getattr(nominal, k))
    notes = () if not other else (
        f"the true robot's {', '.join(other)} differ from the nominal: the lumped model keeps the nominal geometry and "
        "drive, so the constants absorb the difference only approximately (on a real robot, calibrate the kinematics first)",
    )

    # 1. excitation, on the nominal robot
    t0 = time.perf_counter()
    say("optimising the excitation (SLSQP on cond(W); ~10 s)")
    lo, hi = kin.workspace_box()
    limits = ExcitationLimits(ip.speed_fraction * nominal.motor_speed_limit / nominal.gear_ratio, ip.acceleration_limit,
                              ip.torque_fraction * nominal.joint_torque_limit, (lo, hi))
    start = kin.inverse_kinematics(np.array([*scenario.home, 0.0]))
    opt = optimise_excitation(lambda q, qd, qdd: reg.stacked(q, qd, qdd)[0], nominal_model.inverse_dynamics, kin,
                              np.ones(reg.size), limits, start, ip.base_frequency, ip.harmonics, ip.optimisation_points,
                              ip.optimisation_iterations, seed)
    seconds["excitation"] = time.perf_counter() - t0

    # 2. measurement on the true robot
    t0 = time.perf_counter()
    say(f"measuring: the true robot tracks {ip.periods} periods ({ip.periods * opt.excitation.period:g} s) in the plant")
    ref = opt.excitation.reference(kin, ip.periods * opt.excitation.period, T)
    data = measure(ref, scenario, true, nominal, ip, seed)
    joints = data.joints()
    W, tp = reg.stacked(data.q, data.qd, data.qdd, data.payload, data.coulomb)
    y = data.tau.ravel() - tp
    seconds["measurement"] = time.perf_counter() - t0

    # 3. estimation on the lumped set
    t0 = time.perf_counter()
    say("estimating (IDIM-WLS, bounds; the chain's base parameters and LMIs)")
    est = weighted_least_squares(W, y, joints, scale=nominal_values)
    s = np.linalg.svd(W, compute_uv=False)
    cond = float(s[0] / s[-1])
    s2 = np.linalg.svd(W * np.abs(nominal_values), compute_uv=False)
    lower = np.zeros(reg.size)
    lower[LUMPED_NAMES.index("m_req")] = -np.inf  # a first moment has no sign
    consistent = bounded_least_squares(W, y, joints, lower, np.full(reg.size, np.inf))
    shares = torque_shares(W, est.values)

    # the chain level: W = Sᵀ Y_tree on the nominal geometry, the base set from random exciting states
    pin_model = robot.dynamics("exact", backend="pinocchio")
    creg = ChainRegressor(pin_model, pp.friction_velocity_scale)
    rng = np.random.default_rng([seed, 2])
    Xr = np.column_stack([rng.uniform(lo[i], hi[i], 60) for i in range(4)])
    qr = kin.inverse_kinematics(Xr)
    base = creg.base_parameters(qr, rng.normal(0, 3, qr.shape), rng.normal(0, 100, qr.shape))
    keep = [i for i, c in enumerate(base.columns) if creg.names[c] != "payload.m"]  # no payload on the excitation
    Wc = creg.stacked(data.q, data.qd, data.qdd, data.coulomb)
    Wb = Wc[:, base.columns[keep]]
    cest = weighted_least_squares(Wb, y, joints)
    sc_ = np.linalg.svd(Wb, compute_uv=False)
    true_pi = ChainRegressor(T3KR.from_params(true).dynamics("exact", backend="pinocchio"), pp.friction_velocity_scale).standard(
        pp.coulomb_friction, pp.viscous_friction)
    prior = creg.standard(pp.coulomb_friction, pp.viscous_friction)
    motor_cols = [i for i, n in enumerate(creg.names) if n.endswith((".rotor", ".fc", ".fv"))]
    pay = [i for i, n in enumerate(creg.names) if n == "payload.m"]
    Wc_fit = np.delete(Wc, pay, axis=1)
    lmi = consistent_chain_parameters(Wc_fit, y, joints, creg.bodies, np.delete(prior, pay), nonnegative=motor_cols)
    seconds["estimation"] = time.perf_counter() - t0

    # 4. validation on the scenario's cycle (not used above)
    t0 = time.perf_counter()
    say("validating on the pick-and-throw cycle")
    _, cyc = plan_scenario(scenario, nominal)
    val = measure(cyc, scenario, true, nominal, ip, seed + 1000)
    vj = val.joints()
    Wv, tpv = reg.stacked(val.q, val.qd, val.qdd, val.payload, val.coulomb)
    yv = val.tau.ravel()
    validation = {}
    id_model = LumpedDynamics(nominal, consistent[:5])
    for label, theta in (("identified", consistent), ("identified (WLS)", est.values), ("true", true_values),
                         ("nominal exact", nominal_values)):
        validation[label] = _error_pct(yv, Wv @ theta + tpv, vj)
    # the paper's model as the controllers use it: Codourey, +25 % on I_arm, no friction
    cod = robot.dynamics("codourey", arm_inertia_error=pp.arm_inertia_error)
    cod_theta = np.concatenate([constants_of(cod), np.zeros(8)])
    validation["codourey +25 %"] = _error_pct(yv, Wv @ cod_theta + tpv, vj)
    Wcv = creg.stacked(val.q, val.qd, val.qdd, val.coulomb)
    pred_chain = Wcv[:, base.columns[keep]] @ cest.values + (Wcv[:, pay[0]] * np.repeat(val.payload, 4) if pay else 0.0)
    pred_lmi = np.delete(Wcv, pay, axis=1) @ lmi.values + (Wcv[:, pay[0]] * np.repeat(val.payload, 4) if pay else 0.0)
    true_model = ClosedFormDynamics(true)
    mme = {
        "identified": mass_matrix_error(id_model, true_model, kin),
        "nominal exact": mass_matrix_error(nominal_model, true_model, kin),
        "codourey +25 %": mass_matrix_error(cod, true_model, kin),
    }
    seconds["validation"] = time.perf_counter() - t0
    chain = ChainIdentification(
        tuple(base.names[i] for i in keep), cest, base.of(true_pi)[keep], float(sc_[0] / sc_[-1]), lmi,
        _error_pct(yv, pred_chain, vj)[1], _error_pct(yv, pred_lmi, vj)[1],
    )
    return Identification(
        scenario.name, seed, reg.names, reg.units, opt, cond, float(s2[0] / s2[-1]), est, consistent, true_values,
        nominal_values, shares, validation, mme, chain, (val.t, val.tau, (Wv @ consistent + tpv).reshape(-1, 4)), seconds,
        notes,
    )


def report_rows(result: Identification) -> list[dict]:
    """One row per lumped parameter of ``result``: value, σ, %σ, torque share, consistent, true and nominal values (SI units)."""
    e = result.estimate
    return [
        {"parameter": n, "unit": u, "wls": float(e.values[k]), "std": float(e.std[k]), "rel_std_pct": float(e.rel_std_pct[k]),
         "torque_share_pct": float(100 * result.shares[k]), "consistent": float(result.consistent[k]),
         "true": float(result.true_values[k]), "nominal": float(result.nominal_values[k]),
         "error_pct": float(100 * (result.consistent[k] / result.true_values[k] - 1)) if result.true_values[k] else float("nan")}
        for k, (n, u) in enumerate(zip(result.names, result.units, strict=True))
    ]


def report_markdown(result: Identification) -> str:
    """``report.md`` of ``result``: the condition numbers, %σ, residuals, the cross-validation and the mass-matrix error."""
    r = result
    e = r.estimate
    lines = [
        f"# Identification of scenario `{r.scenario}` (seed {r.seed})", "",
        "The lumped set (the closed-form model the controllers run): five constants and each motor's friction.", "",
        f"- excitation: {r.excitation.excitation.sine.shape[1]} harmonics at {r.excitation.excitation.base_frequency:g} Hz, "
        f"cond(W) {r.excitation.initial_condition_number:.0f} at the starting guess -> {r.excitation.condition_number:.1f} "
        f"({r.excitation.iterations} SLSQP iterations; every limit held: {r.excitation.feasible})",
        f"- measured regressor: cond(W) = {r.condition_number:.1f} in SI units; {r.scaled_condition_number:.0f} with each "
        "column scaled by its nominal value (relative parameters)",
        f"- residual RMS per joint [N m]: {', '.join(f'{v:.3f}' for v in e.residual_rms)}", "",
        *(f"- **note**: {n}" for n in r.notes), *([""] if r.notes else []),
        "| parameter | unit | identified | %σ | torque share [%] | true | error [%] | nominal |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in report_rows(r):
        lines.append(f"| {row['parameter']} | {row['unit']} | {row['consistent']:.6g} | {row['rel_std_pct']:.2f} | "
                     f"{row['torque_share_pct']:.3f} | {row['true']:.6g} | {row['error_pct']:+.2f} | {row['nominal']:.6g} |")
    lines += ["", "Cross-validation on the scenario's pick-and-throw cycle (not used for identification): torque RMS error",
              "", "| model | RMS error per joint [N m] | % of the RMS torque |", "|---|---|---|"]
    for label, (per, pct) in r.validation.items():
        lines.append(f"| {label} | {', '.join(f'{v:.3f}' for v in per)} | {pct:.2f} |")
    lines += ["", "Mass matrix against the true robot's over the workspace box (4⁴ poses, corners included): "
              "‖M − M_true‖₂ / ‖M_true‖₂", "", "| model | median [%] | max [%] |", "|---|---|---|"]
    for label, (med, mx) in r.mass_matrix_error.items():
        lines.append(f"| {label} | {100 * med:.2f} | {100 * mx:.2f} |")
    c = r.chain
    rel = np.sort(c.estimate.rel_std_pct)
    lines += [
        "", "## The closed chain's own base parameters", "",
        f"W = Sᵀ Y_tree (Pinocchio's tree regressor through the loop closure) reduces to {len(c.names)} base parameters "
        "(four chains that may differ).",
        f"- cond(W_base) = {c.condition_number:.0f} in SI units on the same excitation",
        f"- %σ: median {np.median(rel):.1f}, {int(np.sum(rel < 5))} of {rel.size} below 5 %, largest {rel[-1]:.0f}",
        f"- physically consistent solution (pseudo-inertia LMIs, {c.consistent.solver}): residual {c.consistent.cost_pct:+.2f} % "
        f"against plain least squares; smallest pseudo-inertia eigenvalue {c.consistent.min_eigenvalue:.2e} kg m²",
        f"- cross-validated torque error: {c.validation_error_pct:.2f} % (WLS on the base set), "
        f"{c.consistent_validation_error_pct:.2f} % (the consistent solution)", "",
        "| base parameter | identified | %σ | true |", "|---|---|---|---|",
    ]
    for name, v, s, t in zip(c.names, c.estimate.values, c.estimate.rel_std_pct, c.true_values, strict=True):
        lines.append(f"| `{name}` | {v:.6g} | {s:.1f} | {t:.6g} |")
    lines += ["", f"Wall time: {', '.join(f'{k} {v:.1f} s' for k, v in r.seconds.items())}.", ""]
    return "\n".join(lines)
