"""MJCF export of a loaded closed chain, for MuJoCo users (MuJoCo itself is not needed to export).

The spanning tree becomes MuJoCo bodies and 1-dof joints (``hinge`` / ``slide``), each body
carrying Pinocchio's inertia of its joint (the URDF link with every link fixed to it merged in);
the loops become ``<equality>`` constraints between two sites at the loop frames (``connect``
for '3d', ``weld`` for '6d'); the actuated joints get ``motor`` actuators whose control is the
motor torque [N·m] (``gear`` = the gear ratio, ``ctrlrange`` = the motor torque limit) and the
rotor's reflected inertia ``N² J_rotor`` as ``armature``. The URDF's visual primitives (box,
cylinder, sphere) become geoms of their bodies, with their colours, so MuJoCo's viewer shows the
robot; they collide with nothing and add no mass (the bodies' inertias are the URDF's). Mesh
visuals are not exported (their files are the URDF's package's): :attr:`MjcfExport.mesh_visuals`
lists them. Contacts are disabled; a keyframe ``home`` holds the closed home configuration.

What MuJoCo requires that the URDF does not, and what the export does about it:

- **No massless moving bodies.** A link without mass between two joints (a universal joint's
  cross, the intermediate links of a chain of prismatic joints) is folded into its only child:
  MuJoCo bodies may carry several joints, applied in order, which reproduces the chain's
  kinematics exactly. A massless link that cannot be folded (several child joints, or a loop
  or payload frame on it) gets ``massless_mass`` [kg] and ``massless_inertia`` [kg·m²] instead,
  and is listed in :attr:`MjcfExport.regularised`.
- **Positive principal inertias.** An ideal rod (zero inertia about its axis) gets a tiny
  axial inertia, ``rod_inertia`` × its largest principal inertia; listed in ``regularised``.
- **Soft loops.** MuJoCo's equality constraints are spring-dampers with an impedance below 1,
  so the loops open slightly under load and the accelerations carry an error floor. The
  export uses the stiffest settings the step allows: ``solref`` time constant ``2 × timestep``
  (MuJoCo's own lower bound) with critical damping, and ``solimp`` at ``impedance`` (default
  0.9999, MuJoCo's cap) over the whole range.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.model import ClosedChainModel, frame_id
from t3kr_pin.errors import ExportError
from t3kr_pin.output import replace_atomically

__all__ = ["MjcfExport", "export_mjcf", "INTEGRATORS"]

#: MuJoCo integrators the export accepts.
INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")

_MASSLESS = 1e-12  # [kg] a body lighter than this is treated as massless


@dataclass(frozen=True)
class MjcfExport:
    """An exported model.

    Attributes:
        xml: The MJCF document.
        joints: MuJoCo's joint names in its body order (hinge and slide joints have one dof, ball joints three).
        tree_index: For each entry of MuJoCo's ``qpos``, the index of the same coordinate in Pinocchio's
            ``q`` (a ball joint's ``w, x, y, z`` come from Pinocchio's ``x, y, z, w``).
        velocity_index: For each entry of MuJoCo's ``qvel``, the index in Pinocchio's ``v`` (a ball
            joint's three rates are the local angular velocity in both).
        actuators: Names of the motor actuators, in the chain's actuated order.
        folded: ``(massless link, link it was folded into)`` pairs.
        regularised: ``(link, what was added)`` for every inertia MuJoCo required to change.
        home_qpos: The closed home configuration in MuJoCo's order [rad, m].
        timestep: [s]; solref: ``(time constant [s], damping ratio)``; solimp: the five values.
        geoms: Number of visual geoms written (one per primitive ``<visual>`` of the URDF).
        mesh_visuals: Links whose mesh visuals were not exported.
    """

    xml: str
    joints: tuple
    tree_index: np.ndarray
    actuators: tuple
    folded: tuple
    regularised: tuple
    home_qpos: np.ndarray
    timestep: float
    solref: tuple
    solimp: tuple
    geoms: int = 0
    mesh_visuals: tuple = ()
    velocity_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


def _num(v: float) -> str:
    """Shortest round-trip decimal of ``v``; round-off below 1e-15 (e.g. cos(pi/2)) written as 0."""
    if abs(v) < 1e-15:
        return "0"
    text = repr(float(v))
    return text[:-2] if text.endswith(".0") else text


def _vec(x) -> str:
    return " ".join(_num(v) for v in np.ravel(x))


def _quat(R: np.ndarray) -> str:
    x, y, z, w = pin.Quaternion(np.asarray(R)).coeffs()
    return _vec([w, x, y, z])


def _link_names(model: pin.Model) -> dict[int, str]:
    """Joint index -> name of the URDF link it moves (its BODY frame)."""
    out = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY and model.frames[f.parentFrame].type == pin.FrameType.JOINT:
            out.setdefault(f.parentJoint, f.name)
    return out


def _visuals(chain: ClosedChainModel) -> tuple[list, list]:
    """``([(link, parent joint, pose in the joint's frame, MJCF geom attributes)], [mesh link names])``
    of the URDF's ``<visual>`` elements (read from the checked URDF text, so no mesh file is needed)."""
    model = chain.model
    root = ET.fromstring(chain.urdf_text)
    colours = {m.get("name"): m.find("color").get("rgba") for m in root.findall("material") if m.find("color") is not None}
    out, meshes = [], []
    for link in root.findall("link"):
        name = link.get("name")
        if not model.existFrame(name, pin.FrameType.BODY):
            continue  # a link the overrides removed
        frame = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
        for k, vis in enumerate(link.findall("visual")):
            shape = vis.find("geometry")[0]
            if shape.tag == "mesh":
                meshes.append(name)
                continue
            origin = vis.find("origin")
            xyz = np.fromstring(origin.get("xyz", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            rpy = np.fromstring(origin.get("rpy", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            pose = frame.placement * pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
            if shape.tag == "box":
                attrs = {"type": "box", "size": _vec(0.5 * np.fromstring(shape.get("size"), sep=" "))}
            elif shape.tag == "cylinder":
                attrs = {"type": "cylinder", "size": _vec([float(shape.get("radius")), 0.5 * float(shape.get("length"))])}
            else:
                attrs = {"type": "sphere", "size": _vec(float(shape.get("radius")))}
            material = vis.find("material")
            rgba = None
            if material is not None:
                color = material.find("color")
                rgba = color.get("rgba") if color is not None else colours.get(material.get("name"))
            if rgba is not None:
                attrs["rgba"] = _vec(np.fromstring(rgba, sep=" "))
            attrs.update(name=f"{name}_visual_{k}", contype="0", conaffinity="0", group="1")
            out.append((name, frame.parentJoint, pose, attrs))
    return out, meshes


def _axes(model: pin.Model) -> dict[int, tuple[str, np.ndarray]]:
    """Joint index -> (MuJoCo joint type, unit axis in the joint frame); refuses other joint kinds."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    out = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.shortname() == "JointModelSpherical":
            out[j] = ("ball", None)
            continue
        if jm.nq != 1 or jm.nv != 1:
            raise ExportError(
                f"joint '{model.names[j]}' ({jm.shortname()}) has nq = {jm.nq}, nv = {jm.nv}; the MJCF export "
                "handles revolute and prismatic joints (MuJoCo hinge / slide) and spherical ones (ball)"
            )
        S = np.asarray(data.joints[j].S).reshape(6)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(ang) > 1e-12 and np.linalg.norm(lin) < 1e-12:
            out[j] = ("hinge", ang / np.linalg.norm(ang))
        elif np.linalg.norm(lin) > 1e-12 and np.linalg.norm(ang) < 1e-12:
            out[j] = ("slide", lin / np.linalg.norm(lin))
        else:
            raise ExportError(
                f"joint '{model.names[j]}' ({jm.shortname()}) is neither a pure rotation nor a pure translation; "
                "the MJCF export handles revolute and prismatic joints"
            )
    return out


def export_mjcf(
    chain: ClosedChainModel,
    path: str | Path | None = None,
    *,
    name: str | None = None,
    timestep: float = 4e-4,
    integrator: str = "implicitfast",
    impedance: float = 0.9999,
    solver_tolerance: float = 1e-10,
    rod_inertia: float = 1e-9,
    massless_mass: float = 1e-6,
    massless_inertia: float = 1e-9,
    overwrite: bool = False,
) -> MjcfExport:
    """Write ``chain`` as MJCF (see the module docstring for what changes and why).

    Args:
        chain: A model from :func:`t3kr_pin.load_closed_chain` (T3KR included: ``T3KR.load().chain``).
        path: File to write; ``None`` only returns the document. Written atomically (a
            temporary file renamed into place), so an interrupted export leaves no partial file.
        name: The ``<mujoco model=...>`` name (default: the robot's URDF name).
        timestep: MuJoCo's step [s] (default: the 0.4 ms control period).
        integrator: One of :data:`INTEGRATORS`.
        impedance: ``solimp`` impedance of the loop constraints, in (0, 0.9999].
        solver_tolerance: MuJoCo's constraint solver tolerance [-].
        rod_inertia: Axial inertia given to an ideal rod, relative to its largest principal inertia.
        massless_mass, massless_inertia: What a massless link that cannot be folded gets [kg, kg·m²].
        overwrite: Replace an existing ``path`` (default: refuse).

    Returns:
        The :class:`MjcfExport`.

    Raises:
        ExportError: a joint MuJoCo's hinge/slide cannot express, bad settings, or an unwritable
            or existing ``path``.
        LoopClosureError: the home pose of the chain does not close.
    """
    if integrator not in INTEGRATORS:
        raise ExportError(f"integrator = {integrator!r}; expected one of {list(INTEGRATORS)}")
    for label, value, ok in (
        ("timestep", timestep, lambda v: v > 0),
        ("impedance", impedance, lambda v: 0 < v <= 0.9999),
        ("solver_tolerance", solver_tolerance, lambda v: v > 0),
        ("rod_inertia", rod_inertia, lambda v: v > 0),
        ("massless_mass", massless_mass, lambda v: v > 0),
        ("massless_inertia", massless_inertia, lambda v: v > 0),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and ok(value)):
            expected = "in (0, 0.9999]" if label == "impedance" else "> 0"
            raise ExportError(f"{label} = {value!r}; expected a finite number {expected}")
    target = _check_target(path, overwrite)

    model = chain.model
    axes = _axes(model)
    links = _link_names(model)
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    needed = {lp.frame1_id for lp in chain.loops} | {lp.frame2_id for lp in chain.loops}
    if chain.payload_frame is not None:
        needed.add(frame_id(model, chain.payload_frame))
    # sites: the loop and payload frames, and every link fixed to a moving one (ends, attachments, TCP)
    sites: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for i, f in enumerate(model.frames):
        fixed_link = f.type == pin.FrameType.BODY and model.frames[f.parentFrame].type == pin.FrameType.FIXED_JOINT
        if i in needed or fixed_link:
            sites[f.parentJoint].append(i)

    def massless(j: int) -> bool:
        return model.inertias[j].mass < _MASSLESS

    def foldable(j: int) -> bool:
        return massless(j) and len(children[j]) == 1 and not any(i in needed for i in sites[j])

    folded, regularised = [], []
    mjx = ET.Element("mujoco", model=name or model.name or "robot")
    mjx.append(ET.Comment(_COMMENT))
    ET.SubElement(mjx, "compiler", angle="radian", autolimits="true", inertiafromgeom="false", balanceinertia="false")
    opt = ET.SubElement(
        mjx, "option", timestep=_vec(timestep), integrator=integrator, gravity=_vec(model.gravity.linear),
        tolerance=f"{solver_tolerance:.3g}",
    )
    ET.SubElement(opt, "flag", contact="disable")
    world = ET.SubElement(mjx, "worldbody")
    visuals, mesh_visuals = _visuals(chain)
    placed = {0: (world, pin.SE3.Identity())}  # joint -> (the MJCF body carrying it, its frame in that body at q = 0)
    for i in sites[0]:
        f = model.frames[i]
        ET.SubElement(world, "site", name=f.name, pos=_vec(f.placement.translation), quat=_quat(f.placement.rotation))
    order: list[int] = []

    def add_group(parent_el, first: int) -> None:
        group = [first]
        while foldable(group[-1]):
            group.append(children[group[-1]][0])
        host = group[-1]
        for j in group[:-1]:
            folded.append((links.get(j, model.names[j]), links.get(host, model.names[host])))
        offset = pin.SE3.Identity()
        for j in group:
            offset = offset * model.jointPlacements[j]
        body = ET.SubElement(
            parent_el, "body", name=links.get(host, model.names[host] + "_link"),
            pos=_vec(offset.translation), quat=_quat(offset.rotation),
        )
        tail = pin.SE3.Identity()  # host frame -> frame of joint group[k], built from the end
        tails = []
        for j in reversed(group):
            tails.append(tail)
            tail = model.jointPlacements[j] * tail
        tails.reverse()
        inertial = _inertial(model, host, links.get(host, model.names[host]), rod_inertia, massless_mass,
                             massless_inertia, regularised)
        ET.SubElement(body, "inertial", **inertial)
        for j, t in zip(group, tails):
            kind, axis = axes[j]
            frame = t.inverse()  # joint j's frame in host coordinates at q = 0
            placed[j] = (body, frame)
            attrs = {"name": model.names[j], "type": kind, "pos": _vec(frame.translation)}
            if axis is not None:
                attrs["axis"] = _vec(frame.rotation @ axis)
            elif not np.allclose(frame.rotation, np.eye(3), atol=1e-12):
                # a ball's qpos is its child body's rotation: the joint frame must be the body's
                raise ExportError(
                    f"joint '{model.names[j]}' (ball) is rotated in the body it moves after folding massless links; "
                    "the MJCF export needs a ball joint's frame aligned with its body"
                )
            iv = model.joints[j].idx_v
            if model.armature[iv] > 0:
                attrs["armature"] = _vec(model.armature[iv])
            if model.damping[iv] > 0:
                attrs["damping"] = _vec(model.damping[iv])
            ET.SubElement(body, "joint", **attrs)
            order.append(j)
        for i in sites[host]:
            f = model.frames[i]
            ET.SubElement(body, "site", name=f.name, pos=_vec(f.placement.translation), quat=_quat(f.placement.rotation))
        for c in children[host]:
            add_group(body, c)

    for c in children[0]:
        add_group(world, c)
    # each visual in the body that moves it (a folded massless link's, at its q = 0 place in that body)
    for _, joint, pose, attrs in visuals:
        body, frame = placed[joint]
        at = frame * pose
        body.insert(_after_inertial(body), ET.Element("geom", pos=_vec(at.translation), quat=_quat(at.rotation), **attrs))

    act = ET.SubElement(mjx, "actuator")
    for jname in chain.actuated:
        attrs = {"name": jname, "joint": jname, "gear": _vec(chain.gear_ratio)}
        if math.isfinite(chain.motor_torque_limit):
            attrs["ctrlrange"] = _vec([-chain.motor_torque_limit, chain.motor_torque_limit])
        ET.SubElement(act, "motor", **attrs)
    solref = (2.0 * timestep, 1.0)
    solimp = (impedance, impedance, 0.001, 0.5, 2.0)
    if chain.loops:
        eq = ET.SubElement(mjx, "equality")
        for lp in chain.loops:
            ET.SubElement(
                eq, "connect" if lp.kind == "3d" else "weld", name=f"{lp.frame1}={lp.frame2}",
                site1=lp.frame1, site2=lp.frame2, solref=_vec(solref), solimp=_vec(solimp),
            )
    Q = ClosedChain(chain).closure(chain.home)
    tree_index = np.array(
        [i for j in order for i in ((model.joints[j].idx_q + 3, *range(model.joints[j].idx_q, model.joints[j].idx_q + 3))
                                    if axes[j][0] == "ball" else (model.joints[j].idx_q,))],
        dtype=int,
    )
    velocity_index = np.array([i for j in order for i in range(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv)], dtype=int)
    home = Q[tree_index]
    keys = ET.SubElement(mjx, "keyframe")
    ET.SubElement(keys, "key", name="home", qpos=_vec(home))
    ET.indent(mjx)
    text = ET.tostring(mjx, encoding="unicode") + "\n"
    out = MjcfExport(
        xml=text,
        joints=tuple(model.names[j] for j in order),
        tree_index=tree_index,
        velocity_index=velocity_index,
        actuators=tuple(chain.actuated),
        folded=tuple(folded),
        regularised=tuple(regularised),
        home_qpos=home,
        timestep=float(timestep),
        solref=solref,
        solimp=solimp,
        geoms=len(visuals),
        mesh_visuals=tuple(dict.fromkeys(mesh_visuals)),
    )
    if target is not None:
        replace_atomically(target, lambda fh: fh.write(text))
    return out


_COMMENT = (
    " Exported by t3kr_pin.export_mjcf from a URDF + loop-closure YAML. MuJoCo needs what the URDF does not say:"
    " massless links are folded into their child (a body with several joints), ideal rods get a tiny axial"
    " inertia, and the loops are soft equality constraints (solref time constant 2 x timestep, solimp at the"
    " impedance cap), so they open by micrometres under load. Contacts are off; ctrl is the motor torque [N m]. "
)


def _inertial(model, j, link, rod_inertia, massless_mass, massless_inertia, regularised) -> dict:
    """``<inertial>`` attributes of joint ``j``'s body, made acceptable to MuJoCo."""
    Y = model.inertias[j]
    mass, com, I = float(Y.mass), np.asarray(Y.lever), np.asarray(Y.inertia)
    if mass < _MASSLESS:
        regularised.append((link, f"massless link that cannot be folded: mass {massless_mass:g} kg, inertia {massless_inertia:g} kg m^2"))
        mass, I = massless_mass, np.eye(3) * massless_inertia
    else:
        w, V = np.linalg.eigh(0.5 * (I + I.T))
        floor = rod_inertia * w.max()
        if w.min() < floor:
            regularised.append((link, f"principal inertia {w.min():.3g} -> {floor:.3g} kg m^2 (ideal rod)"))
            w = np.maximum(w, floor)
            I = (V * w) @ V.T
    return {
        "pos": _vec(com),
        "mass": _vec(mass),
        "fullinertia": _vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]),
    }


def _after_inertial(body: ET.Element) -> int:
    """Where a geom goes among ``body``'s children: after its inertial and joints, before its sites and bodies."""
    kinds = [el.tag for el in body]
    return max((k + 1 for k, tag in enumerate(kinds) if tag in ("inertial", "joint", "geom")), default=0)


def _check_target(path, overwrite: bool) -> Path | None:
    if path is None:
        return None
    target = Path(path)
    if target.is_dir():
        raise ExportError(f"MJCF path '{target}' is a directory; expected a file name such as '{target / 'robot.xml'}'")
    if not target.parent.is_dir():
        raise ExportError(f"MJCF path '{target}': directory '{target.parent}' does not exist")
    if target.exists() and not overwrite:
        raise ExportError(f"MJCF path '{target}' exists; pass overwrite=True (CLI: --force) to replace it")
    if not os.access(target.parent, os.W_OK):
        raise ExportError(f"MJCF path '{target}': directory '{target.parent}' is not writable")
    return target



