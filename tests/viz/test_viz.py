"""meshcat scene and animation with a server the test owns, and a real-browser render of the HTML."""

import shutil
import subprocess

import numpy as np
import pytest

from t3kr_pin.experiments import load_scenario, plan_scenario, run
from t3kr_pin.viz import Scene, start_viewer, stop_viewer

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-gpu-sandbox", "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--disable-quic", "--window-size=900,700", "--virtual-time-budget=8000",
]


@pytest.fixture()
def viewer():
    v = start_viewer()
    yield v
    stop_viewer(v)
    assert v.window.server_proc.poll() is not None  # no leftover server process


@pytest.fixture(scope="module")
def run_record():
    sc = load_scenario("scenario1")
    planned = plan_scenario(sc)
    return sc, planned, run(sc, "erise+", planned=planned)


def test_displayed_configurations_are_closed(robot, viewer):
    scene = Scene(robot, viewer)
    q = robot.inverse_kinematics([0.1, -0.1, -0.75, 0.1])
    Q = scene.display(q)
    assert np.abs(robot.closed_chain.residual(Q)).max() < 1e-10
    # every visual of the URDF is in the scene: rear arms, both rods of each forearm, plates, TCP
    names = [g.name for g in scene.viz.visual_model.geometryObjects]
    assert sum(n.startswith("forearm_") and not n.startswith("forearm_1_end") for n in names) >= 8
    assert any(n.startswith("tcp") for n in names) and any(n.startswith("plate_a") for n in names)


def _render(html_path, png_path):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    assert exe, "headless Chromium is required (scripts/test installs Debian's chromium)"
    subprocess.run(
        [exe, *CHROMIUM_FLAGS, f"--user-data-dir={png_path.parent / 'profile'}", f"--screenshot={png_path}", f"file://{html_path}"],
        check=True, capture_output=True, timeout=180,
    )
    from PIL import Image

    return np.asarray(Image.open(png_path).convert("RGB")).astype(int)


def test_animation_exports_html_that_renders_in_a_real_browser(robot, viewer, run_record, tmp_path):
    sc, (plan, _), rec = run_record
    scene = Scene(robot, viewer)
    anim = scene.animate(rec.result, [e for e in plan.events if e.kind == "pick"], sc.target, fps=10)
    # every robot visual plus the three objects is animated
    assert len(anim.clips) == len(scene.viz.visual_model.geometryObjects) + 3
    html = scene.static_html()
    assert "<html" in html.lower() and len(html) > 1e5
    page = tmp_path / "anim.html"
    page.write_text(html)
    img = _render(page, tmp_path / "shot.png")
    # the rear arms are drawn orange (0.85, 0.45, 0.1): count their pixels against meshcat's blue-grey background
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 150) & (g > 60) & (g < 160) & (b < 90)
    # the camera is framed on the robot and the target: the rear arms alone cover 3050 pixels
    # (0.5 % of the frame) where meshcat's default view showed 934
    assert orange.sum() > 2000, f"only {orange.sum()} robot-coloured pixels: the scene did not render, or the camera is far"
    assert img.std() > 10  # not a blank page


def test_a_viewer_that_does_not_serve_prints_nothing(capfd):
    v = start_viewer()
    try:
        assert "You can open the visualizer" not in capfd.readouterr().out
    finally:
        stop_viewer(v)


def test_a_chain_throw_is_animated_with_rigid_rods_and_its_objects(viewer):
    """The spatial Delta's throw as an animation: one clip per skeleton rod and per object; each rod's transform
    carries the segment (0, 0, 0) -> (L, 0, 0) onto the skeleton's segment at that frame (recomputed from the
    joint values), rigidly; the object, still flying when the cycle ends, is on the parabola of its release."""
    import warnings

    from t3kr_pin import PlantParams, load_robot
    from t3kr_pin.control import make_controller
    from t3kr_pin.sim import Plant, simulate
    from t3kr_pin.trajectories import ThrowTask, fly, plan_robot_cycle
    from t3kr_pin.viz import ChainScene, _object_positions, _segment_transform

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        delta = load_robot("delta")
    dyn = delta.dynamics()
    h = dyn.points(delta.home[None, :])[0][0]
    task = ThrowTask(picks=(tuple(h + [0.05, 0.0, -0.03]),), releases=(tuple(h + [0.03, 0.03, 0.03]),), target=(0.6, 0.0, -0.8),
                     masses=(0.05,), flight_time=0.3)
    plan = plan_robot_cycle(delta, task)
    res = simulate(Plant.of(dyn, PlantParams(coulomb_friction=0.0, viscous_friction=0.0)), plan.sample(), make_controller("ct", delta))
    scene = ChainScene(dyn, viewer)
    picks = [e for e in plan.events if e.kind == "pick"]
    anim = scene.animate(res, picks, task.target, fps=10)
    segs = dyn.skeleton(res.q[len(res.t) // 2])
    assert len(anim.clips) == len(segs) + 1
    for a, b in segs:
        T = _segment_transform(a, b)
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(T @ [0, 0, 0, 1], [*a, 1], atol=1e-15)
        np.testing.assert_allclose(T @ [np.linalg.norm(b - a), 0, 0, 1], [*b, 1], atol=1e-12)
    rel = res.releases[0]
    drawn = fly(rel.X - [0.0, 0.0, 0.03], rel.Xd, task.target)  # the drawn ball hangs 3 cm below the tool
    end = _object_positions(res.t, res.X, res.releases, ([picks[0].time], [h]), np.asarray(task.target))[0][-1]
    tau = res.t[-1] - rel.time
    assert 0 < tau < drawn.time_of_flight  # this short cycle ends with the object in the air: on its parabola
    p0 = rel.X - [0.0, 0.0, 0.03]
    np.testing.assert_allclose(end, p0 + tau * rel.Xd + 0.5 * tau**2 * np.array([0.0, 0.0, -9.81]), atol=1e-12)
    assert "<html" in scene.static_html().lower()
