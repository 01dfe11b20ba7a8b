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
