"""The landing budget: each effect switched off in turn on the same cases.

References: a Monte-Carlo study of the scenario edited by hand (the switch is that edit, nothing else), the physics of
the gripper's timing (on a zero-acceleration release a 1 ms jitter dominates the landing; on a free-flight arc it is
nothing), and an effect the scenario lacks, which is refused a share.
"""

import warnings

import pytest

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_with
from t3kr_pin.experiments.studies import MonteCarloStudy, montecarlo, summarize
from t3kr_pin.experiments.studies.landing_budget import LANDING_EFFECTS, landing_budget

RUNS = 6


def _scenario(**changes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scenario("scenario2")
    return sc.replace(plant={"release_jitter": 1e-3}, **changes)


@pytest.fixture(scope="module")
def budgets(tmp_path_factory):
    out = {}
    for w in (0.0, 3e-3):
        where = tmp_path_factory.mktemp(f"budget{w}")
        out[w] = (landing_budget(_scenario(ballistic_window=w), "erise+b", RUNS, 5, where), where)
    return out


def test_a_row_is_the_study_of_the_scenario_with_that_effect_off(budgets, tmp_path):
    rows, _ = budgets[0.0]
    present = [e for e in LANDING_EFFECTS if e not in ("release delay", "air drag", "drag uncertainty")]
    assert [r["effect"] for r in rows] == (["all effects"] + [f"without {e}" for e in LANDING_EFFECTS] + ["none"]
                                           + [f"only {e}" for e in present])
    by = {r["effect"]: r for r in rows}
    # an effect alone on the floor: the jitter alone is the scenario with every other effect switched off by hand
    floor = _scenario().replace(controller_model="exact", inform_payload=True, plant={
        "noise_std": 0.0, "coulomb_friction": 0.0, "viscous_friction": 0.0, "arm_inertia_error": 0.0}, montecarlo={
        "noise_std": {"fixed": 0.0}, "coulomb_friction": {"fixed": 0.0}, "viscous_friction": {"fixed": 0.0},
        "arm_inertia_error": {"fixed": 0.0}})
    only = summarize(montecarlo(MonteCarloStudy(floor, RUNS, ("erise+b",), 5), tmp_path / "only"), ("erise+b",))[0]
    assert by["only release jitter"]["landing_mm_p95"] == only["landing_mm_p95"]
    hand = _scenario().replace(plant={"release_jitter": 0.0})
    s = summarize(montecarlo(MonteCarloStudy(hand, RUNS, ("erise+b",), 5), tmp_path / "hand"), ("erise+b",))[0]
    assert by["without release jitter"]["landing_mm_p95"] == s["landing_mm_p95"]
    assert by["without release jitter"]["share_p95"] == pytest.approx(
        1 - s["landing_mm_p95"] / by["all effects"]["landing_mm_p95"], rel=1e-12)
    # what scenario 2 does not have is absent, not a share of 0
    for effect in ("without release delay", "without air drag", "without drag uncertainty"):
        assert by[effect]["present"] is False and by[effect]["share_p95"] is None and by[effect]["landing_mm_p95"] is None


def test_the_jitter_dominates_a_zero_acceleration_release_and_not_an_arc(budgets):
    flat = {r["effect"]: r for r in budgets[0.0][0]}
    arc = {r["effect"]: r for r in budgets[3e-3][0]}
    # measured on these 6 cases: 1 ms of jitter is 38 % of the 9 G S-curve's landing p95 (5.53 mm; 3.41 without it)
    # and 0.3 % of the same cycle's with +-3.2 ms arcs (6.37 mm, where the model error and the Codourey model's
    # structure are 56 % and 65 %: the throws swing to -1 G just before the release)
    assert flat["without release jitter"]["share_p95"] > 0.25
    assert abs(arc["without release jitter"]["share_p95"]) < 0.05


def test_a_plan_that_aims_for_the_drag_cannot_be_budgeted_without_it(tmp_path):
    """The Delta's S-curve planned against a 20 cm² drag: its releases land millimetres off in vacuum, so switching
    the drag off would be a plan's error, not the drag's share: that row says so and has no figures."""
    from t3kr_pin.experiments.planning import plan_record, write_plan

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scenario("delta").replace(drag_areas=(0.002, 0.002))
    plan, ref = plan_with(sc, "scurve", "same")
    write_plan(tmp_path / "plan.json", plan_record(sc, "scurve", "same", plan, ref))
    rows = {r["effect"]: r for r in landing_budget(sc, "erise+b", 2, 0, tmp_path / "b", plan_file=str(tmp_path / "plan.json"))}
    drag = rows["without air drag"]
    assert drag["present"] and drag["landing_mm_p95"] is None and "aims for the drag" in drag["note"]
    assert "none" not in rows and rows["all effects"]["landing_mm_p95"] is not None


def test_t3kr_budget_landing_writes_the_table(tmp_path, capsys):
    import csv

    from t3kr_pin.cli import main

    assert main(["budget", "--landing", "scenario2", "--runs", "2", "--workers", "1", "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 0
    with open(tmp_path / "b" / "landing_budget.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(LANDING_EFFECTS) + 2 + 5 and rows[0]["effect"] == "all effects"  # scenario 2: 5 effects
    text = capsys.readouterr().out
    assert "without release jitter" in text and "not in this scenario" in text
    assert main(["budget", "--landing", "scenario2", "--runs", "2"]) == 2
    assert "--out DIR is needed" in capsys.readouterr().err
