"""Every law exported as C on a loaded chain's compiled model (the project's spatial Delta).

Reference: the simulator's compiled loop on the Delta scenario, as for the T3KR (``test_c_export``): the
library, driven through ctypes with the run's measured angles and its reference, gives the run's commanded
torques to 1e-9 relative on every sample. The chain's model runs its closure from the last configuration in
both (the export starts it at the chain's home, where the cycle starts), so the two agree to the closure's
tolerance (1e-12) and the floating-point reassociation LLVM allows.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.run import build_controller, plan_scenario, run
from t3kr_pin.export import export_controller

from .test_c_export import LAWS, assert_replays, compiler  # noqa: F401  (the fixture)


@pytest.fixture(scope="module")
def delta():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Delta's idle spins
        sc = load_scenario("delta")
    planned = plan_scenario(sc)
    return sc, planned, {name: run(sc, name, planned=planned) for name in LAWS}


def _export(sc, name, out):
    robot = sc.load_robot()
    return export_controller(build_controller(sc, name), out, control_period=sc.plant.control_period,
                             gear_ratio=robot.limits.gear_ratio, joint_torque_limit=robot.limits.joint_torque,
                             velocity_filter_cutoff=sc.plant.velocity_filter_cutoff)


@pytest.mark.parametrize("name", LAWS)
def test_exported_chain_torques_equal_the_simulators(delta, compiler, tmp_path, name):  # noqa: F811
    sc, (_, ref), runs = delta
    res = runs[name].result
    assert not runs[name].failed
    assert_replays(_export(sc, name, tmp_path / name), compiler, res, ref, f"{name} on the Delta")
    assert np.abs(res.tau_cmd).max() > 0.5  # real torques [N m]
