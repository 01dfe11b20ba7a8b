"""The paper's figures: nothing cut off, every curve visible, every drawn thing in the legend."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from t3kr_pin import plots
from t3kr_pin.experiments import load_scenario, plan_scenario, run
from t3kr_pin.trajectories import fly


@pytest.fixture(scope="module")
def records():
    sc = load_scenario("scenario1")
    planned = plan_scenario(sc)
    return sc, planned, [run(sc, c, planned=planned) for c in ("rise", "ffpd", "erise+")]


def _inside(fig, artist) -> bool:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    box = artist.get_window_extent(canvas.get_renderer())
    W, H = fig.get_size_inches() * fig.dpi
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= W + 0.5 and box.y1 <= H + 0.5


def test_torque_and_error_figures_keep_their_long_titles_and_distinct_curves(robot, records):
    sc, _, recs = records
    title = f"{sc.description}: motor torques (Fig. 4)"
    fig = plots.torques(recs, robot.params.motor_torque_limit, title)
    assert _inside(fig, fig._suptitle), "the title is cut"
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines() if not ln.get_label().startswith("_")}
    assert set(lines) == {"RISE", "FFPD", "ERISE+"}
    # FFPD's curve is not hidden under ERISE+'s: another dash pattern, and ERISE+ thinner on top
    assert lines["FFPD"].get_linestyle() != lines["ERISE+"].get_linestyle()
    assert lines["ERISE+"].get_linewidth() < lines["FFPD"].get_linewidth() < lines["RISE"].get_linewidth()
    # the legend is the figure's and covers no panel (it covered Fig. 6's Gamma_1 peak)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    assert not any(legend.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)
    # beside each joint, each controller's torque less ERISE+'s: the differences the left panels hide
    erise = next(r for r in recs if r.controller == "erise+").result
    for rec in (r for r in recs if r.controller != "erise+"):
        diff = next(ln for ln in fig.axes[1].get_lines() if ln.get_label() == lines[_label_of(rec)].get_label())
        expected = rec.result.tau[:, 0] / rec.result.gear_ratio - erise.tau[:, 0] / erise.gear_ratio
        np.testing.assert_allclose(diff.get_ydata(), expected, rtol=0, atol=1e-12)
    fig = plots.cartesian_errors(recs, f"{sc.description}: Cartesian tracking errors (Fig. 3)")
    assert _inside(fig, fig._suptitle)


def _label_of(rec) -> str:
    return {"rise": "RISE", "ffpd": "FFPD", "erise+": "ERISE+"}[rec.controller]


def test_trajectory_figure_marks_picks_releases_and_flights(robot, records):
    sc, (plan, ref), _ = records
    flights = [fly(r.point, r.velocity, sc.target) for r in plan.releases]
    # 0 g objects are carried too: the mask comes from the events, not from the payload
    carried = np.zeros(len(ref), dtype=bool)
    carried[100:200] = True
    fig = plots.trajectory_3d(ref.X, carried, flights, sc.target, robot.kinematics.workspace_box(),
                              picks=plan.spec.picks, releases=[r.point for r in plan.releases])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["carrying", "free", "ballistic flights", "picks $P_1..P_n$", "releases", "target $P_f$"]
    red = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "carrying")
    assert np.isfinite(red.get_data_3d()[0]).sum() == 100
