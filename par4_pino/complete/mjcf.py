r"""The robot as a MuJoCo model (MJCF), converted from the generated URDF.

The MJCF is derived from :func:`~par4_pino.complete.urdf.generate_urdf` (the complete variant),
so its bodies, frames, masses and inertias are the URDF's by construction: the eight loop
closures are ``<connect>`` equalities, the screw a joint equality (the URDF's ``<mimic>``),
the actuators ``<motor>`` elements limited to the peak torque, the reflected rotor inertia
each joint's ``armature``; a keyframe ``home`` is assembled. Options are chosen for accuracy
(RK4 at 1e-4 s, Newton solver, nearly hard equalities). :func:`mujoco_state` and
:func:`mujoco_theta` convert states. The writer needs no MuJoCo; :mod:`mujoco` loads the file.

The conversion rules, the options and their measured agreement with
:class:`~par4_pino.complete.plant.CompletePlant`: docs/theory.md, §The complete model
(Module notes: ``par4_pino.complete.mjcf``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_text
from ..errors import InvalidInputError, WorkspaceError
from ..params import HOME_POSE, RobotParameters, load_robot
from .urdf import (
    ACTUATED_JOINTS,
    FREE_FLYER_JOINT,
    HELIX_JOINT,
    HELIX_LIFT_JOINT,
    _f,
    _v,
    closure_pairs,
    generate_urdf,
)

if TYPE_CHECKING:  # pragma: no cover
    from .model import CompleteModel

__all__ = [
    "EQUALITY_SOLIMP",
    "EQUALITY_SOLREF",
    "HOME_CHI",
    "MJCF_OPTIONS",
    "MjcfLayout",
    "generate_mjcf",
    "home_qpos",
    "mujoco_state",
    "mujoco_theta",
    "write_mjcf",
]

#: Pose (x, y, z, φ) [m, m, m, rad] of the keyframe ``home``: the robot's home pose.
HOME_CHI = HOME_POSE

#: ``<option>`` attributes of the written model (why: docs/theory.md, Module notes:
#: ``par4_pino.complete.mjcf``).
MJCF_OPTIONS: dict[str, str] = {
    "timestep": "0.0001",
    "integrator": "RK4",
    "solver": "Newton",
    "tolerance": "1e-12",
    "iterations": "100",
    "ls_iterations": "50",
    "jacobian": "dense",
}
#: ``solref`` of every equality: negative values are (−stiffness [1/s²], −damping [1/s]).
EQUALITY_SOLREF = "-1e8 -2e4"
#: ``solimp`` of every equality: impedance 1 − 1e-5 everywhere (nearly hard constraints).
EQUALITY_SOLIMP = "0.99999 0.99999 0.001 0.5 2"


# ------------------------------------------------------------------------------ rotations
def _quat_of_rpy(rpy: Sequence[float]) -> np.ndarray:
    """(w, x, y, z) of URDF's rpy: R = R_z(yaw) R_y(pitch) R_x(roll)."""
    r, p, y = (0.5 * float(a) for a in rpy)
    qx = np.array([math.cos(r), math.sin(r), 0.0, 0.0])
    qy = np.array([math.cos(p), 0.0, math.sin(p), 0.0])
    qz = np.array([math.cos(y), 0.0, 0.0, math.sin(y)])
    return _qmul(_qmul(qz, qy), qx)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def _floats(text: str | None, n: int = 3) -> tuple[float, ...]:
    return tuple(float(x) for x in (text or " ".join(["0"] * n)).split())


def _frame_attrs(origin: ET.Element | None) -> dict[str, str]:
    """``pos`` and (if not identity) ``quat`` of a URDF ``<origin>``."""
    xyz = _floats(None if origin is None else origin.get("xyz"))
    rpy = _floats(None if origin is None else origin.get("rpy"))
    out = {"pos": _v(xyz)}
    if any(rpy):
        out["quat"] = _v(_quat_of_rpy(rpy))
    return out


def _is_identity(origin: ET.Element | None) -> bool:
    return origin is None or (
        not any(_floats(origin.get("xyz"))) and not any(_floats(origin.get("rpy")))
    )


# ------------------------------------------------------------------------------ converter
class _Converter:
    """URDF tree (ElementTree) → MJCF ``<worldbody>`` of the package's conventions."""

    def __init__(self, urdf: ET.Element, armature: dict[str, float] | None = None):
        self.armature = armature or {}
        self.links = {e.get("name"): e for e in urdf.iter("link")}
        self.materials = {
            m.get("name"): m.find("color").get("rgba")
            for m in urdf.findall("material")
            if m.find("color") is not None
        }
        self.children: dict[str, list[ET.Element]] = {}
        self.mimic: dict[str, tuple[str, float]] = {}
        for j in urdf.iter("joint"):
            self.children.setdefault(j.find("parent").get("link"), []).append(j)
            m = j.find("mimic")
            if m is not None:
                self.mimic[j.get("name")] = (m.get("joint"), float(m.get("multiplier", "1")))

    # -- pieces
    def _geoms(self, link: ET.Element, parent: ET.Element, origin: ET.Element | None) -> None:
        """The link's visuals as geoms of ``parent``, placed by ``origin`` (parent → link)."""
        base = _frame_attrs(origin)
        for vis in link.findall("visual"):
            if "quat" in base:  # a leaf frame's visuals are placed by translation only
                raise InvalidInputError(
                    f"visual of {link.get('name')}: rotated fixed frames unsupported"
                )
            vo = vis.find("origin")
            pos = np.add(_floats(base["pos"]), _floats(None if vo is None else vo.get("xyz")))
            rpy = _floats(None if vo is None else vo.get("rpy"))
            g = vis.find("geometry")[0]
            attrs = {"name": vis.get("name"), "pos": _v(pos)}
            if any(rpy):
                attrs["quat"] = _v(_quat_of_rpy(rpy))
            if g.tag == "cylinder":
                r, L = float(g.get("radius")), float(g.get("length"))
                attrs.update(type="cylinder", size=_v((r, L / 2)))
            elif g.tag == "sphere":
                attrs.update(type="sphere", size=_f(float(g.get("radius"))))
            elif g.tag == "box":
                attrs.update(type="box", size=_v(np.array(_floats(g.get("size"))) / 2))
            else:
                raise InvalidInputError(
                    f"visual of {link.get('name')}: geometry {g.tag!r} unsupported"
                )
            mat = vis.find("material")
            if mat is not None and mat.get("name") in self.materials:
                attrs["rgba"] = self.materials[mat.get("name")]
            ET.SubElement(parent, "geom", attrs)

    @staticmethod
    def _inertial(link: ET.Element, body: ET.Element) -> None:
        ine = link.find("inertial")
        if ine is None:
            return
        a = {k: float(v) for k, v in ine.find("inertia").attrib.items()}
        if any(a[k] for k in ("ixy", "ixz", "iyz")):
            raise InvalidInputError(
                f"link {link.get('name')}: only principal-axis inertias supported"
            )
        attrs = _frame_attrs(ine.find("origin"))
        attrs.update(
            mass=_f(float(ine.find("mass").get("value"))),
            diaginertia=_v((a["ixx"], a["iyy"], a["izz"])),
        )
        ET.SubElement(body, "inertial", attrs)

    def _joint(self, joint: ET.Element, body: ET.Element) -> None:
        kind = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}.get(
            joint.get("type")
        )
        if kind is None:
            raise InvalidInputError(
                f"joint {joint.get('name')}: type {joint.get('type')!r} unsupported"
            )
        axis = joint.find("axis")
        attrs = {"name": joint.get("name"), "type": kind, "axis": _v(_floats(axis.get("xyz")))}
        if self.armature.get(joint.get("name"), 0.0) > 0.0:
            attrs["armature"] = _f(self.armature[joint.get("name")])
        ET.SubElement(body, "joint", attrs)

    # -- the tree
    def link(self, name: str, body: ET.Element) -> None:
        """Emit the children of link ``name`` into the MJCF element ``body``."""
        for j in self.children.get(name, []):
            kind, child = j.get("type"), j.find("child").get("link")
            origin = j.find("origin")
            if kind == "floating":
                continue  # the free-flyer: handled by convert()
            link = self.links[child]
            if kind == "fixed":
                leaf = link.find("inertial") is None and not self.children.get(child)
                if leaf:
                    ET.SubElement(body, "site", {"name": child, **_frame_attrs(origin)})
                    self._geoms(link, body, origin)
                else:
                    sub = ET.SubElement(body, "body", {"name": child, **_frame_attrs(origin)})
                    ET.SubElement(sub, "site", {"name": child, "pos": "0 0 0"})  # its frame
                    self._inertial(link, sub)
                    self._geoms(link, sub, None)
                    self.link(child, sub)
                continue
            chain, massless = [j], []
            while link.find("inertial") is None:  # merge massless links between joints
                nxt = self.children.get(child, [])
                if len(nxt) != 1 or nxt[0].get("type") == "fixed":
                    raise InvalidInputError(f"massless moving link {child!r} cannot be merged")
                if not _is_identity(nxt[0].find("origin")):
                    raise InvalidInputError(
                        f"joint {nxt[0].get('name')}: merged joints must coincide"
                    )
                massless.append(link)
                chain.append(nxt[0])
                child = nxt[0].find("child").get("link")
                link = self.links[child]
            sub = ET.SubElement(body, "body", {"name": child, **_frame_attrs(origin)})
            for jj in chain:
                self._joint(jj, sub)
            self._inertial(link, sub)
            for m in massless:  # their visuals, if any, must not depend on the merged angle
                for vis in m.findall("visual"):
                    vo = vis.find("origin")
                    if vis.find("geometry")[0].tag != "sphere" or not _is_identity(vo):
                        raise InvalidInputError(
                            f"visual of merged link {m.get('name')!r} unsupported"
                        )
                self._geoms(m, sub, None)
            self._geoms(link, sub, None)
            self.link(child, sub)

    def floating(self) -> tuple[str, str]:
        """(joint, child link) of the one floating joint of the base."""
        for j in self.children.get("base", []):
            if j.get("type") == "floating":
                return j.get("name"), j.find("child").get("link")
        raise InvalidInputError("the URDF has no floating joint on the base")


def _subelement(parent: ET.Element, tag: str, **attrs: Any) -> ET.Element:
    return ET.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})


def generate_mjcf(
    params: RobotParameters,
    *,
    home_qpos: Sequence[float] | None = None,
    free_position: Sequence[float] = HOME_CHI[:3],
) -> str:
    """The MJCF text of the closed chain (see the module docstring).

    Args:
        params: the robot.
        home_qpos: MuJoCo ``qpos`` of an assembled configuration, written as keyframe
            ``home`` (see :func:`mujoco_state`); no keyframe if None.
        free_position: position [m] of ``lower_platform`` in the model's reference
            configuration (``qpos0``; the hinge angles there are 0, so the loops are open).

    Returns:
        The document, deterministic for given arguments.
    """
    urdf = ET.fromstring(generate_urdf(params, rotors=False))
    acts = params.actuators
    conv = _Converter(urdf, dict(zip(ACTUATED_JOINTS, acts.reflected_inertia.tolist())))
    root = ET.Element("mujoco", {"model": urdf.get("name")})
    root.append(
        ET.Comment(
            f" Generated by par4_pino.complete.mjcf from the robot parameters '{params.name}' "
            f"(fingerprint {params.fingerprint()}), complete variant. Do not edit: regenerate "
            "with `par4 mjcf FILE`. Loops closed by <connect> equalities, screw by a joint "
            "equality; keyframe 'home' is assembled. "
        )
    )
    _subelement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    opt = _subelement(root, "option", gravity=_v((0.0, 0.0, -params.gravity)), **MJCF_OPTIONS)
    _subelement(opt, "flag", contact="disable")
    default = _subelement(root, "default")
    _subelement(default, "geom", contype=0, conaffinity=0, group=1)
    _subelement(default, "equality", solref=EQUALITY_SOLREF, solimp=EQUALITY_SOLIMP)
    world = _subelement(root, "worldbody")
    conv._geoms(conv.links["base"], world, None)  # the base's own geometry
    conv.link("base", world)
    ff_joint, ff_link = conv.floating()
    plat = _subelement(world, "body", name=ff_link, pos=_v(free_position))
    _subelement(plat, "freejoint", name=ff_joint)
    conv._inertial(conv.links[ff_link], plat)
    conv._geoms(conv.links[ff_link], plat, None)
    conv.link(ff_link, plat)
    eq = _subelement(root, "equality")
    for f1, f2 in closure_pairs():
        _subelement(eq, "connect", name=f"{f1}={f2}", site1=f1, site2=f2)
    for joint, (master, mult) in sorted(conv.mimic.items()):
        _subelement(
            eq,
            "joint",
            name=f"{joint}=mimic({master})",
            joint1=joint,
            joint2=master,
            polycoef=_v((0.0, mult, 0.0, 0.0, 0.0)),
        )
    act = _subelement(root, "actuator")
    for name, peak in zip(ACTUATED_JOINTS, acts.peak_torque):
        limit = _v((-peak, peak))
        _subelement(
            act,
            "motor",
            name=name,
            joint=name,
            gear="1",
            ctrllimited="true",
            ctrlrange=limit,
            forcelimited="true",
            forcerange=limit,
        )
    if home_qpos is not None:
        keys = _subelement(root, "keyframe")
        _subelement(keys, "key", name="home", qpos=_v(np.asarray(home_qpos, dtype=float)))
    ET.indent(root, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# ------------------------------------------------------------------------------ states
def _pin_joints(cm: CompleteModel) -> list[tuple[str, int, int, int]]:
    """(name, idx_q, idx_v, nv) of every joint of the complete model's Pinocchio tree."""
    m = cm.model
    return [(m.names[j], m.idx_qs[j], m.idx_vs[j], m.nvs[j]) for j in range(1, m.njoints)]


def mujoco_state(
    mj_model: Any, cm: CompleteModel, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) of the Pinocchio tree state (q, v) of ``cm``.

    Args:
        mj_model: the ``mujoco.MjModel`` of :func:`generate_mjcf` (same robot), or a
            :class:`MjcfLayout` of its text.
        cm: the complete model of the same robot.
        q: tree configuration (nq,), e.g. an assembly's ``q``.
        v: tree velocity (nv,), e.g. an assembly's ``v``.

    Returns:
        qpos (mj_model.nq,) and qvel (mj_model.nv,).

    Raises:
        KeyError: a Pinocchio joint has no MuJoCo joint of the same name.
    """
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    qpos, qvel = np.zeros(mj_model.nq), np.zeros(mj_model.nv)
    pitch = -cm.params.pitch  # helix_lift = pitch · helix (the URDF's mimic multiplier)
    for name, iq, iv, nv in _pin_joints(cm):
        jm = mj_model.joint(name)
        aq, av = int(jm.qposadr[0]), int(jm.dofadr[0])
        if name == FREE_FLYER_JOINT:
            x, y, z, w = q[iq + 3 : iq + 7]
            quat = np.array([w, x, y, z])
            qpos[aq : aq + 3], qpos[aq + 3 : aq + 7] = q[iq : iq + 3], quat
            R = np.empty(9)
            _quat_to_mat(quat, R)
            qvel[av : av + 3] = R.reshape(3, 3) @ v[iv : iv + 3]  # world linear velocity
            qvel[av + 3 : av + 6] = v[iv + 3 : iv + 6]  # body angular velocity
            continue
        if nv != 1:
            raise InvalidInputError(f"joint {name}: {nv} DoF not convertible")
        qpos[aq], qvel[av] = q[iq], v[iv]
        if name == HELIX_JOINT:
            lift = mj_model.joint(HELIX_LIFT_JOINT)
            qpos[int(lift.qposadr[0])] = pitch * q[iq]
            qvel[int(lift.dofadr[0])] = pitch * v[iv]
    return qpos, qvel


def _quat_to_mat(quat: np.ndarray, out: np.ndarray) -> None:
    w, x, y, z = quat / np.linalg.norm(quat)
    out[:] = (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )


def mujoco_theta(mj_model: Any, qpos: np.ndarray) -> np.ndarray:
    """The actuated angles θ [rad], (4,), of a MuJoCo ``qpos``."""
    return np.array([qpos[int(mj_model.joint(n).qposadr[0])] for n in ACTUATED_JOINTS])


# ------------------------------------------------------------------------------ layout
class _JointAddress:
    def __init__(self, qposadr: int, dofadr: int):
        self.qposadr, self.dofadr = np.array([qposadr]), np.array([dofadr])


class MjcfLayout:
    """The ``qpos``/``qvel`` layout of an MJCF document, read without MuJoCo.

    MuJoCo numbers joints in document order (bodies depth first); a free joint takes 7
    ``qpos`` and 6 ``qvel`` entries, a hinge or slide one each. Offers the part of the
    ``mujoco.MjModel`` interface that :func:`mujoco_state` uses: ``nq``, ``nv`` and
    ``joint(name).qposadr`` / ``.dofadr``.
    """

    def __init__(self, mjcf: str):
        self._joints: dict[str, _JointAddress] = {}
        nq = nv = 0
        for e in ET.fromstring(mjcf).find("worldbody").iter():
            if e.tag == "freejoint" or (e.tag == "joint" and e.get("type") == "free"):
                self._joints[e.get("name")] = _JointAddress(nq, nv)
                nq, nv = nq + 7, nv + 6
            elif e.tag == "joint":
                self._joints[e.get("name")] = _JointAddress(nq, nv)
                nq, nv = nq + 1, nv + 1
        self.nq, self.nv = nq, nv

    def joint(self, name: str) -> _JointAddress:
        """Addresses of joint ``name``; KeyError if the document has no such joint."""
        if name not in self._joints:
            raise KeyError(f"the MJCF has no joint {name!r}")
        return self._joints[name]


def home_qpos(params: RobotParameters, chi: Sequence[float] = HOME_CHI) -> np.ndarray:
    """MuJoCo ``qpos`` of the assembled configuration at pose ``chi`` (loops closed).

    Raises:
        WorkspaceError: a limb cannot reach ``chi``.
        AssemblyError: the loops cannot be closed there.
    """
    from ..kinematics import KinematicModel
    from .model import CompleteModel

    chi = np.asarray(chi, dtype=float)
    theta, margin = (np.array(x).ravel() for x in KinematicModel(params).functions()["ik"](chi))
    if not np.all(margin >= 0):
        raise WorkspaceError(int(np.argmin(margin)) + 1, chi, detail="home pose of the MJCF")
    cm = CompleteModel(params)
    asm = cm.assemble(theta, chi=chi)
    layout = MjcfLayout(generate_mjcf(params))
    return mujoco_state(layout, cm, asm.q, asm.v)[0]


def write_mjcf(
    path: str | Path, params: RobotParameters | None = None, *, chi: Sequence[float] = HOME_CHI
) -> Path:
    """Write the MJCF of ``params`` (default robot if None) to ``path``, atomically, with the
    keyframe ``home`` assembled at pose ``chi``.

    Raises:
        OutputError: ``path`` cannot be written.
        WorkspaceError, AssemblyError: see :func:`home_qpos`.
    """
    params = load_robot() if params is None else params
    q = home_qpos(params, chi)
    lower_centre = tuple(float(x) for x in chi[:3])
    return atomic_write_text(path, generate_mjcf(params, home_qpos=q, free_position=lower_centre))
