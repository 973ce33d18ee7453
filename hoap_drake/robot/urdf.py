"""Writes `models/hoap3*.urdf` from the manual's numbers.

The model is authored here from `../shared/reference/hoap3.md` (manual tables 6.1-2, 6.4-1,
6.5-1, fig. 6.6-2 and the Fujitsu mass-property sheet) and written as URDF with Drake's
extensions (in-plant PD gains, hydroelastic properties): ``hoap3.urdf`` (hydroelastic box per
sole) and ``hoap3_point_feet.urdf`` (a sphere per sole corner). `hoap-drake model` rewrites the
files; a test checks the committed files equal what this module writes.

Geometry, masses, feet and colours: docs/chapter2.md#urdf-model; the visual meshes: docs/meshes.md
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

from hoap_drake.robot.joints import JOINTS, JointSpec

#: The links whose visual geometry is HOAP-3's real shape, `models/meshes/LINK.obj` in the
#: link's frame (written by scripts/convert_hoap3_meshes.py from the hoap3_description package;
#: docs/meshes.md). The other links keep primitive visuals (the arms' wrist and finger links,
#: beyond the package's hand), except HEAD_LINK2, whose head is HEAD_LINK3's mesh.
MESH_LINKS = ("WAIST_LINK", "BODY_LINK", "HEAD_LINK1", "HEAD_LINK3",
              *(f"{s}ARM_LINK{k}" for s in "RL" for k in range(1, 5)),
              *(f"{s}LEG_LINK{k}" for s in "RL" for k in range(1, 7)))
_COVERED_BY_MESHES = ("HEAD_LINK2",)

SOLE_LENGTH = 0.108
SOLE_WIDTH = 0.073
SOLE_HEEL = 0.040  # heel behind the ankle axis
SOLE_TOE = 0.068  # toe ahead of the ankle axis
SOLE_OUTBOARD = 0.0415
SOLE_INBOARD = 0.0315
ANKLE_TO_SOLE = 0.040
HIP_OFFSET = (-0.035, 0.039, -0.055)
THIGH = 0.105
SHANK = 0.105
SHOULDER_OFFSET = (-0.035, 0.111, 0.125)
UPPER_ARM = 0.111
FOREARM = 0.171
HEAD_YAW_OFFSET = (-0.035, 0.0, 0.228)
HEAD_PITCH_FORWARD = 0.015

#: Hydroelastic modulus of the compliant sole box, Pa. The 10 mm box's pressure field rises
#: from 0 at its surface to this value 5 mm inside; under half the robot's weight per foot the
#: sole sinks about 0.05 mm.
SOLE_HYDROELASTIC_MODULUS = 1.0e6
SOLE_THICKNESS = 0.010
#: Hunt-Crossley dissipation of the soles, s/m.
SOLE_DISSIPATION = 5.0
#: Coulomb friction of the soles (static, dynamic); the floor carries its own.
SOLE_FRICTION = (1.0, 1.0)
#: Point-contact stiffness of each corner sphere, N/m (about 0.1 mm under a quarter of a foot's load).
CORNER_STIFFNESS = 1.0e5
CORNER_RADIUS = 0.002

_RED = (0.80, 0.20, 0.20, 1.0)
_BLUE = (0.20, 0.35, 0.85, 1.0)
_GREY = (0.65, 0.65, 0.68, 1.0)
_DARK = (0.25, 0.25, 0.28, 1.0)
_YELLOW = (0.95, 0.80, 0.10, 1.0)
#: The meshes' colours: the trunk and head light grey, the right limbs tinted red, the left blue.
_MESH_RGBA = {"C": (0.86, 0.86, 0.88, 1.0), "R": (0.90, 0.62, 0.62, 1.0),
              "L": (0.62, 0.70, 0.92, 1.0)}


@dataclasses.dataclass
class _Visual:
    shape: str  # "box" | "cylinder" | "sphere" | "mesh"
    size: tuple  # box: (x, y, z); cylinder: (radius, length); sphere: (radius,); mesh: (url,)
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = _GREY


@dataclasses.dataclass
class _Link:
    name: str
    mass: float
    com: tuple
    inertia: tuple | None  # (ixx, iyy, izz); None: solid box of `box_for_inertia`
    visuals: list
    box_for_inertia: tuple = (0.03, 0.03, 0.03)
    collisions: str = ""  # raw URDF collision elements


@dataclasses.dataclass
class _Joint:
    spec: JointSpec | None  # None: fixed
    name: str
    parent: str
    child: str
    xyz: tuple


def _box_inertia(mass: float, size: tuple) -> tuple:
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _fmt(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _side_colour(side: str) -> tuple:
    return _RED if side == "R" else _BLUE


def _sole_y_centre(side: str) -> float:
    """Sole centre in y relative to the ankle: the outboard edge is wider."""
    sign = -1.0 if side == "R" else 1.0
    return sign * (SOLE_OUTBOARD - SOLE_INBOARD) / 2


def _contact_patch(name: str, x_range: tuple, y_range: tuple, z_bottom: float,
                   contact: str) -> str:
    """Collision geometry of a flat contact patch whose bottom face is the rectangle
    x_range x y_range at height z_bottom of the link frame: a compliant hydroelastic box
    (``hydroelastic``) or a sphere just inside each corner (``points``)."""
    mu_s, mu_d = SOLE_FRICTION
    if contact == "hydroelastic":
        centre = ((x_range[0] + x_range[1]) / 2, (y_range[0] + y_range[1]) / 2,
                  z_bottom + SOLE_THICKNESS / 2)
        size = (x_range[1] - x_range[0], y_range[1] - y_range[0], SOLE_THICKNESS)
        return (
            f'    <collision name="{name}_collision">\n'
            f'      <origin xyz="{_fmt(centre)}" rpy="0 0 0"/>\n'
            f'      <geometry><box size="{_fmt(size)}"/></geometry>\n'
            "      <drake:proximity_properties>\n"
            "        <drake:compliant_hydroelastic/>\n"
            f'        <drake:hydroelastic_modulus value="{SOLE_HYDROELASTIC_MODULUS:.6g}"/>\n'
            f'        <drake:hunt_crossley_dissipation value="{SOLE_DISSIPATION:.6g}"/>\n'
            f'        <drake:mu_static value="{mu_s}"/>\n'
            f'        <drake:mu_dynamic value="{mu_d}"/>\n'
            "      </drake:proximity_properties>\n"
            "    </collision>\n"
        )
    if contact == "points":
        out = []
        for i, x in enumerate(x_range[::-1]):
            for j, y in enumerate(y_range):
                # The sphere's lowest point lies on the patch plane, just inside its outline.
                inward_x = -CORNER_RADIUS if i == 0 else CORNER_RADIUS
                inward_y = CORNER_RADIUS if j == 0 else -CORNER_RADIUS
                c = (x + inward_x, y + inward_y, z_bottom + CORNER_RADIUS)
                out.append(
                    f'    <collision name="{name}_corner{2 * i + j}">\n'
                    f'      <origin xyz="{_fmt(c)}" rpy="0 0 0"/>\n'
                    f'      <geometry><sphere radius="{CORNER_RADIUS}"/></geometry>\n'
                    "      <drake:proximity_properties>\n"
                    f'        <drake:point_contact_stiffness value="{CORNER_STIFFNESS:.6g}"/>\n'
                    f'        <drake:hunt_crossley_dissipation value="{SOLE_DISSIPATION:.6g}"/>\n'
                    f'        <drake:mu_static value="{mu_s}"/>\n'
                    f'        <drake:mu_dynamic value="{mu_d}"/>\n'
                    "      </drake:proximity_properties>\n"
                    "    </collision>\n"
                )
        return "".join(out)
    raise ValueError(f"unknown contact model {contact!r}")


def _foot_collisions(side: str, contact: str) -> str:
    """The sole: 108 x 73 mm, heel 40 mm behind and toe 68 mm ahead of the ankle."""
    outboard = -SOLE_OUTBOARD if side == "R" else SOLE_OUTBOARD
    inboard = SOLE_INBOARD if side == "R" else -SOLE_INBOARD
    return _contact_patch(f"{side}LEG_SOLE", (-SOLE_HEEL, SOLE_TOE),
                          tuple(sorted((outboard, inboard))), -ANKLE_TO_SOLE, contact)


#: The pelvis' seat patch (its bottom face), for sitting on a chair: the pelvis visual box's
#: underside, 70 x 100 mm, 60 mm below the waist axis (5 mm below the hip axes).
SEAT_PATCH_X = (-0.070, 0.0)
SEAT_PATCH_Y = (-0.050, 0.050)
SEAT_PATCH_Z = -0.060


def _leg_links(side: str, contact: str) -> tuple[list, list]:
    c = _side_colour(side)
    s = 1.0 if side == "L" else -1.0
    hip = (HIP_OFFSET[0], s * HIP_OFFSET[1], HIP_OFFSET[2])
    links = [
        _Link(f"{side}LEG_LINK1", 0.0587, (0, 0, 0.01), None,
              [_Visual("cylinder", (0.018, 0.02), (0, 0, 0.012), rgba=_DARK)], (0.03, 0.03, 0.02)),
        _Link(f"{side}LEG_LINK2", 0.210, (0, 0, 0), None,
              [_Visual("box", (0.05, 0.04, 0.04), rgba=c)], (0.05, 0.04, 0.04)),
        _Link(f"{side}LEG_LINK3", 0.519, (0, 0, -0.070), (333e-6, 715e-6, 669e-6),
              [_Visual("box", (0.05, 0.045, THIGH), (0, 0, -THIGH / 2), rgba=c)]),
        _Link(f"{side}LEG_LINK4", 0.328, (0, 0, -0.051), (214e-6, 335e-6, 273e-6),
              [_Visual("box", (0.045, 0.04, SHANK), (0, 0, -SHANK / 2), rgba=c)]),
        _Link(f"{side}LEG_LINK5", 0.195, (0, 0, 0), None,
              [_Visual("box", (0.045, 0.04, 0.035), rgba=_DARK)], (0.045, 0.04, 0.035)),
        _Link(f"{side}LEG_LINK6", 0.154, (0.008, 0, -0.029), (219e-6, 178e-6, 82e-6),
              [_Visual("box", (0.045, 0.045, 0.03), (0.005, 0, -0.02), rgba=c),
               _Visual("box", (SOLE_LENGTH * 0.7, SOLE_WIDTH, 0.006),
                       ((SOLE_TOE - SOLE_HEEL) / 2 - SOLE_LENGTH * 0.15, _sole_y_centre(side),
                        -ANKLE_TO_SOLE + 0.003), rgba=c),
               _Visual("box", (SOLE_LENGTH * 0.3, SOLE_WIDTH, 0.006),
                       (SOLE_TOE - SOLE_LENGTH * 0.15, _sole_y_centre(side),
                        -ANKLE_TO_SOLE + 0.003), rgba=_YELLOW)],
              collisions=_foot_collisions(side, contact)),
        _Link(f"{side}LEG_SOLE", 0.0, (0, 0, 0), (0, 0, 0), []),
    ]
    xyz = [hip, (0, 0, 0), (0, 0, 0), (0, 0, -THIGH), (0, 0, -SHANK), (0, 0, 0)]
    parents = ["WAIST_LINK"] + [f"{side}LEG_LINK{k}" for k in range(1, 6)]
    joints = [
        _Joint(_spec(f"{side}LEG_JOINT{k + 1}"), f"{side}LEG_JOINT{k + 1}", parents[k],
               f"{side}LEG_LINK{k + 1}", xyz[k])
        for k in range(6)
    ]
    joints.append(_Joint(None, f"{side}LEG_SOLE_WELD", f"{side}LEG_LINK6", f"{side}LEG_SOLE",
                         (0, 0, -ANKLE_TO_SOLE)))
    return links, joints


def _arm_links(side: str) -> tuple[list, list]:
    c = _side_colour(side)
    s = 1.0 if side == "L" else -1.0
    shoulder = (SHOULDER_OFFSET[0], s * SHOULDER_OFFSET[1], SHOULDER_OFFSET[2])
    along_x = (0.0, math.pi / 2, 0.0)  # cylinder axis (z) along the arm (x)
    links = [
        _Link(f"{side}ARM_LINK1", 0.210, (0, 0, 0), None,
              [_Visual("box", (0.04, 0.04, 0.04), rgba=_DARK)], (0.04, 0.04, 0.04)),
        _Link(f"{side}ARM_LINK2", 0.234, (0.01, 0, 0), None,
              [_Visual("box", (0.045, 0.04, 0.04), (0.01, 0, 0), rgba=c)], (0.045, 0.04, 0.04)),
        _Link(f"{side}ARM_LINK3", 0.1965, (UPPER_ARM / 2, 0, 0), None,
              [_Visual("cylinder", (0.018, UPPER_ARM), (UPPER_ARM / 2, 0, 0), along_x, c)],
              (UPPER_ARM, 0.036, 0.036)),
        _Link(f"{side}ARM_LINK4", 0.196, (0.07, 0, 0), None,
              [_Visual("cylinder", (0.016, FOREARM), (FOREARM / 2, 0, 0), along_x, c)],
              (FOREARM, 0.032, 0.032)),
        _Link(f"{side}ARM_LINK6", 0.010, (0.015, 0, 0), None,
              [_Visual("box", (0.03, 0.025, 0.02), (0.015, 0, 0), rgba=_DARK)], (0.03, 0.025, 0.02)),
        _Link(f"{side}ARM_LINK5", 0.010, (0.015, 0, 0), None,
              [_Visual("box", (0.03, 0.008, 0.015), (0.015, 0, 0), rgba=_YELLOW)],
              (0.03, 0.008, 0.015)),
    ]
    joints = [
        _Joint(_spec(f"{side}ARM_JOINT1"), f"{side}ARM_JOINT1", "BODY_LINK", f"{side}ARM_LINK1",
               shoulder),
        _Joint(_spec(f"{side}ARM_JOINT2"), f"{side}ARM_JOINT2", f"{side}ARM_LINK1",
               f"{side}ARM_LINK2", (0, 0, 0)),
        _Joint(_spec(f"{side}ARM_JOINT3"), f"{side}ARM_JOINT3", f"{side}ARM_LINK2",
               f"{side}ARM_LINK3", (0, 0, 0)),
        _Joint(_spec(f"{side}ARM_JOINT4"), f"{side}ARM_JOINT4", f"{side}ARM_LINK3",
               f"{side}ARM_LINK4", (UPPER_ARM, 0, 0)),
        _Joint(_spec(f"{side}ARM_JOINT6"), f"{side}ARM_JOINT6", f"{side}ARM_LINK4",
               f"{side}ARM_LINK6", (FOREARM, 0, 0)),
        _Joint(_spec(f"{side}ARM_JOINT5"), f"{side}ARM_JOINT5", f"{side}ARM_LINK6",
               f"{side}ARM_LINK5", (0.03, 0, 0)),
    ]
    return links, joints


def _spec(name: str) -> JointSpec:
    return next(j for j in JOINTS if j.name == name)


def _centre_links(contact: str) -> tuple[list, list]:
    links = [
        _Link("WAIST_LINK", 0.417, (-0.035, 0, -0.035), None,
              [_Visual("box", (0.07, 0.12, 0.05), (-0.035, 0, -0.035), rgba=_GREY)],
              (0.07, 0.12, 0.05),
              collisions=_contact_patch("WAIST_LINK_SEAT", SEAT_PATCH_X, SEAT_PATCH_Y,
                                        SEAT_PATCH_Z, contact)),
        _Link("BODY_LINK", 3.26, (-0.0495, 0.0009, 0.0842), (0.0122, 0.0176, 0.0157),
              [_Visual("box", (0.10, 0.17, 0.15), (-0.045, 0, 0.075), rgba=_GREY),
               _Visual("box", (0.006, 0.10, 0.08), (0.008, 0, 0.08), rgba=_YELLOW)]),
        _Link("HEAD_LINK1", 0.071, (0, 0, 0.01), None,
              [_Visual("cylinder", (0.015, 0.02), (0, 0, 0.01), rgba=_DARK)], (0.03, 0.03, 0.02)),
        _Link("HEAD_LINK2", 0.402, (0, 0, 0.045), None,
              [_Visual("box", (0.085, 0.09, 0.08), (0, 0, 0.045), rgba=_GREY)],
              (0.085, 0.09, 0.08)),
        _Link("HEAD_LINK3", 0.010, (0.03, 0, 0.05), None,
              [_Visual("sphere", (0.009,), (0.043, 0.022, 0.055), rgba=_YELLOW),
               _Visual("sphere", (0.009,), (0.043, -0.022, 0.055), rgba=_YELLOW)],
              (0.01, 0.06, 0.02)),
    ]
    joints = [
        _Joint(_spec("BODY_JOINT1"), "BODY_JOINT1", "WAIST_LINK", "BODY_LINK", (0, 0, 0)),
        _Joint(_spec("HEAD_JOINT1"), "HEAD_JOINT1", "BODY_LINK", "HEAD_LINK1", HEAD_YAW_OFFSET),
        _Joint(_spec("HEAD_JOINT2"), "HEAD_JOINT2", "HEAD_LINK1", "HEAD_LINK2",
               (HEAD_PITCH_FORWARD, 0, 0)),
        _Joint(_spec("HEAD_JOINT3"), "HEAD_JOINT3", "HEAD_LINK2", "HEAD_LINK3", (0, 0, 0)),
    ]
    return links, joints


def _geometry_xml(v: _Visual) -> str:
    if v.shape == "box":
        return f'<box size="{_fmt(v.size)}"/>'
    if v.shape == "cylinder":
        return f'<cylinder radius="{v.size[0]:.6g}" length="{v.size[1]:.6g}"/>'
    if v.shape == "mesh":
        return f'<mesh filename="{v.size[0]}"/>'
    return f'<sphere radius="{v.size[0]:.6g}"/>'


def _link_xml(link: _Link) -> str:
    lines = [f"  <link name={quoteattr(link.name)}>"]
    if link.mass > 0:
        ixx, iyy, izz = link.inertia or _box_inertia(link.mass, link.box_for_inertia)
        lines += [
            "    <inertial>",
            f'      <origin xyz="{_fmt(link.com)}" rpy="0 0 0"/>',
            f'      <mass value="{link.mass:.6g}"/>',
            f'      <inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>',
            "    </inertial>",
        ]
    for i, v in enumerate(link.visuals):
        lines += [
            f'    <visual name="{link.name}_visual{i}">',
            f'      <origin xyz="{_fmt(v.xyz)}" rpy="{_fmt(v.rpy)}"/>',
            f"      <geometry>{_geometry_xml(v)}</geometry>",
            f'      <material><color rgba="{_fmt(v.rgba)}"/></material>',
            "    </visual>",
        ]
    text = "\n".join(lines) + "\n" + link.collisions + "  </link>\n"
    return text


def _joint_xml(j: _Joint) -> str:
    if j.spec is None:
        return (
            f'  <joint name="{j.name}" type="fixed">\n'
            f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
            f'    <origin xyz="{_fmt(j.xyz)}" rpy="0 0 0"/>\n  </joint>\n'
        )
    s = j.spec
    return (
        f'  <joint name="{j.name}" type="revolute">\n'
        f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
        f'    <origin xyz="{_fmt(j.xyz)}" rpy="0 0 0"/>\n'
        f'    <axis xyz="{_fmt(s.axis)}"/>\n'
        f'    <limit lower="{s.lower:.9g}" upper="{s.upper:.9g}" effort="{s.torque_peak:.6g}"'
        f' velocity="{s.velocity_limit:.6g}"/>\n'
        f"  </joint>\n"
        f"  <transmission name=\"{s.name}_transmission\">\n"
        "    <type>transmission_interface/SimpleTransmission</type>\n"
        f'    <joint name="{s.name}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>\n'
        f'    <actuator name="{s.actuator_name}"><drake:controller_gains p="{s.kp:.6g}" d="{s.kd:.6g}"/>'
        "</actuator>\n"
        "  </transmission>\n"
    )


def _with_meshes(link: _Link) -> _Link:
    """`link` with its visuals replaced by its mesh (`MESH_LINKS`), or none (covered by another
    link's mesh), or as it is."""
    if link.name in MESH_LINKS:
        side = link.name[0] if link.name[0] in "RL" and link.name[1:4] in ("LEG", "ARM") else "C"
        mesh = _Visual("mesh", (f"package://hoap_drake/meshes/{link.name}.obj",),
                       rgba=_MESH_RGBA[side])
        return dataclasses.replace(link, visuals=[mesh])
    if link.name in _COVERED_BY_MESHES:
        return dataclasses.replace(link, visuals=[])
    return link


def hoap3_urdf_text(contact: str = "hydroelastic", meshes: bool = True) -> str:
    """Returns the HOAP-3 URDF with the given foot contact (``hydroelastic`` or ``points``);
    its visuals the real meshes (`MESH_LINKS`), or boxes, cylinders and spheres
    (``meshes=False``). Only the visuals differ: masses, inertias, joints and collision
    geometry are the same."""
    links, joints = _centre_links(contact)
    for side in ("R", "L"):
        ll, jj = _leg_links(side, contact)
        links += ll
        joints += jj
    for side in ("R", "L"):
        ll, jj = _arm_links(side)
        links += ll
        joints += jj
    if meshes:
        links = [_with_meshes(link) for link in links]
    header = (
        '<?xml version="1.0"?>\n'
        "<!-- Fujitsu HOAP-3, authored by hoap_drake from the manual's numbers.\n"
        "     Generated by hoap_drake.robot.urdf (`hoap-drake model`): edit that, not this file. -->\n"
        '<robot name="hoap3" xmlns:drake="http://drake.mit.edu">\n'
    )
    body = "".join(_link_xml(link) for link in links) + "".join(_joint_xml(j) for j in joints)
    return header + body + "</robot>\n"


#: The URDF variants, by foot-contact name, and their file names in `models/`.
URDF_FILES = {"hydroelastic": "hoap3.urdf", "points": "hoap3_point_feet.urdf"}


def write_hoap3_urdfs(models_dir: Path) -> list[Path]:
    """Writes every URDF variant into `models_dir`; returns the paths written."""
    written = []
    for contact, filename in URDF_FILES.items():
        path = Path(models_dir) / filename
        path.write_text(hoap3_urdf_text(contact))
        written.append(path)
    return written
