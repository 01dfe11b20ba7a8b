"""``tools/check_collection.py``, the collection check, run on robots of our own laid out as the
collection lays them out (``DIR/robot.urdf`` + ``DIR/robot.yaml``): its line must report a closure
and an agreement with ``constraintDynamics`` that meet the loader issue's bar (1e-10 and 1e-8), and a
robot that cannot be closed must come back refused with the loader's message, not a traceback."""

import importlib.util
import re
from pathlib import Path

import pytest

from ..robots import delta, five_bar

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "check_collection.py"


def _tool():
    spec = importlib.util.spec_from_file_location("check_collection", _TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _robot(tmp_path, name, urdf, yaml):
    d = tmp_path / name
    d.mkdir()
    (d / "robot.urdf").write_text(urdf)
    (d / "robot.yaml").write_text(yaml)
    return d


@pytest.mark.parametrize("name, files, idle", [("delta", delta(), 6), ("five_bar_ball", five_bar(spherical_elbow=True), 1)])
def test_a_robot_that_closes_is_reported_with_its_residuals(tmp_path, name, files, idle):
    line = _tool().check(_robot(tmp_path, name, *files))
    m = re.fullmatch(rf"{name}: nq \d+, nv \d+, 1?\d loops, \d motors; {idle} idle freedom\(s\): closure residual (\S+), "
                     r"relative difference from constraintDynamics (\S+)", line)
    assert m, line
    assert float(m.group(1)) <= 1e-10 and float(m.group(2)) <= 1e-8


def test_a_robot_that_cannot_close_is_refused_with_the_loaders_message(tmp_path):
    urdf, yaml = five_bar()
    # the motors 2 m apart: the rods' ends (at most 0.65 m from each motor) meet nowhere, motors free or not
    urdf = urdf.replace('xyz="-0.15 0 0"', 'xyz="-1.0 0 0"', 1).replace('xyz="0.15 0 0"', 'xyz="1.0 0 0"', 1)
    line = _tool().check(_robot(tmp_path, "apart", urdf, yaml))
    assert re.match(r"apart: refused: .*the loops cannot be closed .*best residual .*worst loop end_left = end_right", line), line


def test_simulate_runs_five_controllers_on_a_collection_style_robot(tmp_path):
    """``--simulate``: the five-bar laid out as the collection lays it out runs under the five controllers; the
    compiled dynamics' line reports a difference from ExactDynamics under 1e-9, and every controller a finite
    RMSE, the model-based ones (exact model, noise 20 µrad) below 1/10 of PD's."""
    lines = _tool().simulate_five(_robot(tmp_path, "five_bar", *five_bar()))
    m = re.search(r"within (\S+) of ExactDynamics", lines[0])
    assert m and float(m.group(1)) < 1e-9, lines
    rmse = {}
    for line in lines[1:]:
        name, value = re.fullmatch(r"\s+(\S+)\s+RMSE_q (\S+) deg", line).groups()
        rmse[name] = float(value)
    assert set(rmse) == {"pd", "pd+", "ct", "rise", "erise+"}
    assert max(rmse["pd+"], rmse["ct"], rmse["erise+"]) < rmse["pd"] / 10, rmse
