"""Test robots of our own, written in the example-parallel-robots convention (URDF text + YAML text).

``delta()`` is a spatial Delta: three motors at 120°, each elbow driving a parallelogram of two
rods with ball joints at both ends (``SPHERICAL`` overrides of URDF revolutes at the top, 3-D loops
at the bottom); the platform hangs from one rod's lower ball. Each rod spins idly about its axis.
"""

from __future__ import annotations

import numpy as np

#: Delta geometry [m]: base and platform radii, upper arm and rod lengths, parallelogram half-width.
DELTA = {"R": 0.20, "r": 0.05, "L": 0.30, "l": 0.60, "w": 0.04}


def _inertial(mass, com, diag):
    if mass == 0:
        return ""
    ixx, iyy, izz = diag
    return (f'<inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


def _revolute(name, parent, child, xyz, rpy, axis):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/><axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            '<limit lower="-10" upper="10" effort="100" velocity="100"/></joint>')


def _fixed(name, parent, child, xyz, rpy=(0, 0, 0)):
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/></joint>')


def delta(rod_axial_inertia: float = 1e-6, top_balls: str = "spherical") -> tuple[str, str]:
    """``(urdf_text, yaml_text)`` of the Delta; ``rod_axial_inertia`` [kg m²] of each rod about its axis.

    ``top_balls``: ``"spherical"`` writes each rod's upper ball as a URDF revolute with a ``SPHERICAL``
    override; ``"revolutes"`` writes it as the collection's newer URDFs do (``kangaroo_like``): three
    revolutes about x, y, z at one point with two massless links between them (``{rod}_top_rev0..2``),
    while the YAML still lists the ``SPHERICAL`` overrides of joints that then do not exist.
    """
    g = DELTA
    R, r, L, l, w = g["R"], g["r"], g["L"], g["l"], g["w"]
    m_arm, m_rod, m_plat = 0.3, 0.05, 0.2
    it = m_rod * l * l / 12
    parts = ['<?xml version="1.0"?>', '<robot name="delta">', '<link name="base"/>']
    loops, balls, motors = [], [], []
    for i in range(3):
        phi = 2 * np.pi * i / 3
        # motor frame: x radial, y tangential (the motor axis), z up
        parts.append(_revolute(f"motor_{i}", "base", f"arm_{i}", (R * np.cos(phi), R * np.sin(phi), 0), (0, 0, phi), (0, 1, 0)))
        parts.append(f'<link name="arm_{i}">{_inertial(m_arm, (L / 2, 0, 0), (1e-5, m_arm * L * L / 12, m_arm * L * L / 12))}</link>')
        motors.append(f"motor_{i}")
        for k, s in enumerate((1, -1)):
            rod = f"rod_{i}_{k}"
            # the rod's frame: x along the rod, pointing down at the ball's neutral (pitch +90 deg)
            if top_balls == "revolutes":
                links = [f"arm_{i}", f"{rod}_top_int1", f"{rod}_top_int2", rod]
                for n, axis in enumerate(((1, 0, 0), (0, 1, 0), (0, 0, 1))):
                    xyz, rpy = ((L, s * w, 0), (0, np.pi / 2, 0)) if n == 0 else ((0, 0, 0), (0, 0, 0))
                    parts.append(_revolute(f"{rod}_top_rev{n}", links[n], links[n + 1], xyz, rpy, axis))
                parts.append(f'<link name="{rod}_top_int1"/><link name="{rod}_top_int2"/>')
            else:
                parts.append(_revolute(f"{rod}_top", f"arm_{i}", rod, (L, s * w, 0), (0, np.pi / 2, 0), (1, 0, 0)))
            parts.append(f'<link name="{rod}">{_inertial(m_rod, (l / 2, 0, 0), (rod_axial_inertia, it, it))}</link>')
            parts.append(_fixed(f"{rod}_end_joint", rod, f"{rod}_end", (l, 0, 0)))
            parts.append(f'<link name="{rod}_end"/>')
            balls.append(f"{rod}_top")
    # the platform hangs from rod_0_0's lower ball; its frame undoes the arm's home angle and the rod's
    # pitch, so that the tree at home (balls neutral) has the platform level: the closure then finds
    # the Delta's working assembly (level platform, parallel rods) and not a twisted one
    home = 0.6
    parts.append(_revolute("platform_ball", "rod_0_0_end", "platform", (0, 0, 0), (0, -np.pi / 2 - home, 0), (1, 0, 0)))
    balls.append("platform_ball")
    # platform origin at its centre: rod_0_0's attachment is at r e_0 + w t_0 from it
    parts.append(f'<link name="platform_body">{_inertial(m_plat, (0, 0, 0), (1e-4, 1e-4, 2e-4))}</link>')
    parts.append('<link name="platform"/>')
    parts.append(_fixed("platform_centre", "platform", "platform_body", (-r, -w, 0)))
    for i in range(3):
        phi = 2 * np.pi * i / 3
        e, t = np.array([np.cos(phi), np.sin(phi), 0]), np.array([-np.sin(phi), np.cos(phi), 0])
        for k, s in enumerate((1, -1)):
            if (i, k) == (0, 0):
                continue
            p = r * e + s * w * t
            parts.append(_fixed(f"attach_{i}_{k}_joint", "platform_body", f"attach_{i}_{k}", tuple(p)))
            parts.append(f'<link name="attach_{i}_{k}"/>')
            loops.append((f"rod_{i}_{k}_end", f"attach_{i}_{k}"))
    parts.append("</robot>")
    yaml = (
        "closed_loop:\n" + "".join(f"  - [{a}, {b}]\n" for a, b in loops)
        + f"type: [{', '.join(['3d'] * len(loops))}]\n"
        + f"name_mot: [{', '.join(motors)}]\n"
        + f"joint_name: [{', '.join(balls)}]\n"
        + f"joint_type: [{', '.join(['SPHERICAL'] * len(balls))}]\n"
        + "home:\n" + "".join(f"  {m}: {home}\n" for m in motors)
    )
    return "\n".join(parts), yaml


def five_bar(spherical_elbow: bool = False) -> tuple[str, str]:
    """``(urdf_text, yaml_text)`` of a planar 5-bar: two motors 0.3 m apart on the x axis, proximal links
    of 0.25 m, distal rods of 0.4 m meeting at a 3-D loop. With ``spherical_elbow`` the right elbow is
    a ball joint (a ``SPHERICAL`` override), so the right rod also spins idly about its own axis."""
    parts = ['<?xml version="1.0"?>', '<robot name="five_bar">', '<link name="base"/>']
    for side, x, q0 in (("left", -0.15, 1.9), ("right", 0.15, 1.2)):
        parts.append(_revolute(f"motor_{side}", "base", f"prox_{side}", (x, 0, 0), (0, 0, q0), (0, 0, 1)))
        parts.append(f'<link name="prox_{side}">{_inertial(0.2, (0.125, 0, 0), (1e-5, 0.2 * 0.25**2 / 12, 0.2 * 0.25**2 / 12))}</link>')
        parts.append(_revolute(f"elbow_{side}", f"prox_{side}", f"dist_{side}", (0.25, 0, 0), (0, 0, 0), (0, 0, 1)))
        it = 0.1 * 0.4**2 / 12
        parts.append(f'<link name="dist_{side}">{_inertial(0.1, (0.2, 0, 0), (1e-6, it, it))}</link>')
        parts.append(_fixed(f"end_{side}_joint", f"dist_{side}", f"end_{side}", (0.4, 0, 0)))
        parts.append(f'<link name="end_{side}"/>')
    parts.append("</robot>")
    yaml = "closed_loop:\n  - [end_left, end_right]\ntype: [3d]\nname_mot: [motor_left, motor_right]\n"
    if spherical_elbow:
        yaml += "joint_name: [elbow_right]\njoint_type: [SPHERICAL]\n"
    return "\n".join(parts), yaml
