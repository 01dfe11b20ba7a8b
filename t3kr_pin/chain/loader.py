"""Generic loader: a spanning-tree URDF plus a loop-closure YAML → a closed-chain model.

The YAML follows the convention of Gepetto's example-parallel-robots (``robot.yaml``)::

    closed_loop:            # pairs of frame names that coincide
      - [forearm_1_end, plate_a_att_1]
    type: [3d]              # one per pair: 3d (point) or 6d (rigid)
    name_mot: [mot_1, ...]  # actuated joints, in the order of q

and, optionally, ``home`` (actuated angles [rad] by joint name, the pose where the loops
are first closed), ``motors`` (``gear_ratio``, ``rotor_inertia`` [kg·m²] motor side,
``torque_limit`` [N·m] motor side) and ``payload_frame`` (where a carried payload sits).

Nothing here is T3KR-specific: any robot written this way loads, and a URDF without a
YAML loads as a serial robot whose every 1-DoF joint is actuated.
"""

from __future__ import annotations

import dataclasses
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml as _yaml

from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.model import LOOP_TYPES as _LOOP_TYPES
from t3kr_pin.chain.model import ClosedChainModel, IdleFreedom, Loop, frame_id
from t3kr_pin.chain.urdf_checks import check_inertials, check_numbers, check_structure, decode, native_stderr, urdfdom_reasons
from t3kr_pin.errors import IdleFreedomWarning, LoopClosureError, ModelFileError, ModelFileWarning

__all__ = ["Loop", "ClosedChainModel", "load_closed_chain", "build_closed_chain"]

def _read(path: Path, what: str) -> str:
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ModelFileError(f"{what} file '{path}' does not exist") from None
    except OSError as err:
        raise ModelFileError(f"{what} file '{path}' cannot be read: {err}") from None
    return decode(data, what, f"'{path}'")


def load_closed_chain(
    urdf: str | Path, yaml: str | Path | None = None, floating_base: bool = False, move_home: bool = True
) -> ClosedChainModel:
    """Load ``urdf`` (spanning tree) and ``yaml`` (loops, actuation) from files.

    Args:
        urdf: Path of the URDF file.
        yaml: Path of the loop-closure YAML; ``None`` for a serial robot.
        floating_base: Root the tree on a free-flyer joint (``root_joint``: position [m] and unit
            quaternion, 7 coordinates, 6 velocities), as the collection's loader does for its legged
            robots. The base pose then comes first among the given coordinates of the closure and of
            the dynamics (``idx_q``, ``idx_v``, ``home``), before the motors.
        move_home: Where the loops cannot be closed at the home motor values (the YAML's ``home``,
            else 0), take as home the closed configuration nearest to them with every coordinate free
            (:meth:`~t3kr_pin.chain.closure.ClosedChain.nearest_closure`, as the collection's toolbox
            does), with a :class:`ModelFileWarning` giving the motor values it moved to and how far.
            ``False`` refuses such a chain instead (:class:`LoopClosureError`).

    Raises:
        ModelFileError: a file is missing or malformed, a loop names a frame that does
            not exist, ``name_mot`` names an unknown or multi-DoF joint, the mobility is
            smaller than the number of actuators, the actuators do not determine the
            passive joints at home, or a motion with the motors locked moves a centre of
            mass by more than a CAD offset (:data:`PASSIVE_MOMENTUM_RATIO`).
        LoopClosureError: the loops cannot be closed at the home pose and, with ``move_home``,
            nowhere near it either (the message gives the best residual and the worst loop).

    Warns:
        IdleFreedomWarning: the mobility exceeds the number of actuators; the warning names the
            joints of each idle freedom and what it does (see :class:`~t3kr_pin.chain.model.IdleFreedom`).
        ModelFileWarning: ``joint_name`` lists joints the URDF does not have (ignored, as the
            collection's loader ignores them); the home was moved (``move_home``); an axis was
            normalised.
    """
    urdf_text = _read(Path(urdf), "URDF")
    yaml_text = None if yaml is None else _read(Path(yaml), "loop-closure YAML")
    return build_closed_chain(
        urdf_text, yaml_text, urdf_name=str(urdf), yaml_name=str(yaml), floating_base=floating_base, move_home=move_home
    )


def build_closed_chain(
    urdf_text: str, yaml_text: str | None = None, urdf_name: str = "<urdf>", yaml_name: str = "<yaml>",
    floating_base: bool = False, move_home: bool = True,
) -> ClosedChainModel:
    """Same as :func:`load_closed_chain` from the files' contents.

    Args:
        urdf_text: The URDF document.
        yaml_text: The loop-closure YAML document, or ``None`` for a serial robot.
        urdf_name, yaml_name: How to name the two in error messages (e.g. their paths).
        floating_base, move_home: See :func:`load_closed_chain`.
    """
    urdf_text = urdf_text.removeprefix("\ufeff")  # a byte-order mark decoded as text
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise ModelFileError(f"URDF file '{urdf_name}' could not be parsed: not well-formed XML: {err}") from None
    check_structure(root, urdf_name)
    normalised = check_numbers(root, urdf_name)
    check_inertials(root, urdf_name)
    if normalised:
        urdf_text = ET.tostring(root, encoding="unicode")
        warnings.warn(f"URDF file '{urdf_name}': " + "; ".join(normalised), ModelFileWarning, stacklevel=_caller_stacklevel())
    model = _parse_urdf(urdf_text, urdf_name, floating_base)

    if yaml_text is None:
        names = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
        spec: dict = {"closed_loop": [], "type": [], "name_mot": names}
        yaml_name = "<none: serial robot>"
    else:
        try:
            spec = _yaml.safe_load(yaml_text.removeprefix("\ufeff"))
        except _yaml.YAMLError as err:
            raise ModelFileError(f"loop-closure YAML '{yaml_name}' is malformed: {err}") from None
        if not isinstance(spec, dict):
            raise ModelFileError(
                f"loop-closure YAML '{yaml_name}' must be a mapping with keys 'closed_loop', 'type', 'name_mot'"
            )
    where = f"'{yaml_name}'"
    if "joint_name" in spec or "joint_type" in spec:
        model = _apply_joint_overrides(model, spec.get("joint_name"), spec.get("joint_type"), where)
    for key in ("closed_loop", "type", "name_mot"):
        if key not in spec:
            raise ModelFileError(f"loop-closure YAML {where} has no key '{key}' (required: closed_loop, type, name_mot)")
    unknown = sorted(set(spec) - _YAML_KEYS)
    if unknown:
        raise ModelFileError(f"loop-closure YAML {where} has unknown key(s) {unknown}; known: {sorted(_YAML_KEYS)}")
    pairs, kinds, motors = spec["closed_loop"] or [], spec["type"] or [], spec["name_mot"] or []
    if not isinstance(pairs, list) or not all(isinstance(p, (list, tuple)) and len(p) == 2 for p in pairs):
        raise ModelFileError(f"{where}: 'closed_loop' must be a list of [frame1, frame2] pairs, got {pairs!r}")
    if not isinstance(kinds, list) or len(kinds) != len(pairs):
        raise ModelFileError(
            f"{where}: 'type' must list one entry per closed_loop pair ({len(pairs)}), got {kinds!r}"
        )
    if not isinstance(motors, list) or not motors:
        raise ModelFileError(f"{where}: 'name_mot' must be a non-empty list of joint names, got {motors!r}")

    frames = [model.frames[i].name for i in range(model.nframes)]
    loops = []
    for k, ((f1, f2), kind) in enumerate(zip(pairs, kinds)):
        kind_l = str(kind).lower()
        if kind_l not in _LOOP_TYPES:
            raise ModelFileError(
                f"{where}: closed_loop[{k}] has type {kind!r}; expected one of {sorted(_LOOP_TYPES)}"
            )
        for f in (f1, f2):
            if not model.existFrame(str(f)):
                raise ModelFileError(
                    f"{where}: closed_loop[{k}] names frame '{f}', which URDF '{urdf_name}' does not have"
                    f" (it has {len(frames)} frames, e.g. {frames[1:6]})"
                )
        if str(f1) == str(f2):
            raise ModelFileError(f"{where}: closed_loop[{k}] joins frame '{f1}' to itself; expected two different frames")
        id1, id2 = (frame_id(model, str(f), f"{where}: closed_loop[{k}]") for f in (f1, f2))
        body1, body2 = model.frames[id1].parentJoint, model.frames[id2].parentJoint
        if body1 == body2:
            raise ModelFileError(
                f"{where}: closed_loop[{k}] joins frames '{f1}' and '{f2}', which are fixed to the same body (the one "
                f"moved by joint '{model.names[body1]}'): such a loop holds always or never and closes nothing; "
                "expected frames on two different bodies"
            )
        loops.append(Loop(str(f1), str(f2), kind_l, id1, id2))

    repeated = sorted({str(n) for n in motors if [str(m) for m in motors].count(str(n)) > 1})
    if repeated:
        raise ModelFileError(f"{where}: name_mot lists joint(s) {repeated} more than once; expected each actuated joint once")
    idx_q, idx_v = [], []
    for name in motors:
        if not model.existJointName(str(name)):
            joints = [model.names[j] for j in range(1, model.njoints)]
            raise ModelFileError(
                f"{where}: name_mot names joint '{name}', which URDF '{urdf_name}' does not have; joints: {joints}"
            )
        j = model.getJointId(str(name))
        if model.joints[j].nv != 1 or model.joints[j].nq != 1:
            raise ModelFileError(f"{where}: actuated joint '{name}' must have one degree of freedom (revolute or prismatic)")
        idx_q.append(model.joints[j].idx_q)
        idx_v.append(model.joints[j].idx_v)

    home_spec = spec.get("home") or {}
    if not isinstance(home_spec, dict):
        raise ModelFileError(f"{where}: 'home' must map actuated joint names to angles [rad], got {home_spec!r}")
    unknown = sorted(set(home_spec) - set(motors))
    if unknown:
        raise ModelFileError(f"{where}: 'home' names {unknown}, which are not in name_mot {motors}")
    try:
        home = np.array([float(home_spec.get(n, 0.0)) for n in motors])
    except (TypeError, ValueError):
        raise ModelFileError(f"{where}: 'home' values must be numbers [rad], got {home_spec!r}") from None
    if not np.all(np.isfinite(home)):
        raise ModelFileError(f"{where}: 'home' values must be finite numbers [rad], got {home_spec!r}")

    drive = spec.get("motors") or {}
    if not isinstance(drive, dict):
        raise ModelFileError(f"{where}: 'motors' must be a mapping, got {drive!r}")
    allowed = {"gear_ratio", "rotor_inertia", "torque_limit"}
    if set(drive) - allowed:
        raise ModelFileError(f"{where}: 'motors' has unknown keys {sorted(set(drive) - allowed)}; allowed: {sorted(allowed)}")
    try:
        gear = float(drive.get("gear_ratio", 1.0))
        rotor = float(drive.get("rotor_inertia", 0.0))
        tlim = float(drive.get("torque_limit", float("inf")))
    except (TypeError, ValueError):
        raise ModelFileError(f"{where}: 'motors' values must be numbers, got {drive!r}") from None
    if not (gear > 0 and rotor >= 0 and tlim > 0):
        raise ModelFileError(f"{where}: 'motors' needs gear_ratio > 0, rotor_inertia >= 0, torque_limit > 0; got {drive!r}")
    payload_frame = spec.get("payload_frame")
    if payload_frame is not None and not model.existFrame(str(payload_frame)):
        raise ModelFileError(f"{where}: payload_frame '{payload_frame}' is not a frame of URDF '{urdf_name}'")
    if payload_frame is not None:
        frame_id(model, str(payload_frame), f"{where}: payload_frame")

    armature = np.array(model.armature)
    armature[idx_v] += gear**2 * rotor
    model.armature = armature
    if floating_base:  # the base pose is given, like the motors: first among the given coordinates
        root = model.joints[model.getJointId("root_joint")]
        idx_q = list(range(root.idx_q, root.idx_q + 7)) + idx_q
        idx_v = list(range(root.idx_v, root.idx_v + 6)) + idx_v
        home = np.concatenate([pin.neutral(model)[root.idx_q : root.idx_q + 7], home])

    cmodels = pin.StdVec_RigidConstraintModel()
    for lp in loops:
        fr1, fr2 = model.frames[lp.frame1_id], model.frames[lp.frame2_id]
        ctype = pin.ContactType.CONTACT_3D if lp.kind == "3d" else pin.ContactType.CONTACT_6D
        cm = pin.RigidConstraintModel(
            ctype, model, fr1.parentJoint, fr1.placement, fr2.parentJoint, fr2.placement, pin.ReferenceFrame.LOCAL
        )
        cm.name = f"{lp.frame1}={lp.frame2}"
        cmodels.append(cm)

    chain = ClosedChainModel(
        model=model,
        loops=loops,
        constraint_models=cmodels,
        actuated=[str(n) for n in motors],
        idx_q=np.array(idx_q, dtype=int),
        idx_v=np.array(idx_v, dtype=int),
        home=home,
        gear_ratio=gear,
        rotor_inertia=rotor,
        motor_torque_limit=tlim,
        payload_frame=None if payload_frame is None else str(payload_frame),
        source=f"URDF '{urdf_name}' + YAML '{yaml_name}'",
        urdf_text=urdf_text,
        floating_base=bool(floating_base),
    )
    return _check_mobility(chain, move_home)


def _parse_urdf(urdf_text: str, urdf_name: str, floating_base: bool) -> pin.Model:
    """Pinocchio's model of the (checked) document, with urdfdom's output captured: its errors become
    one :class:`ModelFileError` line (a part it could not read would be dropped from the model), its
    warnings a :class:`ModelFileWarning`; nothing reaches the terminal."""
    failure = None
    with native_stderr() as captured:
        try:
            model = pin.buildModelFromXML(urdf_text, pin.JointModelFreeFlyer()) if floating_base else pin.buildModelFromXML(urdf_text)
        except (RuntimeError, ValueError) as err:
            failure = str(err).strip()
    text = "".join(captured)
    errors = urdfdom_reasons("\n".join(line for line in text.splitlines() if not line.lstrip().startswith("Warning:")))
    if failure is not None or errors:
        reasons = "; ".join(errors) or failure
        raise ModelFileError(f"URDF file '{urdf_name}' could not be read by urdfdom: {reasons}")
    if text.strip():
        warnings.warn(f"URDF file '{urdf_name}': urdfdom says: " + "; ".join(urdfdom_reasons(text)), ModelFileWarning,
                      stacklevel=_caller_stacklevel())
    return model


#: Keys of the loop-closure YAML this loader reads (the collection's closed_loop, type, name_mot,
#: joint_name, joint_type, plus this project's home, motors and payload_frame).
_YAML_KEYS = {"closed_loop", "type", "name_mot", "joint_name", "joint_type", "home", "motors", "payload_frame"}
#: The collection's universal-joint overrides: a joint becomes two revolutes at its placement,
#: named with these suffixes (its frames and inertia go to the second).
_AXIS_JOINTS = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}
_UJOINTS = {f"UJOINT_{a}{b}": (_AXIS_JOINTS[a], _AXIS_JOINTS[b], f"_{a}", f"_{b}") for a in "XYZ" for b in "XYZ" if a != b}


#: Per-velocity-coordinate values of a Pinocchio 4 model that a joint keeps through the overrides (the lower and
#: upper bounds in pairs: buildReducedModel refuses a lower bound above its upper one).
_PER_DOF_LIMITS = tuple(a for a in ("damping", "lowerEffortLimit", "upperEffortLimit", "lowerVelocityLimit",
                                    "upperVelocityLimit", "lowerDryFrictionLimit", "upperDryFrictionLimit")
                        if hasattr(pin.Model, a))


def _apply_joint_overrides(model: pin.Model, names, types, where: str) -> pin.Model:
    """The tree with the YAML's ``joint_name`` / ``joint_type`` overrides applied, as the collection's loader does.

    ``UJOINT_AB`` (A ≠ B in X, Y, Z: all six orders) turns a joint into two revolutes at its
    placement, about axis A then axis B of its frame, named with the suffixes ``_A`` and ``_B``; ``FIXED`` locks a joint at zero (removed from the tree); ``SPHERICAL``
    makes it a ball joint at its origin (Pinocchio's ``JointModelSpherical``: a unit quaternion,
    nq = 4, nv = 3), keeping its body and frames.
    """
    if not isinstance(names, list) or not isinstance(types, list):
        raise ModelFileError(f"{where}: joint_name and joint_type must both be lists, got {names!r} and {types!r}")
    if len(names) != len(types):
        raise ModelFileError(
            f"{where}: joint_name lists {len(names)} joint(s) but joint_type {len(types)} type(s); expected one type "
            f"per joint (joint_name {names!r}, joint_type {types!r})"
        )
    overrides, missing = {}, []
    for name, kind in zip(names, types):
        kind = str(kind)
        if kind not in _UJOINTS and kind not in ("FIXED", "SPHERICAL"):
            raise ModelFileError(f"{where}: joint_type {kind!r} for '{name}'; expected one of {sorted(_UJOINTS) + ['FIXED', 'SPHERICAL']}")
        if not model.existJointName(str(name)):
            missing.append(str(name))
            continue
        if model.joints[model.getJointId(str(name))].nv != 1:
            raise ModelFileError(f"{where}: joint '{name}' has {model.joints[model.getJointId(str(name))].nv} dofs; overrides apply to 1-dof joints")
        overrides[str(name)] = kind
    if missing:
        # the collection's loader walks the URDF's joints and looks each up in joint_name, so an
        # entry naming no joint is ignored there (its kangaroo_like lists ball joints that its URDF
        # writes as three revolutes); here it is ignored too, but said
        warnings.warn(
            f"{where}: joint_name lists {len(missing)} joint(s) the URDF does not have, ignored as the "
            f"collection's loader ignores them: {missing}",
            ModelFileWarning,
            stacklevel=_caller_stacklevel(),
        )
    new = pin.Model()
    new.name, new.gravity = model.name, model.gravity
    host = {0: 0}  # old joint id -> the new joint carrying its body
    frame_of = {}  # old JOINT frame name -> new frame id of its host joint
    fixed = []
    for j in range(1, model.njoints):
        name, parent, placement = model.names[j], host[model.parents[j]], model.jointPlacements[j]
        kind = overrides.get(name)
        if kind in _UJOINTS:
            first_t, second_t, s1, s2 = _UJOINTS[kind]
            first = new.addJoint(parent, first_t(), placement, name + s1)
            new.addJointFrame(first)
            jid = new.addJoint(first, second_t(), pin.SE3.Identity(), name + s2)
        elif kind == "SPHERICAL":  # a ball joint at the joint's origin (unit quaternion, 3 velocities)
            jid = new.addJoint(parent, pin.JointModelSpherical(), placement, name)
        else:
            jid = new.addJoint(parent, model.joints[j], placement, name)
            if kind == "FIXED":
                fixed.append(jid)
            else:
                iv_old, iv_new = model.joints[j].idx_v, new.joints[jid].idx_v
                # the joint keeps what its URDF says of it: damping, friction, effort and speed limits
                for attr in _PER_DOF_LIMITS:
                    values = np.array(getattr(new, attr))
                    values[iv_new] = getattr(model, attr)[iv_old]
                    setattr(new, attr, values)
        frame_of[name] = new.addJointFrame(jid)
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
        host[j] = jid
    for i in range(1, model.nframes):
        f = model.frames[i]
        if f.type == pin.FrameType.JOINT:
            continue
        parent_name = model.frames[f.parentFrame].name
        parent_frame = frame_of.get(parent_name) if model.frames[f.parentFrame].type == pin.FrameType.JOINT else None
        if parent_frame is None:
            parent_frame = new.getFrameId(parent_name) if new.existFrame(parent_name) else 0
        new.addFrame(pin.Frame(f.name, host[f.parentJoint], parent_frame, f.placement, f.type), False)
    if fixed:
        new = pin.buildReducedModel(new, fixed, pin.neutral(new))
    return new


def _joint_names_moving(model, v, tol=1e-6):
    """Names of the joints with a share of velocity ``v`` above ``tol`` (largest first)."""
    share = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        a = float(np.abs(v[jm.idx_v : jm.idx_v + jm.nv]).max()) if jm.nv else 0.0
        if a > tol:
            share.append((a, model.names[j]))
    return tuple(name for _, name in sorted(share, reverse=True))


def _caller_stacklevel() -> int:
    """The ``stacklevel`` that points a warning issued by the caller of this function at the first
    frame outside this package (the user's call of the loader), whichever entry point was used."""
    import sys

    frame, level = sys._getframe(2), 2
    package = str(Path(__file__).parents[1])  # t3kr_pin (control/ and trajectories/ call no loader)
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


def _centre_of_mass_motion(model, data, Q, v, tol=1e-6) -> tuple[str | None, float, float]:
    """``(joint, speed, momentum)`` of the motion along the unit tree velocity ``v``: the joint whose
    body's centre of mass moves fastest (``None`` when none moves by more than ``tol``), that speed
    [m/s per unit rate] and ``Σ mᵢ ‖v_com,i‖`` over the bodies [kg·m/s per unit rate].

    ``tol`` [m/s per unit rate]: a centre of mass within 1 µm of the motion's axis does not move
    (CAD inertias put the centre of a rod a few nanometres off its axis).
    """
    pin.forwardKinematics(model, data, Q, v)
    best, name, momentum = 0.0, None, 0.0
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass <= 0:
            continue
        vel = data.v[j]  # body frame
        speed = float(np.linalg.norm(vel.linear + np.cross(vel.angular, inertia.lever)))
        momentum += inertia.mass * speed
        if speed > best:
            best, name = speed, model.names[j]
    return (name if best > tol else None), best, momentum


PASSIVE_MOMENTUM_RATIO = 1e-3
"""Largest accepted size of a passive freedom (an idle motion that moves a centre of mass), as the
ratio of its mass-weighted centre-of-mass speed ``Σ m ‖v_com‖`` to the largest of the motors' own
motions (each at unit rate, the loops closed). Below it the freedom is a CAD offset (a rod whose
centre sits a millimetre off its ball-to-ball axis: 4e-6 on ``talos_like``) and is accepted
with a warning; above it (a four-bar link 20 mm off its axis: 7e-3; the T3KR without its ψ-link
loop: 0.8) it is a missing loop or motor, and the loader refuses it."""


def _local_basis(rows: np.ndarray) -> np.ndarray:
    """A basis of the span of ``rows`` (k, n) in reduced row-echelon form, rows scaled to unit norm,
    returned as columns (n, k): each vector has its own pivot coordinate, so idle motions that are
    independent (one rod's spin each) come out one per vector instead of mixed by the SVD."""
    A = np.array(rows, dtype=float)
    k, n = A.shape
    r = 0
    for c in range(n):
        if r == k:
            break
        p = r + int(np.argmax(np.abs(A[r:, c])))
        if abs(A[p, c]) < 1e-9:
            continue
        A[[r, p]] = A[[p, r]]
        A[r] /= A[r, c]
        for i in range(k):
            if i != r:
                A[i] -= A[i, c] * A[r]
        r += 1
    A[np.abs(A) < 1e-12] = 0.0
    return (A / np.linalg.norm(A, axis=1, keepdims=True)).T


def _check_mobility(chain: ClosedChainModel, move_home: bool = True) -> ClosedChainModel:
    """Close the loops at home (moving the home if needed and allowed), then check the mobility and
    find the idle freedoms (:func:`_check_freedoms`). A moved home is said once, after the checks pass;
    a moved home where the checks fail is refused as a home that cannot be closed."""
    chain, Q, moved = _closed_home(chain, move_home)
    try:
        chain = _check_freedoms(chain, Q)
    except ModelFileError as err:
        if moved is None:
            raise
        why = str(err).removeprefix(f"{chain.source}: ")
        raise LoopClosureError(
            f"{moved[0].rstrip('.')}. With every coordinate free they close, the motors at {np.array2string(chain.home, precision=4)}, "
            f"but there {why}"
        ) from None
    if moved is not None:
        warnings.warn(f"{chain.source}: {moved[1]}, which is taken as the home (move_home=False refuses instead)",
                      ModelFileWarning, stacklevel=_caller_stacklevel())
    return chain


def _closed_home(chain: ClosedChainModel, move_home: bool) -> tuple[ClosedChainModel, np.ndarray, tuple[str, str] | None]:
    """``(chain, Q, moved)``: the chain with its closed home tree configuration ``Q``; ``moved`` is
    ``None``, or (the closure's error at the given home, what the home was moved to) when the loops
    could not be closed there and ``move_home`` let the home move to the nearest closed configuration."""
    cc = ClosedChain(chain)
    # seeded restarts: a chain that closes at home is not refused for a local minimum of the residual
    try:
        Q = cc.closure(chain.home, restarts=8, seed=0)
        return dataclasses.replace(chain, home_tree=Q), Q, None
    except LoopClosureError as err:
        if not move_home:
            raise
        try:
            Q = cc.nearest_closure(restarts=8, seed=0)
        except LoopClosureError as nowhere:
            why = str(nowhere).split("with every coordinate free: ", 1)[-1]
            raise LoopClosureError(f"{err} Nor with every coordinate free: {why}") from None
        home = Q[chain.idx_q]
        moved = home - chain.home
        start = pin.neutral(chain.model)
        start[chain.idx_q] = chain.home
        note = (
            f"the loops cannot be closed at the home motor values {np.array2string(chain.home, precision=4)}; the "
            f"nearest closed configuration (every coordinate free) has them at {np.array2string(home, precision=4)} "
            f"(moved by {np.array2string(moved, precision=4)}, at most {np.abs(moved).max():.3g}; the whole tree by "
            f"{np.linalg.norm(pin.difference(chain.model, start, Q)):.3g} in rad and m)"
        )
        return dataclasses.replace(chain, home=home, home_tree=Q), Q, (str(err), note)


def _check_freedoms(chain: ClosedChainModel, Q: np.ndarray) -> ClosedChainModel:
    """At the closed home ``Q``: compare the mobility with the number of actuators, find idle freedoms.

    Returns the chain with its :attr:`~ClosedChainModel.idle` freedoms (motions with the motors
    locked), after an :class:`IdleFreedomWarning` naming them and saying what each does: turns
    nothing with inertia, spins a body with inertia about an axis through its centre of mass, or
    moves a centre of mass by a CAD offset (a passive freedom that gravity drives, reported with its
    size). A passive freedom larger than :data:`PASSIVE_MOMENTUM_RATIO` is refused.
    """
    cc = ClosedChain(chain)
    K = cc.constraint_jacobian(Q)
    scale = max(1.0, np.abs(K).max()) if K.size else 1.0
    rank = np.linalg.matrix_rank(K, tol=1e-9 * scale) if K.size else 0
    mobility = chain.model.nv - rank
    idx_p = np.setdiff1d(np.arange(chain.model.nv), chain.idx_v)
    Kp = K[:, idx_p] if K.size else np.zeros((0, len(idx_p)))
    rank_p = np.linalg.matrix_rank(Kp, tol=1e-9 * scale) if Kp.size else 0
    given = f"{len(chain.actuated)} actuated joints" + (" (+ 6 floating-base velocities)" if chain.floating_base else "")
    if mobility < len(chain.idx_v) or rank_p < rank:
        if mobility < len(chain.idx_v):
            raise ModelFileError(
                f"{chain.source}: the mechanism has mobility {mobility} (tree nv = {chain.model.nv}, "
                f"independent loop constraints = {rank}) but name_mot lists {given}"
            )
        raise ModelFileError(
            f"{chain.source}: the actuated joints {chain.actuated} do not determine the passive joints at home "
            "(actuation singularity); choose other name_mot or another home"
        )
    n_free = len(idx_p) - rank_p  # passive motions with the motors locked
    if n_free == 0:
        return chain
    _, _, vt = np.linalg.svd(Kp) if Kp.size else (None, None, np.eye(len(idx_p)))
    null = _local_basis(vt[rank_p:])  # (n_passive, n_free): each motion involving as few joints as it can
    data = chain.model.createData()
    Mt = np.array(pin.crba(chain.model, data, Q))
    Mt = np.triu(Mt) + np.triu(Mt, 1).T
    gravity = np.array(pin.computeGeneralizedGravity(chain.model, data, Q))
    Kp_pinv = np.linalg.pinv(Kp, rcond=1e-10) if Kp.size else np.zeros((len(idx_p), 0))
    motor_momentum = 0.0
    for k in range(len(chain.idx_v)):
        v = np.zeros(chain.model.nv)
        v[chain.idx_v[k]] = 1.0
        if K.size:
            v[idx_p] = -(Kp_pinv @ K[:, chain.idx_v[k]])
        motor_momentum = max(motor_momentum, _centre_of_mass_motion(chain.model, data, Q, v)[2])
    idle = []
    for k in range(n_free):
        v = np.zeros(chain.model.nv)
        v[idx_p] = null[:, k]
        joints = _joint_names_moving(chain.model, v)
        body, speed, momentum = _centre_of_mass_motion(chain.model, data, Q, v)
        ratio = momentum / max(motor_momentum, 1e-300)
        if body is not None and ratio > PASSIVE_MOMENTUM_RATIO:
            raise ModelFileError(
                f"{chain.source}: the mechanism has mobility {mobility} (tree nv = {chain.model.nv}, independent loop "
                f"constraints = {rank}) but name_mot lists {given}: with the motors locked, joints {list(joints)} "
                f"can still move, and with them the centre of mass of the body after joint '{body}' "
                f"({speed * 1e3:.3g} mm per unit rate; mass-weighted, {ratio:.2g} of the motors' motions, above "
                f"the {PASSIVE_MOMENTUM_RATIO:g} accepted as a CAD offset): a missing loop or motor?"
            )
        idle.append(IdleFreedom(joints, v, float(v @ Mt @ v), speed if body else 0.0, body, float(v @ gravity) if body else 0.0))
    scale_m = max(1.0, float(np.abs(Mt).max()))
    lines = []
    for f in idle:
        if f.moves_mass:
            effect = (
                f"it moves the centre of mass of the body after joint '{f.moved_body}' by {f.com_speed * 1e3:.3g} mm "
                f"per unit rate, with {abs(f.gravity):.3g} N m of gravity on it at home: a passive freedom that "
                "gravity and inertia drive, so the actuated model holds while it has no momentum"
            )
        elif f.inertia <= 1e-12 * scale_m:
            effect = "nothing with inertia turns: the actuated dynamics are exact"
        else:
            effect = (
                f"it carries {f.inertia:.3g} kg m^2: the model gives it no momentum, and a spinning one would "
                "change the dynamics"
            )
        lines.append(f"joints {list(f.joints)} ({effect})")
    n_mass = sum(f.moves_mass for f in idle)
    what = "motions with the motors locked" + ("" if n_mass else " that move no centre of mass")
    warnings.warn(
        f"{chain.source}: the mechanism has mobility {mobility} (tree nv = {chain.model.nv}, independent loop "
        f"constraints = {rank}) and name_mot lists {given}: {len(idle)} idle freedom(s), {what}: "
        + "; ".join(lines) + ". The passive velocities are taken with no idle momentum.",
        IdleFreedomWarning,
        stacklevel=_caller_stacklevel(),
    )
    return dataclasses.replace(chain, idle=tuple(idle))
