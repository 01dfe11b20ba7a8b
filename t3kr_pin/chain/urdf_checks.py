"""Checks of a URDF document before urdfdom or Pinocchio read it, and urdfdom's own output.

urdfdom, the parser inside Pinocchio, refuses a malformed file with one sentence ("The XML stream
does not contain a valid URDF model") and prints its reasons on the process's standard error,
where a Python caller can neither catch nor silence them; and it accepts some files it cannot
read whole (a visual with a non-finite origin is dropped). So every number urdfdom will read is
checked here first, each error naming the file, the element, the value and what was expected:

- :func:`decode` — the file's bytes as text: UTF-8, with or without a byte-order mark;
- :func:`check_structure` — unique names, every joint's parent and child a link, one tree;
- :func:`check_numbers` — every origin, axis, limit, dynamics, mimic, calibration, safety,
  geometry size and colour: the count urdfdom expects, finite, in range; the axis of a moving
  joint of non-zero length (a non-unit axis is normalised and reported);
- :func:`check_inertials` — masses and inertia tensors of rigid bodies;
- :func:`native_stderr` — urdfdom's lines captured instead of printed, for the caller to turn
  into the project's error or warning (:func:`urdfdom_reasons`).
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator

import numpy as np

from t3kr_pin.errors import ModelFileError

__all__ = [
    "decode",
    "check_structure",
    "check_numbers",
    "check_inertials",
    "native_stderr",
    "urdfdom_reasons",
    "JOINT_TYPES",
]

#: The joint types urdfdom knows.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Joint types whose ``<axis>`` urdfdom reads (a direction: non-zero).
_AXIS_TYPES = ("revolute", "continuous", "prismatic", "planar")
#: A number as urdfdom parses it (C locale, no digit separators, no "nan"/"inf").
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_SHAPES = "<box>, <cylinder>, <sphere>, <mesh>"
_BOMS = ((b"\xef\xbb\xbf", None), (b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
         (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16"))


def decode(data: bytes, what: str, name: str) -> str:
    """The text of a file's ``data``: UTF-8, a leading UTF-8 byte-order mark dropped.

    Args:
        data: The file's bytes.
        what, name: How the file is named in the error (``"URDF"``, ``"'robot.urdf'"``).

    Raises:
        ModelFileError: the bytes are not UTF-8 (the message says which encoding a byte-order mark
            announces, and where the first invalid byte is).
    """
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            if encoding is not None:
                raise ModelFileError(
                    f"{what} file {name} is {encoding} text (it starts with a {encoding} byte-order mark); "
                    "expected UTF-8: save it as UTF-8"
                )
            data = data[len(bom):]
            break
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ModelFileError(
            f"{what} file {name} is not UTF-8 text (byte {data[err.start]:#04x} at offset {err.start}); "
            "expected UTF-8: save it as UTF-8"
        ) from None


def check_structure(root: ET.Element, urdf_name: str) -> None:
    """Link and joint names unique, every joint's type known and its parent and child a link, each
    link the child of at most one joint, one root: what urdfdom checks too, but reports only as "not
    a valid URDF model" (its reason goes to stderr).

    Args:
        root: The parsed ``<robot>`` element.
        urdf_name: How the file is named in errors.

    Raises:
        ModelFileError: naming the element at fault.
    """
    where = f"URDF file '{urdf_name}'"
    if root.tag != "robot":
        raise ModelFileError(f"{where}: the document's root element is <{root.tag}>; expected <robot name=...>")
    if not root.get("name"):
        raise ModelFileError(f"{where}: <robot> has no name; expected <robot name=...>")

    def unique_names(tag: str) -> list:
        elements, seen = root.findall(tag), set()
        for el in elements:
            name = el.get("name")
            if not name:
                raise ModelFileError(f"{where}: a <{tag}> has no name; expected <{tag} name=...>")
            if name in seen:
                raise ModelFileError(f"{where}: {tag} '{name}' is defined twice; {tag} names must be unique")
            seen.add(name)
        return elements

    links = {el.get("name") for el in unique_names("link")}
    child_of: dict[str, str] = {}
    for joint in unique_names("joint"):
        name = joint.get("name")
        if joint.get("type") not in JOINT_TYPES:
            raise ModelFileError(
                f"{where}: joint '{name}' has type {joint.get('type')!r}; expected one of {list(JOINT_TYPES)}"
            )
        ends = {}
        for tag in ("parent", "child"):
            el = joint.find(tag)
            ends[tag] = None if el is None else el.get("link")
            if ends[tag] not in links:
                raise ModelFileError(
                    f"{where}: joint '{name}' has {tag} link {ends[tag]!r}, which is not a <link> of the file"
                )
        if ends["child"] in child_of:
            raise ModelFileError(
                f"{where}: link '{ends['child']}' is the child of both joint '{child_of[ends['child']]}' and joint "
                f"'{name}'; a URDF is a tree (write the second connection as a loop in the YAML)"
            )
        child_of[ends["child"]] = name
    roots = sorted(links - set(child_of))
    if len(roots) != 1:
        raise ModelFileError(f"{where}: {len(roots)} root links {roots}; a URDF tree has exactly one")


def _numbers(el: ET.Element, attr: str, count: int, unit: str, where: str, default: str | None = None) -> np.ndarray | None:
    """The ``count`` numbers of attribute ``attr`` of ``el`` (``None`` when absent and no default)."""
    text = el.get(attr, default)
    if text is None:
        return None
    pieces = [p for p in text.split(" ") if p]  # urdfdom splits on spaces only
    expected = f"{count} finite numbers separated by spaces" if count > 1 else "a finite number"
    if len(pieces) != count or not all(_NUMBER.match(p) for p in pieces):
        raise ModelFileError(f"{where} {attr} = {text!r}; expected {expected} [{unit}]")
    values = np.array([float(p) for p in pieces])
    if not np.all(np.isfinite(values)):  # 1e400: a number urdfdom would overflow
        raise ModelFileError(f"{where} {attr} = {text!r}; expected {expected} [{unit}] (this overflows a double)")
    return values


def _origin(parent: ET.Element, where: str) -> None:
    el = parent.find("origin")
    if el is not None:
        _numbers(el, "xyz", 3, "m", f"{where} <origin>")
        _numbers(el, "rpy", 3, "rad", f"{where} <origin>")


def _geometry(parent: ET.Element, where: str) -> None:
    geometry = parent.find("geometry")
    if geometry is None:
        raise ModelFileError(f"{where} has no <geometry>; expected one of {_SHAPES}")
    shapes = list(geometry)
    if len(shapes) != 1:
        raise ModelFileError(f"{where} <geometry> holds {len(shapes)} shapes; expected one of {_SHAPES}")
    shape = shapes[0]
    at = f"{where} <{shape.tag}>"
    if shape.tag == "box":
        size = _numbers(shape, "size", 3, "m", at)
        if size is None or np.any(size < 0):
            raise ModelFileError(f"{at} size = {shape.get('size')!r}; expected 3 finite lengths >= 0 [m]")
    elif shape.tag in ("cylinder", "sphere"):
        for attr in ("radius",) + (() if shape.tag == "sphere" else ("length",)):
            value = _numbers(shape, attr, 1, "m", at)
            if value is None or value[0] < 0:
                raise ModelFileError(f"{at} {attr} = {shape.get(attr)!r}; expected a finite length >= 0 [m]")
    elif shape.tag == "mesh":
        if not shape.get("filename"):
            raise ModelFileError(f"{at} has no filename; expected <mesh filename=...>")
        _numbers(shape, "scale", 3, "1", at)
    else:
        raise ModelFileError(
            f"{where} <geometry> holds <{shape.tag}>; expected one of {_SHAPES}"
            + (" (the urdfdom inside Pinocchio's wheel does not read <capsule>: it would drop the element)" if shape.tag == "capsule" else "")
        )


def _material(material: ET.Element, where: str) -> None:
    color = material.find("color")
    if color is not None:
        rgba = _numbers(color, "rgba", 4, "1", f"{where} <color>")
        if rgba is not None and (np.any(rgba < 0) or np.any(rgba > 1)):
            raise ModelFileError(f"{where} <color> rgba = {color.get('rgba')!r}; expected 4 numbers in [0, 1]")


def check_numbers(root: ET.Element, urdf_name: str) -> list[str]:
    """Every number urdfdom will read in the ``<robot>`` element ``root``: the count it expects,
    finite, in range; every moving joint's axis of non-zero length.

    A non-unit axis is normalised in place (urdfdom and Pinocchio would take its direction; writing
    the unit vector keeps an axis such as ``0 0 2`` a z-axis joint) and reported in the returned list.

    Args:
        root: The parsed ``<robot>`` element (modified where an axis is normalised).
        urdf_name: How the file is named in errors.

    Returns:
        One sentence per normalised axis (for the caller's warning).

    Raises:
        ModelFileError: naming the element (``joint 'mot1' <axis>``), the value and what was expected.
    """
    file = f"URDF file '{urdf_name}':"
    notes = []
    for joint in root.iter("joint"):
        if joint.get("type") not in JOINT_TYPES:
            continue  # a <joint> inside another element (a transmission's): not urdfdom's
        name, kind = joint.get("name"), joint.get("type")
        where = f"{file} joint '{name}'"
        _origin(joint, where)
        axis_el = joint.find("axis")
        if kind in _AXIS_TYPES and axis_el is not None:
            axis = _numbers(axis_el, "xyz", 3, "a direction", f"{where} <axis>", default="1 0 0")
            norm = float(np.linalg.norm(axis))
            if norm < 1e-9:
                raise ModelFileError(
                    f"{where} <axis> xyz = {axis_el.get('xyz')!r} has zero length; expected the direction of the "
                    f"{kind} joint's motion (3 numbers, not all 0)"
                )
            if abs(norm - 1.0) > 1e-9:
                unit = axis / norm
                axis_el.set("xyz", " ".join(repr(float(x)) for x in unit))
                notes.append(
                    f"joint '{name}' <axis> xyz = {' '.join(format(x, 'g') for x in axis)} has length {norm:.6g}; "
                    f"normalised to {' '.join(format(x, '.6g') for x in unit)}"
                )
        limit = joint.find("limit")
        if kind in ("revolute", "prismatic") and limit is None:
            raise ModelFileError(f"{where} is {kind} but has no <limit>; expected <limit effort=... velocity=... [lower=... upper=...]>")
        if limit is not None:
            unit = "m" if kind == "prismatic" else "rad"
            bounds = [_numbers(limit, a, 1, unit, f"{where} <limit>") for a in ("lower", "upper")]
            for attr, force_unit in (("effort", "N m or N"), ("velocity", f"{unit}/s")):
                value = _numbers(limit, attr, 1, force_unit, f"{where} <limit>")
                if value is None:
                    raise ModelFileError(f"{where} <limit> has no {attr}; expected {attr}=... [{force_unit}] (urdfdom requires it)")
                if value is not None and value[0] < 0:
                    raise ModelFileError(f"{where} <limit> {attr} = {limit.get(attr)!r}; expected a number >= 0 [{force_unit}]")
            lower, upper = (b[0] if b is not None else 0.0 for b in bounds)
            if kind in ("revolute", "prismatic") and lower > upper:
                raise ModelFileError(f"{where} <limit> lower = {lower:g} > upper = {upper:g} [{unit}]; expected lower <= upper")
        for tag, attrs in (("mimic", ("multiplier", "offset")),
                           ("calibration", ("rising", "falling")),
                           ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"))):
            el = joint.find(tag)
            if el is not None:
                for attr in attrs:
                    _numbers(el, attr, 1, "SI", f"{where} <{tag}>")
        for tag, attr in (("mimic", "joint"), ("safety_controller", "k_velocity")):
            el = joint.find(tag)
            if el is not None and el.get(attr) is None:
                raise ModelFileError(f"{where} <{tag}> has no {attr}; expected <{tag} {attr}=...> (urdfdom requires it)")
        dynamics = joint.find("dynamics")
        if dynamics is not None:
            for attr in ("damping", "friction"):
                value = _numbers(dynamics, attr, 1, "SI", f"{where} <dynamics>")
                if value is not None and value[0] < 0:
                    raise ModelFileError(f"{where} <dynamics> {attr} = {dynamics.get(attr)!r}; expected a number >= 0")
    for material in root.findall("material"):
        _material(material, f"{file} material '{material.get('name')}'")
    for link in root.iter("link"):
        where = f"{file} link '{link.get('name')}'"
        inertial = link.find("inertial")
        if inertial is not None:
            _origin(inertial, f"{where} <inertial>")
        for tag in ("visual", "collision"):
            for k, el in enumerate(link.findall(tag)):
                at = f"{where} <{tag}>" + (f" #{k + 1}" if len(link.findall(tag)) > 1 else "")
                _origin(el, at)
                _geometry(el, at)
                material = el.find("material")
                if material is not None:
                    _material(material, at + " <material>")
    return notes


def check_inertials(root: ET.Element, urdf_name: str) -> None:
    """Every ``<inertial>`` of the parsed ``<robot>`` element: a finite mass >= 0, a finite, symmetric
    positive semi-definite inertia whose principal moments satisfy the triangle inequality (a rigid
    body's do), a massless link having no inertia. Pinocchio's parser accepts ``mass="-3"`` silently.

    Args:
        root: The parsed ``<robot>`` element.
        urdf_name: How the file is named in errors.

    Raises:
        ModelFileError: naming the link, the value [kg, kg m²] and what was expected.
    """
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"URDF file '{urdf_name}': link '{name}'"
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise ModelFileError(f"{where}: <inertial> has no <mass>; expected <mass value=...> [kg]")
        mass = _numbers(mass_el, "value", 1, "kg", f"{where} <mass>")
        if mass is None or mass[0] < 0:
            raise ModelFileError(f"{where}: mass value = {mass_el.get('value')!r}; expected a finite mass >= 0 [kg]")
        mass = float(mass[0])
        el = inertial.find("inertia")
        if el is None:
            raise ModelFileError(f"{where}: <inertial> has no <inertia>; expected ixx ixy ixz iyy iyz izz [kg m^2]")
        missing = [k for k in _INERTIA_KEYS if el.get(k) is None]
        if missing:  # urdfdom would drop the whole <inertial> and load the link massless
            raise ModelFileError(f"{where}: <inertia> has no {', '.join(missing)}; expected all of {' '.join(_INERTIA_KEYS)} [kg m^2]")
        v = {k: float(_numbers(el, k, 1, "kg m^2", f"{where} <inertia>")[0]) for k in _INERTIA_KEYS}
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
        w = np.linalg.eigvalsh(inertia)
        tol = 1e-9 * max(1e-12, np.abs(w).max())
        if mass == 0 and np.abs(w).max() > 0:
            raise ModelFileError(f"{where}: mass 0 kg with inertia {v}; a massless link has no inertia")
        if w.min() < -tol:
            raise ModelFileError(
                f"{where}: inertia {v} is not positive semi-definite (principal moments {np.round(w, 9).tolist()} kg m^2)"
            )
        if w[0] + w[1] < w[2] - tol:
            raise ModelFileError(
                f"{where}: principal moments {np.round(w, 9).tolist()} kg m^2 violate the triangle inequality "
                "(I1 + I2 >= I3 for any rigid body)"
            )


@contextlib.contextmanager
def native_stderr() -> Iterator[list[str]]:
    """Capture what native code (urdfdom, through console_bridge) writes on file descriptor 2.

    Yields a list that holds the captured text once the block has ended. Where the process has no
    usable descriptor 2, nothing is captured and the list stays empty.
    """
    captured: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield captured
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            captured.append(tmp.read().decode("utf-8", errors="replace"))


def urdfdom_reasons(text: str) -> list[str]:
    """urdfdom's messages in captured ``text``, one per entry, without its source locations
    (``at line 105 in …/pose.cpp``) and the generic last line ("joint xml is not initialized correctly")."""
    reasons = []
    for line in text.splitlines():
        line = line.strip()
        if not line or re.match(r"at line \d+ in ", line):
            continue
        line = re.sub(r"^(Error|Warning|Info|Debug):\s*", "", line)
        if line and line not in ("joint xml is not initialized correctly", "link xml is not initialized correctly"):
            reasons.append(line)
    return reasons
