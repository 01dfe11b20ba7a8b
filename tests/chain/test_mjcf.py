"""MJCF export: MuJoCo's model of the exported file equals Pinocchio's at closed configurations.

References are Pinocchio's tree quantities (crba, rnea, frame placements, loop Jacobian rows)
and its ``constraintDynamics`` for the closed-chain accelerations. The one deliberate change is
the ideal rods' axial inertia (5.4e-11 kg m² per forearm, 1e-9 of its largest principal inertia):
it enters M through the rod's angular-velocity Jacobian (entries <= 1 per joint here, 4 rods),
so |ΔM| <= 4 x 5.4e-11 ≈ 2e-10, and the bias through ε |ω|² (|ω| <= ~10 rad/s): <= 2e-8 N m.
"""

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from t3kr_pin import ClosedChain, ExportError, export_mjcf, load_closed_chain
from t3kr_pin.chain.dynamics import ExactDynamics
from t3kr_pin.cli import main

DATA = Path(__file__).parents[1] / "data"
ROOT = Path(__file__).parents[2]


def _mj(export):
    m = mujoco.MjModel.from_xml_string(export.xml)
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # efc_J as a dense (nefc, nv) block
    return m, mujoco.MjData(m)


def _closed_states(robot, n, seed):
    """``(Q, Qd, S)``: closed tree configurations, consistent tree velocities and projections."""
    rng = np.random.default_rng(seed)
    cc = ClosedChain(robot.chain)
    lo, hi = robot.kinematics.workspace_box()
    out = []
    for _ in range(n):
        q = robot.kinematics.inverse_kinematics(lo + (hi - lo) * rng.random(4))
        Q = cc.closure(q)
        S = cc.projection(Q)
        out.append((Q, S @ rng.uniform(-3.0, 3.0, 4), S))
    return out


@pytest.fixture(scope="module")
def exported(robot):
    return export_mjcf(robot.chain)


def test_export_folds_massless_links_and_names_what_it_changed(exported):
    assert exported.joints[:3] == ("mot_1", "elbow_1_a", "elbow_1_b")
    assert len(exported.joints) == 19 and exported.actuators == ("mot_1", "mot_2", "mot_3", "mot_4")
    assert ("elbow_1_cross", "forearm_1") in exported.folded and ("plate_a_px", "plate_a") in exported.folded
    assert [link for link, _ in exported.regularised] == ["forearm_1", "forearm_2", "forearm_3", "forearm_4"]
    m, _ = _mj(exported)
    assert (m.nq, m.nv, m.nu, m.neq) == (19, 19, 4, 5)
    # every joint is where Pinocchio has it; the motors carry the gear ratio and the rotor inertia
    for k, name in enumerate(exported.joints):
        assert m.jnt_qposadr[m.joint(name).id] == k
    np.testing.assert_allclose(m.actuator_gear[:, 0], 10.0)
    np.testing.assert_allclose(m.dof_armature[[exported.joints.index(n) for n in exported.actuators]], 10.0**2 * 0.000969)


def test_tree_mass_matrix_bias_sites_and_loop_jacobian_equal_pinocchio(robot, exported):
    m, d = _mj(exported)
    model = robot.chain.model
    data = model.createData()
    cc = ClosedChain(robot.chain)
    ti = exported.tree_index
    for Q, Qd, _ in _closed_states(robot, 6, seed=11):
        d.qpos[:], d.qvel[:] = Q[ti], Qd[ti]
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Mp = pin.crba(model, data, Q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        np.testing.assert_allclose(M, Mp[np.ix_(ti, ti)], rtol=0, atol=3e-10)
        bias = pin.rnea(model, data, Q, Qd, np.zeros(model.nv))
        np.testing.assert_allclose(d.qfrc_bias, bias[ti], rtol=0, atol=2e-8)
        pin.framesForwardKinematics(model, data, Q)
        for i in range(m.nsite):
            f = model.getFrameId(m.site(i).name)
            np.testing.assert_allclose(d.site_xpos[i], data.oMf[f].translation, rtol=0, atol=1e-12)
        eq_rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        J = d.efc_J.reshape(d.nefc, m.nv)[eq_rows]
        np.testing.assert_allclose(J, cc.constraint_jacobian(Q)[:, ti], rtol=0, atol=1e-12)
        # the loops are closed in MuJoCo's model too
        assert np.abs(d.efc_pos[: d.nefc][eq_rows]).max() < 1e-12


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_the_written_file_gets_the_mode_the_umask_gives(tmp_path, mask):
    import os
    import stat

    old = os.umask(mask)
    try:
        path = tmp_path / f"t3kr-{mask:o}.xml"
        export_mjcf(load_closed_chain(ROOT / "urdf" / "t3kr.urdf", ROOT / "urdf" / "t3kr.yaml"), path)
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_home_keyframe_closes_the_loops(tmp_path):
    # from the committed files, through the file MuJoCo reads
    path = tmp_path / "t3kr.xml"
    export_mjcf(load_closed_chain(ROOT / "urdf" / "t3kr.urdf", ROOT / "urdf" / "t3kr.yaml"), path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    for lp_site1, lp_site2 in [(f"forearm_{k}_end", f"plate_{'a' if k < 3 else 'b'}_att_{k}") for k in range(1, 5)]:
        gap = d.site_xpos[m.site(lp_site1).id] - d.site_xpos[m.site(lp_site2).id]
        assert np.abs(gap).max() < 1e-12


def test_actuated_accelerations_approach_the_exact_ones_as_the_impedance_approaches_one(robot):
    # MuJoCo's loops are soft: the regularisation R ∝ (1 - d)/d leaves a relative acceleration error
    # proportional to 1 - d. Measured: 4.8e-2, 4.8e-3, 4.8e-4 (median) at d = 0.99, 0.999, 0.9999 - the
    # floor at MuJoCo's cap 0.9999 (benchmarks/mujoco.py prints it).
    chain = robot.chain
    cc = ClosedChain(chain)
    rng = np.random.default_rng(5)
    states = [(Q, Qd, rng.uniform(-100.0, 100.0, 4)) for Q, Qd, _ in _closed_states(robot, 5, seed=3)]
    medians = []
    for d_imp in (0.99, 0.999, 0.9999):
        ex = export_mjcf(chain, impedance=d_imp)
        m, d = _mj(ex)
        act = [ex.joints.index(n) for n in chain.actuated]
        errs = []
        for Q, Qd, tau in states:
            exact = cc.constraint_dynamics(Q, Qd, tau)
            d.qpos[:], d.qvel[:], d.ctrl[:] = Q[ex.tree_index], Qd[ex.tree_index], tau / chain.gear_ratio
            mujoco.mj_forward(m, d)
            errs.append(np.linalg.norm(d.qacc[act] - exact) / np.linalg.norm(exact))
        medians.append(np.median(errs))
    ratios = np.array(medians[:-1]) / np.array(medians[1:])
    assert np.all((ratios > 7) & (ratios < 14)), medians  # error ∝ (1 - d): a factor 10 per decade
    assert 1e-4 < medians[-1] < 2e-3, medians  # the floor is there, and it is small


def test_a_generic_chain_with_a_weld_and_an_unfoldable_massless_link():
    chain = load_closed_chain(DATA / "fourbar.urdf", DATA / "fourbar.yaml")
    ex = export_mjcf(chain)
    assert ex.folded == ()
    assert [link for link, _ in ex.regularised] == ["tip"]  # massless, but the loop frame sits on it
    m, d = _mj(ex)
    assert m.eq_type[0] == mujoco.mjtEq.mjEQ_WELD
    cc = ClosedChain(chain)
    Q = cc.closure(chain.home)
    d.qpos[:] = Q[ex.tree_index]
    mujoco.mj_forward(m, d)
    J = d.efc_J.reshape(d.nefc, m.nv)
    K = cc.constraint_jacobian(Q)[:, ex.tree_index]
    np.testing.assert_allclose(J[:3], K[:3], rtol=0, atol=1e-12)
    # MuJoCo's weld error is a quaternion's vector part: half the rotation vector near closure
    np.testing.assert_allclose(J[3:], 0.5 * K[3:], rtol=0, atol=1e-12)
    assert np.abs(d.efc_pos[: d.nefc]).max() < 1e-12


def test_bad_arguments_and_paths_are_refused(robot, tmp_path):
    with pytest.raises(ExportError, match=r"integrator = 'rk5'; expected one of \['Euler', 'implicit', 'implicitfast', 'RK4'\]"):
        export_mjcf(robot.chain, integrator="rk5")
    with pytest.raises(ExportError, match=r"impedance = 1.0; expected a finite number in \(0, 0.9999\]"):
        export_mjcf(robot.chain, impedance=1.0)
    with pytest.raises(ExportError, match="timestep = nan"):
        export_mjcf(robot.chain, timestep=float("nan"))
    with pytest.raises(ExportError, match="is a directory"):
        export_mjcf(robot.chain, tmp_path)
    with pytest.raises(ExportError, match="does not exist"):
        export_mjcf(robot.chain, tmp_path / "no" / "x.xml")
    (tmp_path / "x.xml").write_text("keep me")
    with pytest.raises(ExportError, match=r"exists; pass overwrite=True \(CLI: --force\)"):
        export_mjcf(robot.chain, tmp_path / "x.xml")
    assert (tmp_path / "x.xml").read_text() == "keep me"
    assert list(tmp_path.iterdir()) == [tmp_path / "x.xml"]  # no temporary file left behind


def test_cli_exports_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "t3kr.xml"
    assert main(["export-mjcf", str(out)]) == 0
    assert "19 joints, 4 motors, 5 loops" in capsys.readouterr().out
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 4
    assert main(["export-mjcf", str(out)]) == 2
    assert "exists; pass overwrite=True (CLI: --force)" in capsys.readouterr().err
    assert main(["export-mjcf", str(out), "--force", "--integrator", "RK4"]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert main(["export-mjcf", str(out), "--urdf", str(DATA / "fourbar.urdf")]) == 2
    assert "--urdf and --yaml go together" in capsys.readouterr().err


def test_mujoco_rk4_closed_loop_follows_the_project_simulator(robot):
    # The same held joint PD with the project's velocity estimate, 0.1 s of scenario 1 (0 g objects):
    # MuJoCo RK4 on the exported model against the project's exact plant. Their difference is MuJoCo's
    # soft-loop error (5e-4 relative acceleration), measured 1.1e-8 rad here; bound 1e-6 rad.
    from t3kr_pin import PlantParams
    from t3kr_pin.control import PD
    from t3kr_pin.experiments import load_scenario, plan_scenario
    from t3kr_pin.params import T3KRParams
    from t3kr_pin.sim import Plant, simulate

    _, ref = plan_scenario(load_scenario("scenario1").replace(masses=(0.0, 0.0, 0.0)))
    ref = ref.head(0.1)
    kp, kd, T = 33000.0, 220.0, PlantParams().control_period
    res = simulate(Plant.of(T3KRParams(), PlantParams().nominal()), ref, PD(kp=kp, kd=kd, dof=4))
    chain = robot.chain
    ex = export_mjcf(chain, integrator="RK4")
    m, d = _mj(ex)
    act = [ex.joints.index(a) for a in chain.actuated]
    d.qpos[:] = ClosedChain(chain).closure(ref.q[0])[ex.tree_index]
    q_hist = np.zeros((2, 4))
    q_mj = np.zeros((len(ref), 4))
    for k in range(len(ref)):
        qm = d.qpos[act].copy()
        if k == 0:  # as t3kr_pin.sim.kernels.velocity_reset / velocity_update
            v = ref.qd[0]
            q_hist[0], q_hist[1] = qm, qm - T * v
        else:
            v = (3 * qm - 4 * q_hist[0] + q_hist[1]) / (2 * T)
            q_hist[1] = q_hist[0]
            q_hist[0] = qm
        q_mj[k] = qm
        tau = np.clip(kp * (ref.q[k] - qm) + kd * (ref.qd[k] - v), -289.0, 289.0)
        d.ctrl[:] = tau / chain.gear_ratio
        mujoco.mj_step(m, d)
    assert np.abs(res.q - ref.q).max() > 1e-4  # the PD really lags: the comparison is not trivial
    np.testing.assert_allclose(q_mj, res.q, rtol=0, atol=1e-6)


def test_the_urdf_visuals_are_mujoco_geoms_where_pinocchio_puts_them():
    import xml.etree.ElementTree as ET

    chain = load_closed_chain(ROOT / "urdf" / "t3kr.urdf", ROOT / "urdf" / "t3kr.yaml")
    ex = export_mjcf(chain)
    n_visuals = sum(len(link.findall("visual")) for link in ET.parse(ROOT / "urdf" / "t3kr.urdf").getroot().iter("link"))
    m = mujoco.MjModel.from_xml_string(ex.xml)
    assert ex.geoms == n_visuals == m.ngeom == 29 and ex.mesh_visuals == ()
    assert set(m.geom_contype) == {0} and set(m.geom_conaffinity) == {0}  # drawn, never colliding
    # at home, each geom sits where Pinocchio's own URDF geometry model puts the visual
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    visual = pin.buildGeomFromUrdfString(chain.model, chain.urdf_text, pin.GeometryType.VISUAL)
    data, gdata = chain.model.createData(), visual.createData()
    Q = ClosedChain(chain).closure(chain.home)
    pin.updateGeometryPlacements(chain.model, data, visual, gdata, Q)
    folded = {link for link, _ in ex.folded}
    compared = 0
    for k, g in enumerate(visual.geometryObjects):
        link = chain.model.frames[g.parentFrame].name
        if link in folded:  # drawn with the body it is folded into
            continue
        gid = m.geom(f"{link}_visual_{int(g.name.rsplit('_', 1)[-1])}").id
        np.testing.assert_allclose(d.geom_xpos[gid], gdata.oMg[k].translation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.geom_xmat[gid].reshape(3, 3), gdata.oMg[k].rotation, rtol=0, atol=1e-9)
        compared += 1
    assert compared >= 25


def test_ball_joints_export_and_match_the_exact_dynamics():
    """The spatial Delta's rod balls become MuJoCo ball joints (quaternions reordered w, x, y, z): the home
    keyframe closes the five loops, and MuJoCo's actuated accelerations at a closed state equal the exact
    ones to its soft-constraint floor (measured 4e-6 relative; 1e-4 allowed)."""
    root = Path(__file__).resolve().parents[2] / "examples" / "robots" / "delta"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = load_closed_chain(root / "robot.urdf", root / "robot.yaml")
    ex = export_mjcf(chain, timestep=4e-4, integrator="RK4")
    m = mujoco.MjModel.from_xml_string(ex.xml)
    d = mujoco.MjData(m)
    assert (m.nq, m.nv, m.neq) == (chain.model.nq, chain.model.nv, 5)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    assert np.abs(d.efc_pos).max() < 1e-12
    dyn = ExactDynamics(chain)
    q, qd, tau = np.array(chain.home) + 0.05, np.full(3, 0.3), np.full(3, 0.2)
    Q = dyn.chain.closure(q)
    d.qpos[:], d.qvel[:], d.ctrl[:] = Q[ex.tree_index], (dyn.chain.projection(Q) @ qd)[ex.velocity_index], tau
    mujoco.mj_forward(m, d)
    act = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, a)] for a in chain.actuated]
    exact = dyn.forward_dynamics(q, qd, tau)
    assert np.abs(d.qacc[act] - exact).max() <= 1e-4 * np.abs(exact).max()
