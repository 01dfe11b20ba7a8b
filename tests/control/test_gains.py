"""Declared gains: every law of the registry declares its gains, and the builder and the tuner read them.

Reference: the paper's Table 2 (typed here from the paper, not read from the code) and each law's own
constructor, whose keywords must be the declared gains and nothing else.
"""

import inspect

import numpy as np
import pytest

from t3kr_pin.control import CONTROLLERS, GainSpec, make_controller
from t3kr_pin.errors import GainError

#: Table 2 of the paper: RISE, FFPD and ERISE+ (δ is not in it).
TABLE2 = {
    "rise": {"lambda1": 674.0, "lambda2": 7.2, "ks": 21.0, "beta": 2.5},
    "ffpd": {"kp": 2863.0, "kd": 22.0},
    "erise+": {"lambda1": 150.0, "lambda2": 1.5, "ks": 21.0, "beta": 2.5},
}


@pytest.fixture(scope="module")
def model(robot):
    return robot.dynamics("codourey")


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_each_law_declares_exactly_the_gains_its_constructor_takes(name):
    cls = CONTROLLERS[name]
    keywords = [p for p in inspect.signature(cls).parameters if p not in ("model", "dof")]
    assert keywords == [s.name for s in cls.GAINS]
    assert "dof" not in cls.gain_space()
    for s in cls.GAINS:
        assert isinstance(s, GainSpec) and s.unit and s.doc
        if s.tuning is not None:
            assert s.tuning[0] < s.default < s.tuning[1]


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_built_with_no_gains_a_law_holds_its_declared_defaults(name, model):
    ctrl = make_controller(name, model)
    got = ctrl.gains()
    for s in CONTROLLERS[name].GAINS:
        if s.name == "feedback_scale":
            assert ctrl.scale == s.default
        else:
            np.testing.assert_array_equal(np.atleast_1d(got[s.name]), np.full(4 if s.per_joint else 1, s.default))


@pytest.mark.parametrize("name", sorted(TABLE2))
def test_table_2_values_are_declared_and_are_the_defaults(name):
    specs = {s.name: s for s in CONTROLLERS[name].GAINS}
    for gain, value in TABLE2[name].items():
        assert specs[gain].table2 == value and specs[gain].default == value
    undeclared = {s.name for s in specs.values() if s.table2 is not None} - set(TABLE2[name])
    assert not undeclared  # no value is claimed from Table 2 that the paper does not give


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_the_tuners_space_is_a_decade_around_each_default_and_delta_five_decades(name):
    from t3kr_pin.experiments.studies import gain_space
    from t3kr_pin.experiments.studies.tuning import table2_gains

    space, defaults = gain_space(name), table2_gains(name)
    assert set(space) == set(defaults) and "feedback_scale" not in space and "delta_gain_max" not in space
    for gain, (lo, hi) in space.items():
        if gain == "delta":
            assert (lo, hi) == (1e9, 1e14)
        else:
            assert (lo, hi) == pytest.approx((defaults[gain] / 10.0, defaults[gain] * 10.0), rel=1e-15)


def test_the_joint_count_comes_from_the_model_or_is_asked_for(model):
    assert make_controller("pd", model).gains()["kp"].shape == (4,)  # the model gives it
    assert make_controller("rise", dof=2).gains()["lambda1"].shape == (2,)
    with pytest.raises(GainError, match=r"controller 'pd' needs the number of actuated joints: pass its model or dof=N"):
        make_controller("pd")
    with pytest.raises(GainError, match=r"dof = 3, but its model has 4 actuated joints"):
        make_controller("rise", model, dof=3)
    with pytest.raises(GainError, match=r"controller 'pd' has no gain \['dof2'\]; its gains: \['kp', 'kd', 'feedback_scale'\]"):
        make_controller("pd", model, dof2=3)
    with pytest.raises(GainError, match=r"ERISE\+b gain 'delta_gain_max' = 0.0; expected a finite positive scalar"):
        make_controller("erise+b", model, delta_gain_max=0.0)
    with pytest.raises(GainError, match=r"RISE gain 'lambda1' = True has type bool"):
        make_controller("rise", dof=4, lambda1=True)


def test_tuning_runs_for_every_law_of_the_registry(tmp_path):
    """Two trials of one training case each, in this process: trial 0 is the declared defaults, and its
    score equals the same case evaluated apart with those gains."""
    from t3kr_pin.experiments import load_scenario, plan_scenario
    from t3kr_pin.experiments.studies import training_cases, tune
    from t3kr_pin.experiments.studies.tuning import evaluate, table2_gains, trial_outcome

    sc = load_scenario("scenario1")
    planned = plan_scenario(sc)
    cases = training_cases(sc, 1, seed=0)
    for name in sorted(CONTROLLERS):
        r = tune(sc, name, trials=2, train=1, seed=0, out=tmp_path / name)
        assert r.trials == 2 and set(r.best) == set(table2_gains(name)) and r.best_score <= r.default_score
        alone, _ = trial_outcome(evaluate(cases, name, table2_gains(name), planned))
        assert r.default_score == pytest.approx(alone, rel=1e-12), name


def test_gains_are_scaled_to_a_robot_that_is_not_the_papers():
    """For the spatial Delta no Table 2 value applies: each law's gains come from its largest joint inertia at
    home (here recomputed with Pinocchio's closed-chain model, independent of the compiled one) and the
    bandwidth; given gains win; the T3KR keeps Table 2."""
    import warnings

    from t3kr_pin import ExactDynamics, load_robot
    from t3kr_pin.control import DEFAULT_BANDWIDTH, scaled_gains

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        delta, t3kr = load_robot("delta"), load_robot("t3kr")
    m = float(np.max(np.diag(ExactDynamics(delta.chain).mass_matrix(delta.home))))
    w = DEFAULT_BANDWIDTH
    assert scaled_gains("pd", delta) == pytest.approx({"kp": m * w * w, "kd": 2 * m * w, "feedback_scale": 1.0}, rel=1e-10)
    assert scaled_gains("ct", delta, bandwidth=50.0) == {"kp": 2500.0, "kd": 100.0}
    rise = make_controller("erise+", delta, lambda1=80.0)
    assert rise.gains()["lambda1"][0] == 80.0 and rise.gains()["delta"][0] == 0.0 and rise.scale == pytest.approx(2 * m * w)
    assert make_controller("erise+", t3kr).gains()["lambda1"][0] == 150.0  # Table 2 on the T3KR
    with pytest.raises(GainError, match=r"bandwidth = -1.0 rad/s; expected a finite number > 0"):
        scaled_gains("pd", delta, bandwidth=-1.0)


def test_every_law_with_scaled_gains_throws_with_the_spatial_delta():
    """The seven laws, gains scaled to the Delta, on its pick-and-throw cycle with the default noise: none fails;
    the laws with the exact model beat PD's Cartesian error 5x (measured 10-21x: PD's is the dynamics it ignores),
    and the paper's ordering ERISE+ < FFPD < RISE holds on this robot too (measured 0.099 < 0.21 < 1.06 mm)."""
    import warnings

    from t3kr_pin import PlantParams, load_robot
    from t3kr_pin.sim import Plant, simulate
    from t3kr_pin.trajectories import ThrowTask, plan_robot_cycle

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        delta = load_robot("delta")
    dyn = delta.dynamics()
    h = dyn.points(delta.home[None, :])[0][0]
    task = ThrowTask(picks=(tuple(h + [0.05, 0.0, -0.03]), tuple(h + [-0.05, 0.02, -0.03])),
                     releases=(tuple(h + [0.03, 0.03, 0.03]),) * 2, target=(0.6, 0.0, -0.8), masses=(0.05, 0.1), flight_time=0.3)
    ref = plan_robot_cycle(delta, task).sample()
    pp = PlantParams(coulomb_friction=0.0, viscous_friction=0.0)  # the T3KR's friction is not this robot's
    rmse = {}
    for name in CONTROLLERS:
        res = simulate(Plant.of(dyn, pp), ref, make_controller(name, delta))
        assert not res.failed and len(res.releases) == 2, (name, res.failure)
        rmse[name] = res.metrics().rmse_x_mm
    assert max(rmse["ffpd"], rmse["pd+"], rmse["ct"], rmse["erise+"]) < rmse["pd"] / 5, rmse
    assert rmse["erise+"] < rmse["ffpd"] < rmse["rise"], rmse
