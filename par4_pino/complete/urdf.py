r"""URDF of the robot as an open-chain tree, generated from the parameters.

The closed chain is cut at the platform end of every parallelogram rod; the eight cuts are
closed again by 3-D point constraints, listed in a sidecar (``*.closures.json``) with the
actuated joints. Each rod hangs from its arm by a universal joint (two revolutes); the screw
(eq 6) is a revolute ``helix`` and a prismatic ``helix_lift`` that mimics it with multiplier
−h/2π. Two variants share every name and frame: complete (solid bodies) and ``lumped`` (the
simplified model's masses, Fig. 3, eq 16). A payload and rotor inertias are written only
when non-zero.

The default robot's files are committed in ``urdf/`` (:data:`TOP_URDF_DIR`) and as package
data (:data:`URDF_DIR`); ``python -m par4_pino.complete.urdf [--check]`` regenerates them.
The tree, the joints and the variants: docs/theory.md, §The complete model (Module notes:
``par4_pino.complete.urdf``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_write_text, output_dir
from ..errors import OutputError, Par4Error
from ..params import N_LIMBS, RobotParameters, load_robot

__all__ = ["closure_pairs", "frame_names", "generate_closures", "generate_urdf", "write_urdf"]

#: Directory of the shipped URDF files and sidecar of the default robot (package data).
URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"
URDF_FILE = "par4_pino.urdf"
URDF_LUMPED_FILE = "par4_pino_lumped.urdf"
CLOSURES_FILE = "par4_pino.closures.json"
#: The top-level copy of a source checkout (``urdf/`` beside ``pyproject.toml``).
TOP_URDF_DIR = URDF_DIR.parents[1] / "urdf"

#: The limbs, 1-based (the robot's count, :data:`~par4_pino.params.N_LIMBS`).
LIMBS = tuple(range(1, N_LIMBS + 1))
SIDES = ("plus", "minus")
#: Actuated joints, in limb order.
ACTUATED_JOINTS = tuple(f"theta{i}" for i in LIMBS)
FREE_FLYER_JOINT = "platform_free"
PHI_JOINT = "phi"
HELIX_JOINT = "helix"
HELIX_LIFT_JOINT = "helix_lift"
HELIX_NUT_LINK = "helix_nut"
#: Visual thickness of the sub-platform discs [m] (geometry only; inertia is a thin disc).
DISC_VISUAL_THICKNESS = 0.012
#: Visual radius of the motor housings at A_i [m] and their length along u_i [m].
MOTOR_RADIUS, MOTOR_LENGTH = 0.035, 0.06
#: Joint limits written into the URDF (placeholders: the models do not enforce them).
_EFFORT, _VELOCITY = 1000.0, 1000.0


def frame_names() -> tuple[str, ...]:
    """Every named frame of the model, stable across issues (the points of §II and Fig. 2)."""
    names: list[str] = []
    for i in LIMBS:
        names += [f"A{i}", f"B{i}", f"B{i}_plus", f"B{i}_minus"]
        names += [f"rod{i}_plus_end", f"rod{i}_minus_end"]
        names += [f"C{i}", f"C{i}_plus", f"C{i}_minus"]
    names += ["upper_centre", "lower_centre", "end_effector"]
    return tuple(names)


def closure_pairs() -> tuple[tuple[str, str], ...]:
    """Frame pairs (rod tip, sub-platform point) that coincide when the loops are closed."""
    return tuple((f"rod{i}_{s}_end", f"C{i}_{s}") for i in LIMBS for s in SIDES)


def rod_joint_names(i: int, side: str) -> tuple[str, str]:
    """The two revolutes of the universal joint hanging rod ``side`` of limb ``i``."""
    return f"rod{i}_{side}_u1", f"rod{i}_{side}_u2"


# --------------------------------------------------------------------------------------
# inertia of the bodies
# --------------------------------------------------------------------------------------


def cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float]:
    """(axial, transverse) central inertia of a uniform solid cylinder [kg m²].

    I_axial = m r²/2, I_transverse = m(3r² + L²)/12.
    """
    return mass * radius**2 / 2.0, mass * (3.0 * radius**2 + length**2) / 12.0


def shaft_radius(params: RobotParameters) -> float:
    """Radius [m] of the solid shaft whose I_zz = m r²/2 equals ``platform.shaft_inertia``."""
    p = params.platform
    if p.shaft_mass <= 0.0:
        return 0.0
    return math.sqrt(2.0 * p.shaft_inertia / p.shaft_mass)


def body_inertias(params: RobotParameters, *, lumped: bool) -> dict[str, tuple]:
    """Mass properties per link: name -> (mass [kg], com (3,) [m], diag(Ixx, Iyy, Izz) [kg m²]).

    Central principal inertias in the link frame (every body's principal axes are its link
    axes). Sub-platforms are thin discs (I_zz = m R²/2, I_xx = I_yy = m R²/4).
    """
    arms, plat = params.arms, params.platform
    b, l = arms.inner_length, arms.rod_length
    m_b, m_l = arms.inner_mass, arms.rod_mass
    if lumped:
        arm_ax, arm_tr = 0.0, m_b * b**2 / 12.0  # thin rod: m b²/12 + m (b/2)² = m b²/3 at A_i
        rod_ax, rod_tr = 0.0, m_l * l**2 / 4.0  # two point masses m_l/2 at ±l/2
        shaft = (0.0, 0.0, 0.0)
    else:
        arm_ax, arm_tr = cylinder_inertia(m_b, arms.inner_radius, b)
        rod_ax, rod_tr = cylinder_inertia(m_l, arms.rod_radius, l)
        ax, tr = cylinder_inertia(plat.shaft_mass, shaft_radius(params), plat.shaft_length)
        shaft = (tr, tr, ax)
    R = plat.disc_radius
    m_low = plat.lower_mass - plat.shaft_mass
    out: dict[str, tuple] = {}
    for i in LIMBS:
        out[f"arm{i}"] = (m_b, (b / 2.0, 0.0, 0.0), (arm_ax, arm_tr, arm_tr))
        for s in SIDES:
            out[f"rod{i}_{s}"] = (m_l, (l / 2.0, 0.0, 0.0), (rod_ax, rod_tr, rod_tr))
    out["lower_platform"] = (
        m_low,
        (0.0, 0.0, 0.0),
        (m_low * R**2 / 4, m_low * R**2 / 4, m_low * R**2 / 2),
    )
    m_up = plat.upper_mass
    out["upper_platform"] = (
        m_up,
        (0.0, 0.0, 0.0),
        (m_up * R**2 / 4, m_up * R**2 / 4, m_up * R**2 / 2),
    )
    out["shaft"] = (plat.shaft_mass, (0.0, 0.0, -plat.shaft_length / 2.0), shaft)
    out.update(extra_inertias(params))
    return out


def extra_inertias(params: RobotParameters) -> dict[str, tuple]:
    """The payload and rotor bodies, as in :func:`body_inertias`; only the non-zero ones.

    * ``payload``: mass m_p at its link's origin, the shaft's tip (0, 0, −shaft_length in
      the shaft frame), I_zz = ``payload.inertia_zz``, I_xx = I_yy = I_zz/2 (a thin disc:
      the shaft only turns about z, so they never act; the disc keeps the triangle
      inequality MuJoCo checks);
    * ``rotor{i}``: no mass, I_zz = N² J_r about the axis u_i of ``arm{i}`` (the rotor turns
      N times faster about the fixed joint axis: kinetic energy ½ N² J_r θ̇_i²), I_xx = I_yy
      = I_zz/2 (never act either: the arm only turns about u_i).
    """
    out: dict[str, tuple] = {}
    pay = params.payload
    if not pay.is_zero:
        izz = pay.inertia_zz
        out["payload"] = (
            pay.mass,
            (0.0, 0.0, 0.0),
            (izz / 2.0, izz / 2.0, izz),
        )
    for i, j in zip(LIMBS, params.actuators.reflected_inertia):
        if j > 0.0:
            out[f"rotor{i}"] = (0.0, (0.0, 0.0, 0.0), (j / 2.0, j / 2.0, float(j)))
    return out


# --------------------------------------------------------------------------------------
# XML writing (hand-formatted so the output is byte-stable)
# --------------------------------------------------------------------------------------


def _f(x: float) -> str:
    """Shortest round-trip text of a float, never ``-0.0``."""
    return repr(float(x) + 0.0)


def _v(xs: Sequence[float]) -> str:
    return " ".join(_f(x) for x in xs)


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


_MATERIALS = {
    "base_grey": (0.55, 0.55, 0.6, 1.0),
    "motor_black": (0.15, 0.15, 0.18, 1.0),
    "arm_blue": (0.15, 0.35, 0.75, 1.0),
    "rod_silver": (0.8, 0.8, 0.82, 1.0),
    "joint_orange": (0.95, 0.55, 0.1, 1.0),
    "upper_green": (0.2, 0.65, 0.35, 1.0),
    "lower_red": (0.8, 0.25, 0.2, 1.0),
    "shaft_yellow": (0.9, 0.8, 0.2, 1.0),
}


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def add(self, text: str, indent: int = 1) -> None:
        self.lines.append("  " * indent + text)

    def link(self, name: str, inertial=None, visuals: Sequence[tuple] = ()) -> None:
        if inertial is None and not visuals:
            self.add(f'<link name="{name}"/>')
            return
        self.add(f'<link name="{name}">')
        if inertial is not None:
            mass, com, (ixx, iyy, izz) = inertial
            self.add("<inertial>", 2)
            self.add(_origin(com), 3)
            self.add(f'<mass value="{_f(mass)}"/>', 3)
            self.add(
                f'<inertia ixx="{_f(ixx)}" ixy="0.0" ixz="0.0" iyy="{_f(iyy)}" iyz="0.0" '
                f'izz="{_f(izz)}"/>',
                3,
            )
            self.add("</inertial>", 2)
        for k, (geometry, material, xyz, rpy) in enumerate(visuals):
            self.add(f'<visual name="{name}_visual{k}">', 2)
            self.add(_origin(xyz, rpy), 3)
            self.add(f"<geometry>{geometry}</geometry>", 3)
            self.add(f'<material name="{material}"/>', 3)
            self.add("</visual>", 2)
        self.add("</link>")

    def joint(
        self,
        name: str,
        kind: str,
        parent: str,
        child: str,
        xyz=(0.0, 0.0, 0.0),
        rpy=(0.0, 0.0, 0.0),
        axis: Sequence[float] | None = None,
        limit: tuple[float, float] | None = None,
        mimic: tuple[str, float] | None = None,
    ) -> None:
        self.add(f'<joint name="{name}" type="{kind}">')
        self.add(f'<parent link="{parent}"/>', 2)
        self.add(f'<child link="{child}"/>', 2)
        self.add(_origin(xyz, rpy), 2)
        if axis is not None:
            self.add(f'<axis xyz="{_v(axis)}"/>', 2)
        if limit is not None:
            self.add(
                f'<limit lower="{_f(limit[0])}" upper="{_f(limit[1])}" effort="{_f(_EFFORT)}" '
                f'velocity="{_f(_VELOCITY)}"/>',
                2,
            )
        if mimic is not None:
            self.add(f'<mimic joint="{mimic[0]}" multiplier="{_f(mimic[1])}" offset="0.0"/>', 2)
        self.add("</joint>")

    def frame(self, name: str, parent: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> None:
        """A named point: a massless link on a fixed joint ``{name}_fixed``."""
        self.link(name)
        self.joint(f"{name}_fixed", "fixed", parent, name, xyz, rpy)


def _cyl(radius: float, length: float) -> str:
    return f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'


def _sphere(radius: float) -> str:
    return f'<sphere radius="{_f(radius)}"/>'


_X_ALONG = (0.0, math.pi / 2.0, 0.0)  # rpy turning a URDF cylinder's z-axis onto x


def generate_urdf(params: RobotParameters, *, lumped: bool = False, rotors: bool = True) -> str:
    """The URDF text of the open-chain tree (see the module docstring for the structure).

    Args:
        params: the robot.
        lumped: write the simplified model's mass distribution (rods as end point masses,
            thin inner arm, massless-inertia shaft) instead of solid bodies.
        rotors: write the ``rotor{i}`` links of non-zero rotor inertias (the MJCF writes
            them as joint ``armature`` instead).

    Returns:
        The URDF document, deterministic for given parameters (byte-stable).
    """
    arms, plat = params.arms, params.platform
    b, l, w = arms.inner_length, arms.rod_length, arms.rod_spacing
    A, u, c = params.a, params.u, params.c
    inert = body_inertias(params, lumped=lumped)
    joint_r = max(1.6 * arms.rod_radius, 0.006)
    name = "par4_pino_lumped" if lumped else "par4_pino"
    variant = "lumped (simplified-model mass distribution)" if lumped else "complete"
    W = _Writer()
    W.lines.append('<?xml version="1.0"?>')
    W.lines.append(
        "<!-- Generated by par4_pino.complete.urdf from the robot parameters "
        f"'{params.name}' (fingerprint {params.fingerprint()}), {variant} variant. "
        "Do not edit: regenerate with `par4 urdf OUTDIR`. Open-chain tree; the loops "
        "close at the point pairs of par4_pino.closures.json. Joint limits are placeholders. -->"
    )
    W.lines.append(f'<robot name="{name}">')
    for mat, rgba in _MATERIALS.items():
        W.add(f'<material name="{mat}"><color rgba="{_v(rgba)}"/></material>')

    span_x = float(np.ptp(A[:, 0])) + 2 * MOTOR_RADIUS
    span_y = float(np.ptp(A[:, 1])) + 2 * MOTOR_RADIUS
    W.link(
        "base",
        visuals=[
            (
                f'<box size="{_v((span_x, span_y, 0.01))}"/>',
                "base_grey",
                (0.0, 0.0, 0.04),
                (0.0, 0.0, 0.0),
            ),
        ],
    )
    for k, i in enumerate(LIMBS):
        alpha, beta = params.base.alpha[k], params.base.beta[k]
        W.link(
            f"A{i}",
            visuals=[
                (_cyl(MOTOR_RADIUS, MOTOR_LENGTH), "motor_black", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            ],
        )
        W.joint(f"A{i}_mount", "fixed", "base", f"A{i}", A[k], (0.0, beta, alpha))
        W.link(
            f"arm{i}",
            inertial=inert[f"arm{i}"],
            visuals=[
                (_cyl(arms.inner_radius, b), "arm_blue", (b / 2, 0.0, 0.0), _X_ALONG),
                (_cyl(0.5 * joint_r, w), "arm_blue", (b, 0.0, 0.0), (0.0, 0.0, 0.0)),
            ],
        )
        W.joint(
            f"theta{i}", "revolute", f"A{i}", f"arm{i}", axis=(0, 0, 1), limit=(-math.pi, math.pi)
        )
        if rotors and f"rotor{i}" in inert:
            W.link(f"rotor{i}", inertial=inert[f"rotor{i}"])
            W.joint(f"rotor{i}_fixed", "fixed", f"arm{i}", f"rotor{i}")
        W.frame(f"B{i}", f"arm{i}", (b, 0.0, 0.0))
        for s, sign in zip(SIDES, (1.0, -1.0)):
            W.frame(f"B{i}_{s}", f"arm{i}", (b, 0.0, sign * w / 2))
            u1, u2 = rod_joint_names(i, s)
            cross = f"rod{i}_{s}_cross"
            W.link(
                cross,
                visuals=[(_sphere(joint_r), "joint_orange", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))],
            )
            W.joint(u1, "revolute", f"B{i}_{s}", cross, axis=(0, 0, 1), limit=(-math.pi, math.pi))
            W.link(
                f"rod{i}_{s}",
                inertial=inert[f"rod{i}_{s}"],
                visuals=[(_cyl(arms.rod_radius, l), "rod_silver", (l / 2, 0.0, 0.0), _X_ALONG)],
            )
            W.joint(u2, "revolute", cross, f"rod{i}_{s}", axis=(0, 1, 0), limit=(-math.pi, math.pi))
            W.frame(f"rod{i}_{s}_end", f"rod{i}_{s}", (l, 0.0, 0.0))

    disc = _cyl(plat.disc_radius, DISC_VISUAL_THICKNESS)
    W.link(
        "lower_platform",
        inertial=inert["lower_platform"],
        visuals=[(disc, "lower_red", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))],
    )
    W.frame("lower_centre", "lower_platform")
    r_shaft = max(shaft_radius(params), 0.004)
    W.link(
        "shaft",
        inertial=inert["shaft"],
        visuals=[
            (
                _cyl(r_shaft, plat.shaft_length),
                "shaft_yellow",
                (0.0, 0.0, -plat.shaft_length / 2),
                (0.0, 0.0, 0.0),
            ),
            (
                _cyl(r_shaft, plat.height_offset + DISC_VISUAL_THICKNESS),
                "shaft_yellow",
                (0.0, 0.0, plat.height_offset / 2),
                (0.0, 0.0, 0.0),
            ),
            (
                f'<box size="{_v((3 * r_shaft, 0.6 * r_shaft, 0.6 * r_shaft))}"/>',
                "motor_black",
                (1.5 * r_shaft, 0.0, -plat.shaft_length),
                (0.0, 0.0, 0.0),
            ),
        ],
    )
    W.joint(
        PHI_JOINT,
        "revolute",
        "lower_platform",
        "shaft",
        axis=(0, 0, 1),
        limit=(-2 * math.pi, 2 * math.pi),
    )
    W.frame("end_effector", "shaft")
    if "payload" in inert:
        W.link(
            "payload",
            inertial=inert["payload"],
            visuals=[(_sphere(2 * r_shaft), "shaft_yellow", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))],
        )
        W.joint("payload_fixed", "fixed", "shaft", "payload", (0.0, 0.0, -plat.shaft_length))
    W.link(HELIX_NUT_LINK)
    W.joint(
        HELIX_JOINT,
        "revolute",
        "shaft",
        HELIX_NUT_LINK,
        (0.0, 0.0, plat.height_offset),
        axis=(0, 0, 1),
        limit=(-2 * math.pi, 2 * math.pi),
    )
    W.link(
        "upper_platform",
        inertial=inert["upper_platform"],
        visuals=[(disc, "upper_green", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))],
    )
    W.joint(
        HELIX_LIFT_JOINT,
        "prismatic",
        HELIX_NUT_LINK,
        "upper_platform",
        axis=(0, 0, 1),
        limit=(-plat.screw_lead, plat.screw_lead),
        mimic=(HELIX_JOINT, -params.pitch),
    )
    W.frame("upper_centre", "upper_platform")
    for k, i in enumerate(LIMBS):
        owner = "upper_platform" if params.on_upper[k] else "lower_platform"
        W.frame(f"C{i}", owner, c[k])
        for s, sign in zip(SIDES, (1.0, -1.0)):
            W.link(
                f"C{i}_{s}",
                visuals=[(_sphere(joint_r), "joint_orange", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))],
            )
            W.joint(f"C{i}_{s}_fixed", "fixed", owner, f"C{i}_{s}", c[k] + sign * w / 2 * u[k])
    # The floating joint is written last: yourdfpy 0.0.60 looks mimic values up by joint index
    # in its DoF vector, which is right only if no multi-DoF joint precedes the mimicked one.
    W.joint(FREE_FLYER_JOINT, "floating", "base", "lower_platform")
    W.lines.append("</robot>")
    return "\n".join(W.lines) + "\n"


def closures_spec(params: RobotParameters) -> dict:
    """The sidecar describing how to close the tree (JSON-ready).

    Keys: ``actuated`` (joint names, limb order), ``closed_loop`` (frame pairs that must
    coincide, type ``"3D"``: a point constraint), ``helical`` (the mimic pair standing for the
    screw, its pitch [m/rad] and the relation), ``free_flyer``.
    """
    return {
        "robot": "par4_pino",
        "generated_from": {"name": params.name, "fingerprint": params.fingerprint()},
        "actuated": list(ACTUATED_JOINTS),
        "closed_loop": [{"type": "3D", "frame1": f1, "frame2": f2} for f1, f2 in closure_pairs()],
        "helical": {
            "revolute": HELIX_JOINT,
            "prismatic_mimic": HELIX_LIFT_JOINT,
            "pitch_m_per_rad": -params.pitch,
            "relation": "z_up - z_low = dz0 + (h/2pi) phi, with helix = -phi",
        },
        "free_flyer": FREE_FLYER_JOINT,
        "frames": list(frame_names()),
    }


def generate_closures(params: RobotParameters) -> str:
    """The sidecar as JSON text (byte-stable)."""
    return json.dumps(closures_spec(params), indent=2) + "\n"


def generated_files(params: RobotParameters) -> dict[str, str]:
    """File name -> content of every generated file."""
    return {
        URDF_FILE: generate_urdf(params),
        URDF_LUMPED_FILE: generate_urdf(params, lumped=True),
        CLOSURES_FILE: generate_closures(params),
    }


def source_checkout_dir() -> Path:
    """:data:`URDF_DIR` when the package runs from a source checkout (``pip install -e .``).

    The committed files are regenerated there; an installed package is never written into.

    Raises:
        OutputError: the package is installed (no ``pyproject.toml`` of par4_pino beside it).
    """
    pyproject = URDF_DIR.parents[1] / "pyproject.toml"
    try:
        ours = 'name = "par4_pino"' in pyproject.read_text(encoding="utf-8")
    except OSError:
        ours = False
    if not ours:
        raise OutputError(
            URDF_DIR,
            "it is inside the installed package, not a source checkout: give an output "
            "directory (par4 urdf OUTDIR, or --out DIR)",
        )
    return URDF_DIR


def write_urdf(
    params: RobotParameters | None = None, directory: str | Path | None = None
) -> list[Path]:
    """Write both URDF variants and the sidecar, each atomically.

    Args:
        params: the robot; the default robot if None.
        directory: where to write (created if missing); None: both committed copies of a
            source checkout (:func:`source_checkout_dir` and :data:`TOP_URDF_DIR`).

    Returns:
        The paths written.

    Raises:
        OutputError: ``directory`` is None and the package is installed, or a file cannot be
            written.
    """
    params = load_robot() if params is None else params
    if directory is None:  # both committed copies: the package's and the top-level one
        outs = [source_checkout_dir(), output_dir(TOP_URDF_DIR)]
    else:
        outs = [output_dir(directory)]
    files = generated_files(params).items()
    return [atomic_write_text(out / f, text) for out in outs for f, text in files]


def stale_files(
    params: RobotParameters | None = None, directory: str | Path | None = None
) -> list[str]:
    """Names of the generated files that are missing or differ from a fresh generation.

    Args:
        params: the robot; the default robot if None.
        directory: the directory to check; the shipped :data:`URDF_DIR` if None.
    """
    params = load_robot() if params is None else params
    out = URDF_DIR if directory is None else Path(directory)
    stale = []
    for fname, text in generated_files(params).items():
        p = out / fname
        if not p.is_file() or p.read_text(encoding="utf-8") != text:
            stale.append(fname)
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate the committed URDF files (``--check``: exit 1 if they are out of date).

    Without ``--out`` it writes the committed files of a source checkout and refuses to
    write into an installed package (one line on stderr, exit 1).
    """
    ap = argparse.ArgumentParser(
        prog="python -m par4_pino.complete.urdf", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--robot", help="robot parameter file (TOML); the default robot if omitted")
    ap.add_argument(
        "--out", help="output directory (default: par4_pino/urdf/ of a source checkout)"
    )
    ap.add_argument("--check", action="store_true", help="only check the files are in sync")
    args = ap.parse_args(argv)
    try:
        params = load_robot(args.robot)
        if args.check:
            stale = stale_files(params, args.out)
            if args.out is None and TOP_URDF_DIR.is_dir():  # a checkout's top-level copy too
                stale += [f"urdf/{f}" for f in stale_files(params, TOP_URDF_DIR)]
            if stale:
                sys.stderr.write(f"{ap.prog}: out of date: {', '.join(stale)}\n")
                return 1
            return 0
        for p in write_urdf(params, args.out):
            sys.stdout.write(f"{p}\n")
    except Par4Error as exc:
        sys.stderr.write(f"{ap.prog}: error: {exc}\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
