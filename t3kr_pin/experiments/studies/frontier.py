"""The throughput-precision frontier: plans and gains searched together, judged on held-out cases.

For each controller a multi-objective Optuna study searches the plan (planner, acceleration cap
[G], jerk ramp time [s], torque reserve, release acceleration bound [m/s²], sampled or zero-order-hold-consistent
reference) and the controller's gains at once, for two objectives on
the training cases (perturbed as in the Monte Carlo, :func:`~.tuning.training_cases`):

* the throughput, ``60 × objects / cycle time`` [throws/min], maximised;
* the landing miss's 95th percentile over every object thrown in the training cases [mm], minimised;

with the constraint that no training case fails (``Trial.set_constraint``: a trial with a failed
case is infeasible, not scored). A plan the planner cannot make under its limits (a reserve the
S-curve's torque breaks, an acceleration toppra cannot reach) fails the trial, with the reason.

**Discrete plan parameters.** The plan parameters move on steps (0.5 G, 5 ms, 0.05 of the limit),
so that trials share plans: each plan is made once, by the first trial that needs it, and kept
as ``DIR/plans/KEY.json`` (a ``plan.json``; a plan that cannot be made as ``KEY.error``); every
trial loads its plan from that file, as ``t3kr montecarlo --plan`` does.

**Reproducible on any cluster.** Trials are asked in batches of ``batch``, run on the Dask
client (one task per trial: its plan, then its training cases), and told in trial order when the
whole batch is back, so the sampler sees the same history whatever the number of workers.

**The frontier.** The feasible trials not dominated on the training objectives are each run on
``heldout`` held-out cases (study seed ``2 seed + 1``, never a training case) through
:func:`~.montecarlo.montecarlo` itself, with the trial's plan file and gains: the point's
directory (``DIR/points/CONTROLLER-TRIAL/``) holds ``plan.json``, ``gains.toml``, ``runs.csv`` and
``study.json``, and ``t3kr montecarlo SCENARIO --plan plan.json --gains gains.toml --controllers
CONTROLLER --runs M --seed S`` re-runs it to the same figures. The held-out figures, not the
training ones, decide which points are on the frontier (:func:`frontier_rows`).

Everything lives in ``DIR``: the Optuna journal (``optuna.journal``), the plans and the points, so
an interrupted frontier resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t3kr_pin.errors import ArgumentError, T3KRError
from t3kr_pin.experiments.planning import load_plan_for, plan_record, plan_with, write_plan
from t3kr_pin.experiments.studies.montecarlo import MonteCarloStudy, montecarlo, run_case, summarize
from t3kr_pin.experiments.studies.tuning import gain_space, table2_gains, training_cases
from t3kr_pin.output import replace_atomically
from t3kr_pin.params import FeedbackBudget

__all__ = ["plan_space", "PLAN_SPACE", "RELEASE_ACCELERATIONS", "PlanChoice", "FrontierPoint", "frontier", "frontier_rows", "pareto", "FRONTIER_SAMPLERS"]

#: The plan parameters searched: ``name -> (low, high, step)``; ``planner`` is one of the planners given.
PLAN_SPACE = {
    "acceleration_g": (6.0, 14.0, 0.5),     # the S-curve's cap on |Xdd| [G] (and the TCP caps of toppra and CasADi)
    "jerk_ramp_time": (0.01, 0.04, 0.005),  # time to reach it [s]: the S-curve's (and CasADi's) jerk
    "torque_reserve": (0.0, 0.3, 0.05),     # fraction of the motor torque kept for feedback
}
#: The release-acceleration bounds searched [m/s², per axis]; 0 is none (toppra and CasADi; the S-curve releases at 0).
RELEASE_ACCELERATIONS = (0.0, 5.0, 10.0, 20.0, 40.0)


def plan_space(scenario) -> tuple[dict, tuple]:
    """``(PLAN_SPACE, RELEASE_ACCELERATIONS)`` searched on ``scenario``'s robot: the T3KR's (6-14 G, the ranges its
    frontier was run with), or for another robot its acceleration cap from half to twice the scenario's in eighths
    of it (nothing of the T3KR's 6-14 G applies to it) and no release bound (its S-curve releases at zero acceleration)."""
    return scenario.kind.frontier_space(scenario, PLAN_SPACE, RELEASE_ACCELERATIONS)


#: The limit set each planner is run with where the robot allows it: toppra cannot hold a jerk cap, CasADi holds the
#: S-curve's. On another robot toppra and CasADi hold its torque only (``torque``: see :func:`plan_limits`).
_LIMITS = {"scurve": "same-jerk", "toppra": "same", "casadi": "same-jerk"}


def plan_limits(planner: str, scenario) -> str:
    """The limit set the frontier plans ``planner`` with on ``scenario``'s robot: :data:`_LIMITS`' where the planner
    holds it there, else the closest it holds (``same``, then ``torque``)."""
    from t3kr_pin.experiments.planning import PLANNERS

    held = PLANNERS[planner].limit_sets_for(scenario.load_robot())
    return next(s for s in (_LIMITS[planner], "same", "torque") if s in held)
#: Samplers :func:`frontier` accepts.
FRONTIER_SAMPLERS = ("tpe", "nsga2")


@dataclass(frozen=True)
class PlanChoice:
    """A point of the plan space: ``planner``, the :data:`PLAN_SPACE` values ``acceleration_g`` [G],
    ``jerk_ramp_time`` [s] and ``torque_reserve`` (fraction of the limit), the ``reference`` kind
    (``"sampled"`` or ``"zoh"``), the ``release_acceleration`` bound [m/s², per axis; 0: none; not with arcs] and the
    ``ballistic_window``: half-width [s] of the free-flight arc at each release (0: none)."""

    planner: str
    acceleration_g: float
    jerk_ramp_time: float
    torque_reserve: float
    reference: str = "sampled"
    release_acceleration: float = 0.0
    ballistic_window: float = 0.0

    @property
    def key(self) -> str:
        """The plan's file name in ``DIR/plans`` (the values rounded to their steps)."""
        rel = f"-rel{self.release_acceleration:.0f}" if self._release_bound() is not None else ""
        arc = f"-arc{1e3 * self.ballistic_window:.1f}ms" if self.ballistic_window > 0 else ""
        return (f"{self.planner}-a{self.acceleration_g:.1f}-j{1e3 * self.jerk_ramp_time:.0f}ms-r{self.torque_reserve:.2f}"
                f"{rel}{arc}-{self.reference}")

    def _release_bound(self) -> float | None:
        # the S-curve releases at zero acceleration and a free-flight arc at gravity: the bound is the planners' with a
        # free release acceleration
        free = self.release_acceleration > 0 and self.planner != "scurve" and self.ballistic_window == 0
        return self.release_acceleration if free else None

    def scenario(self, base):
        """``base`` with this choice's motion caps and free-flight arcs."""
        return base.replace(acceleration_g=self.acceleration_g, jerk_ramp_time=self.jerk_ramp_time,
                            ballistic_window=self.ballistic_window)

    def make(self, base, intervals: int = 24):
        """``(plan, reference, record)`` of ``base``'s task under this choice (:func:`~t3kr_pin.experiments.planning.plan_with`)."""
        sc = self.scenario(base)
        release = self._release_bound()
        budget = FeedbackBudget(self.torque_reserve, release_acceleration=release, intervals=intervals)
        limits = plan_limits(self.planner, base)
        plan, ref = plan_with(sc, self.planner, limits, budget=budget, reference=self.reference)
        return plan, ref, plan_record(sc, self.planner, limits, plan, ref, budget=budget, reference=self.reference)


def _choice(params: dict, scenario) -> PlanChoice:
    """The plan choice of a trial's ``params`` on ``scenario``: a planner held to the robot's torque only ignores the
    tool caps, so they read as the scenario's (one plan file, not one per value it cannot see)."""
    planner = str(params["planner"])
    accel, ramp = round(float(params["acceleration_g"]), 6), round(float(params["jerk_ramp_time"]), 6)
    if plan_limits(planner, scenario) == "torque":
        accel, ramp = float(scenario.acceleration_g), float(scenario.jerk_ramp_time)
    # Optuna's stepped floats carry their rounding (0.15000000000000002): back to the step's digits
    return PlanChoice(planner, accel, ramp, round(float(params["torque_reserve"]), 6), str(params.get("reference", "sampled")),
                      float(params.get("release_acceleration", 0.0)), float(params.get("ballistic_window", 0.0)))


def _plans_dir(out: Path, scenario) -> Path:
    """Where the frontier in ``out`` keeps its plan files: ``plans/``, or for plans held on an identified model
    ``plans-<its digest>/`` (a plan of one robot is never reused for another)."""
    if scenario.plan_model == "exact":
        return out / "plans"
    return out / f"plans-{hashlib.sha256(scenario.plan_model.encode()).hexdigest()[:10]}"


def _plan_file(base, choice: PlanChoice, plans: Path, intervals: int) -> Path:
    """The plan file of ``choice`` (made and written on first use), or :class:`T3KRError` with the planner's reason."""
    path, error = plans / f"{choice.key}.json", plans / f"{choice.key}.error"
    if error.exists():
        raise T3KRError(error.read_text())
    if not path.exists():
        try:
            _, _, record = choice.make(base, intervals)
        except T3KRError as err:
            reason = f"{choice.key}: {err}"
            replace_atomically(error, lambda fh: fh.write(reason))
            raise T3KRError(reason) from None
        write_plan(path, record)  # atomic: two workers making the same plan write the same file
    return path


def _trial_task(args) -> dict:
    """One trial on a worker: its plan (from the plan files), then its training cases; plain data back."""
    base, controller, gains, params, cases, plans, intervals = args
    choice = _choice(params, base)
    try:
        path = _plan_file(base, choice, Path(plans), intervals)
        planned = load_plan_for(base, path)
    except T3KRError as err:
        return {"error": str(err)}
    rows = []
    for case in cases:
        sc = case.scenario.replace(gains={**case.scenario.gains, controller: dict(gains)})
        rows.extend(run_case(dataclasses.replace(case, scenario=sc), (controller,), planned))
    cycle = float(planned[0].duration)
    objects = sum(1 for e in planned[0].events if e.kind == "release")
    return {"rows": rows, "cycle_time_s": cycle, "throws_per_minute": 60.0 * objects / cycle}


def _training_outcome(result: dict) -> tuple[float, float, int]:
    """``(throws/min, landing p95 [mm], failures)`` of a trial's training result."""
    rows = result["rows"]
    failures = sum(bool(r["failed"]) for r in rows)
    misses = [float(x) for r in rows if not r["failed"] for x in str(r["landing_misses_mm"]).split(";") if x]
    p95 = float(np.percentile(misses, 95)) if misses else 1e3  # nothing ran: infeasible anyway
    return result["throws_per_minute"], p95, failures


def pareto(points) -> list[int]:
    """Indices of the points ``(throughput, miss)`` not dominated (more throughput and less miss, one strictly)."""
    out = []
    for i, (a, b) in enumerate(points):
        if not any((c >= a and d <= b) and (c > a or d < b) for j, (c, d) in enumerate(points) if j != i):
            out.append(i)
    return out


@dataclass
class FrontierPoint:
    """A feasible training-front trial judged on the held-out cases.

    Attributes:
        controller, trial: The controller and its study's trial number.
        choice: The :class:`PlanChoice`. gains: The trial's gains.
        cycle_time_s, throws_per_minute: The plan's cycle time [s] and throughput [throws/min].
        train_landing_p95_mm: The training objective [mm].
        heldout: The held-out summary row (:func:`~.montecarlo.summarize`: failure rate, RMSE and landing percentiles [mm]).
        directory: The point's directory (plan.json, gains.toml, runs.csv, study.json).
    """

    controller: str
    trial: int
    choice: PlanChoice
    gains: dict
    cycle_time_s: float
    throws_per_minute: float
    train_landing_p95_mm: float
    heldout: dict
    directory: Path


def _sampler(name: str, seed: int, batch: int):
    import optuna

    if name == "tpe":  # reads the trials' constraints (Trial.set_constraint); the batch is told at once: no liar
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=False, n_startup_trials=max(10, batch))
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(4, batch))
    raise ArgumentError(f"frontier: sampler = {name!r}; expected one of {list(FRONTIER_SAMPLERS)}")


def _gains_toml(controller: str, gains: dict) -> str:
    lines = [f"# gains of a frontier point (`t3kr frontier`): {controller}", f'[gains."{controller}"]']
    return "\n".join(lines + [f"{k} = {v!r}" for k, v in gains.items()]) + "\n"


def frontier(
    scenario, controller: str, trials: int, train: int, heldout: int, seed: int, out, client=None,
    planners=("scurve", "toppra", "casadi"), batch: int = 8, sampler: str = "tpe", intervals: int = 16,
    progress: bool = False, references=("sampled", "zoh"), windows=(0.0,),
) -> list[FrontierPoint]:
    """Search ``controller``'s frontier on ``scenario``'s task; returns its held-out points (see the module docstring).

    Args:
        scenario: The base scenario: its task (home, picks, masses, target, dwell, velocity cap), plant,
            controller settings and ``[montecarlo]`` perturbations.
        controller: The controller's name (its gains are searched as by ``t3kr tune``, :func:`~.tuning.gain_space`).
        trials: Finished trials wanted in the study (a study found in ``out`` is continued up to it).
        train: Training cases per trial (seed ``2 seed``). heldout: Held-out cases per front point (seed ``2 seed + 1``).
        seed: Seed of the cases and of the sampler.
        out: The frontier's directory (``optuna.journal``, ``plans/``, ``points/``).
        client: A Dask client (``None``: this process).
        planners: The planners searched (names of :data:`~t3kr_pin.experiments.planning.PLANNERS`).
        batch: Trials asked and told together (the result does not depend on the number of workers).
        sampler: ``"tpe"`` (multi-objective TPE, default) or ``"nsga2"`` (:data:`FRONTIER_SAMPLERS`).
        intervals: CasADi's constant-jerk intervals per phase (16: 1.0025 s against 1.0002 s with 24 at
            9 G, in two thirds of the time).
        progress: Progress bars (trials, then held-out points).
        references: The reference kinds searched (:data:`~t3kr_pin.experiments.planning.REFERENCES`): the plan's
            sampled accelerations, or the zero-order-hold-consistent ones; the first is the baseline trial's.
        windows: The free-flight arcs' half-widths searched [s] (``CycleSpec.ballistic_window``, each in [0, 0.05]);
            the default ``(0.0,)`` searches none (the paper's releases, and the same trials as before the option).

    Raises:
        ArgumentError: an unknown planner or sampler, a batch < 1, or a window outside [0, 0.05] s.
    """
    import optuna

    windows = tuple(windows)
    if not windows or not all(isinstance(w, (int, float)) and 0.0 <= w <= 0.05 for w in windows):
        raise ArgumentError(f"frontier: windows = {windows!r}; expected half-widths in [0, 0.05] s")
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState

    from t3kr_pin.experiments.planning import PLANNERS, REFERENCES

    bad = [p for p in planners if p not in PLANNERS]
    if bad or not planners:
        raise ArgumentError(f"frontier: planners {list(planners)}; expected some of {list(PLANNERS)}")
    if not references or any(r not in REFERENCES for r in references):
        raise ArgumentError(f"frontier: references {list(references)}; expected some of {list(REFERENCES)}")
    if set(references) - set(scenario.kind.references):
        raise ArgumentError(f"frontier: robot {scenario.robot_spec.name!r} plans with reference "
                            f"{' or '.join(repr(r) for r in scenario.kind.references)} only (the zoh reference is solved on "
                            "the T3KR's plant); pass --references sampled")
    plan_params, releases = plan_space(scenario)
    a_lo, a_hi, _ = plan_params["acceleration_g"]
    j_lo, j_hi, _ = plan_params["jerk_ramp_time"]
    if not (isinstance(batch, int) and batch >= 1):
        raise ArgumentError(f"frontier: batch = {batch!r}; expected an integer >= 1")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out = Path(out)
    _plans_dir(out, scenario).mkdir(parents=True, exist_ok=True)
    (out / "points").mkdir(exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(out / "optuna.journal")))
    name = f"{scenario.name}-{controller}-frontier-{'+'.join(planners)}-train{train}-seed{seed}-{sampler}"
    if scenario.plan_model != "exact":  # another robot's plans: another study
        name += f"-{_plans_dir(out, scenario).name}"
    study = optuna.create_study(study_name=name, storage=storage, load_if_exists=True,
                                directions=["maximize", "minimize"], sampler=_sampler(sampler, seed, batch))
    for t in study.trials:  # an interrupted batch: its trials never come back
        if t.state == TrialState.RUNNING:
            study.tell(t.number, state=TrialState.FAIL)
    space = {"planner": optuna.distributions.CategoricalDistribution(list(planners)),
             "reference": optuna.distributions.CategoricalDistribution(list(references)),
             "release_acceleration": optuna.distributions.CategoricalDistribution(list(releases))}
    if tuple(windows) != (0.0,):  # searched only when asked: a default frontier samples what it sampled before
        space["ballistic_window"] = optuna.distributions.CategoricalDistribution([float(w) for w in windows])
    space.update({k: optuna.distributions.FloatDistribution(lo, hi, step=st) for k, (lo, hi, st) in plan_params.items()})
    gains = gain_space(controller, scenario)
    space.update({k: optuna.distributions.FloatDistribution(lo, hi, log=True) for k, (lo, hi) in gains.items()})
    if not study.trials:  # the scenario's own plan and its baseline gains first: the baseline is on the map
        study.enqueue_trial({"planner": planners[0], "reference": references[0], "release_acceleration": 0.0,
                             "acceleration_g": float(np.clip(scenario.acceleration_g, a_lo, a_hi)),
                             "jerk_ramp_time": float(np.clip(scenario.jerk_ramp_time, j_lo, j_hi)), "torque_reserve": 0.0,
                             **table2_gains(controller, scenario)})
    cases = training_cases(scenario, train, seed)
    if any(c.replan for c in cases):
        raise ArgumentError("frontier: the scenario's [montecarlo] table jitters the picks or the target; the frontier "
                            "plans one cycle per trial (set them to {fixed = 0.0})")
    done = sum(t.state in (TrialState.COMPLETE, TrialState.FAIL) for t in study.trials)
    bar = _bar(progress, trials, done, f"frontier {controller}", "trial")
    while done < trials:
        asked = [study.ask(space) for _ in range(min(batch, trials - done))]
        tasks = [(scenario, controller, {k: v for k, v in t.params.items() if k in gains}, t.params, cases,
                  str(_plans_dir(out, scenario)), intervals) for t in asked]
        results = [_trial_task(a) for a in tasks] if client is None else client.gather(client.map(_trial_task, tasks, pure=False))
        for trial, result in zip(asked, results):  # in trial order: the same history on any cluster
            if "error" in result:
                trial.set_user_attr("failure", result["error"])
                study.tell(trial, state=TrialState.FAIL)
                continue
            tpm, p95, failures = _training_outcome(result)
            trial.set_user_attr("failures", failures)
            trial.set_user_attr("cycle_time_s", result["cycle_time_s"])
            trial.set_constraint("failed_cases", float(failures))
            study.tell(trial, [tpm, p95])
        done += len(asked)
        if bar is not None:
            bar.update(len(asked))
    if bar is not None:
        bar.close()
    return _judge(study, scenario, controller, heldout, seed, out, client, progress)


def _bar(progress: bool, total: int, initial: int, desc: str, unit: str):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit=unit)


def _judge(study, scenario, controller: str, heldout: int, seed: int, out: Path, client, progress: bool) -> list[FrontierPoint]:
    """The training front's feasible trials, each run on the held-out cases (resumed where a point's study is)."""
    from optuna.trial import TrialState

    ok = [t for t in study.trials if t.state == TrialState.COMPLETE and t.user_attrs.get("failures", 1) == 0]
    front = [ok[i] for i in pareto([(t.values[0], t.values[1]) for t in ok])]
    points = []
    bar = _bar(progress, len(front), 0, f"held-out {controller}", "point")
    for t in sorted(front, key=lambda t: t.number):
        choice = _choice(t.params, scenario)
        gains = {k: v for k, v in t.params.items() if k in gain_space(controller, scenario)}
        where = out / "points" / f"{controller}-{t.number:04d}"
        where.mkdir(exist_ok=True)
        plan_file = where / "plan.json"
        if not plan_file.exists():
            plan_file.write_bytes((_plans_dir(out, scenario) / f"{choice.key}.json").read_bytes())
        (where / "gains.toml").write_text(_gains_toml(controller, gains))
        sc = scenario.replace(gains={**scenario.gains, controller: dict(gains)})
        study_mc = MonteCarloStudy(sc, heldout, (controller,), 2 * seed + 1, plan_file=str(plan_file))
        resume = (where / "study.json").exists()
        rows = montecarlo(study_mc, where, client=client, resume=resume)
        summary = summarize(rows, (controller,))[0]
        points.append(FrontierPoint(controller, t.number, choice, gains, float(t.user_attrs["cycle_time_s"]),
                                    float(t.values[0]), float(t.values[1]), summary, where))
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return points


def frontier_rows(points: list[FrontierPoint]) -> list[dict]:
    """One ``frontier.csv`` row per point: the plan, the cycle, the training objective and the held-out figures,
    and ``on_frontier`` (among the points of its controller with no held-out failure, not dominated on held-out
    throughput and landing p95)."""
    rows = []
    for p in points:
        h = p.heldout
        rows.append({
            "controller": p.controller, "trial": p.trial, "planner": p.choice.planner,
            "acceleration_g": p.choice.acceleration_g, "jerk_ramp_time_s": p.choice.jerk_ramp_time,
            "torque_reserve": p.choice.torque_reserve, "reference": p.choice.reference,
            "release_acceleration_m_s2": p.choice.release_acceleration, "ballistic_window_s": p.choice.ballistic_window,
            "cycle_time_s": p.cycle_time_s, "throws_per_minute": p.throws_per_minute,
            "train_landing_p95_mm": p.train_landing_p95_mm, "heldout_cases": h["runs"], "failure_rate": h["failure_rate"],
            "landing_mm_p50": h["landing_mm_p50"], "landing_mm_p95": h["landing_mm_p95"], "landing_mm_p99": h["landing_mm_p99"],
            "rmse_x_mm_p95": h["rmse_x_mm_p95"], "rmse_x_mm_median": h["rmse_x_mm_median"],
            "point": p.directory.name, **{f"gain_{k}": v for k, v in p.gains.items()},
        })
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c and r["failure_rate"] == 0 and r["landing_mm_p95"] is not None]
        on = {mine[i]["trial"] for i in pareto([(r["throws_per_minute"], r["landing_mm_p95"]) for r in mine])}
        for r in rows:
            if r["controller"] == c:
                r["on_frontier"] = r["trial"] in on
    return rows


def frontier_digest(rows: list[dict]) -> str:
    """A short hash of the frontier's rows (the same seed gives the same digest on any cluster)."""
    return hashlib.sha256(json.dumps(rows, sort_keys=True, default=str).encode()).hexdigest()[:16]
