"""``par4 info``, ``par4 ik``, ``par4 fk``: the robot, its versions, and its kinematics."""

from __future__ import annotations

import argparse
import importlib.metadata as metadata
import math
import platform
import re
import time
import warnings
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

from par4_pino._version import __version__
from par4_pino.cli._core import (
    Context,
    add_json,
    command,
    dump_json,
    emit,
    finite_float,
    fmt_num,
    fmt_vec,
)
from par4_pino.params import HOME_POSE

#: Unit of every parameter of :class:`par4_pino.params.RobotParameters`, by dotted name.
#: Angles are held in radians; the human form of ``par4 info`` shows them in degrees.
PARAMETER_UNITS: dict[str, str] = {
    "name": "",
    "base.joint_centres": "m",
    "base.alpha": "rad",
    "base.beta": "rad",
    "arms.inner_length": "m",
    "arms.inner_mass": "kg",
    "arms.inner_radius": "m",
    "arms.rod_length": "m",
    "arms.rod_mass": "kg",
    "arms.rod_spacing": "m",
    "arms.rod_radius": "m",
    "platform.attachment_radius": "m",
    "platform.attachment_angle": "rad",
    "platform.limb_platform": "",
    "platform.screw_lead": "m/rev",
    "platform.height_offset": "m",
    "platform.upper_mass": "kg",
    "platform.lower_mass": "kg",
    "platform.disc_radius": "m",
    "platform.shaft_mass": "kg",
    "platform.shaft_inertia": "kg m^2",
    "platform.shaft_length": "m",
    "gravity": "m/s^2",
    "actuators.peak_torque": "N m",
    "actuators.continuous_torque": "N m",
    "actuators.max_speed": "rad/s",
    "actuators.knee_speed": "rad/s",
    "actuators.gear_ratio": "",
    "actuators.rotor_inertia": "kg m^2",
    "payload.mass": "kg",
    "payload.inertia_zz": "kg m^2",
    "interference.min_gap": "m",
    "interference.screw_travel": "m",
}

#: Optional extras whose packages ``par4 info`` reports too.
_REPORTED_EXTRAS = ("distributed", "optim")


def parameter_table(params: Any) -> list[dict[str, Any]]:
    """Every parameter as ``{"name", "value", "unit"}`` (SI, radians), in declaration order."""
    rows: list[dict[str, Any]] = []

    def walk(obj: Any, prefix: str) -> None:
        for f in fields(obj):
            if f.name == "source":
                continue
            value = getattr(obj, f.name)
            name = f"{prefix}{f.name}"
            if is_dataclass(value):
                walk(value, f"{name}.")
            else:
                rows.append({"name": name, "value": value, "unit": PARAMETER_UNITS.get(name)})

    walk(params, "")
    if getattr(params, "interference", False) is None:  # the defaults, derived: show them
        rows = [r for r in rows if r["name"] != "interference"]
        for name, value in zip(("min_gap", "screw_travel"), params.gap_limits):
            key = f"interference.{name}"
            rows.append({"name": key, "value": value, "unit": PARAMETER_UNITS[key]})
    return rows


def dependency_versions() -> dict[str, str | None]:
    """Versions of Python, par4_pino and its dependencies (None: not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version(), "par4_pino": __version__}
    try:
        requirements = metadata.requires("par4_pino") or []
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        requirements = []
    for req in requirements:
        extra = re.search(r"extra\s*==\s*['\"]([^'\"]+)['\"]", req)
        if extra and extra.group(1) not in _REPORTED_EXTRAS:
            continue
        dist = re.match(r"[A-Za-z0-9._-]+", req).group(0)
        if dist in out:
            continue
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def compiled_model_status(ctx: Context) -> dict[str, Any]:
    """Load (or compile) the robot's model library; say which, where, and how long it took."""
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lib = ctx.robot.library
    seconds = time.perf_counter() - t0
    status: dict[str, Any] = {
        "compiled": bool(lib.compiled),
        "name": lib.name,
        "path": None if lib.path is None else str(lib.path),
        "seconds": seconds,
        "action": "symbolic (CasADi VM)",
        "reason": "; ".join(str(w.message) for w in caught) or None,
        "functions": len(lib),
    }
    if lib.compiled:
        status["action"] = lib.origin  # compiled now, loaded from cache, or built by another
    return status


def check_value(ctx: Context) -> dict[str, Any]:
    """IK at the home pose χ = (x, y, z, φ) [m, m, m, rad]: θ in radians and degrees."""
    theta = ctx.robot.inverse_kinematics(np.array(HOME_POSE))
    return {"chi": list(HOME_POSE), "theta": theta, "theta_deg": np.degrees(theta)}


def _format_value(value: Any, unit: str | None) -> str:
    if isinstance(value, str):
        return value
    if value is None:
        return "none"
    if unit == "rad":
        value, unit = np.degrees(np.asarray(value, dtype=float)).tolist(), "deg"
    return f"{_nested(value)} {unit}".rstrip()


def _nested(value: Any) -> str:
    if isinstance(value, tuple | list):
        return "(" + ", ".join(_nested(v) for v in value) + ")"
    if isinstance(value, str):
        return value
    return f"{float(value):.6g}"


@command("info", add_json)
def info(args: argparse.Namespace, ctx: Context) -> int:
    """The robot's parameters, versions, compiled model and check value.

    Print the robot's parameters, versions, the compiled model's status and IK check.
    """
    params = ctx.robot.params
    report = {
        "robot": ctx.robot_info(),
        "parameters": parameter_table(params),
        "versions": dependency_versions(),
        "model": compiled_model_status(ctx),
        "check": check_value(ctx),
    }

    def text():
        yield f"robot        {params.name}"
        yield f"source       {params.source}"
        yield f"fingerprint  {report['robot']['fingerprint']}"
        yield "\nparameters"
        for row in report["parameters"]:
            yield f"  {row['name']:<28} {_format_value(row['value'], row['unit'])}"
        yield "\nversions"
        for dist, version in report["versions"].items():
            yield f"  {dist:<12} {version or 'not installed'}"
        m = report["model"]
        yield "\ncompiled model"
        yield f"  status       {m['action']} in {m['seconds']:.3f} s ({m['functions']} functions)"
        if m["path"]:
            yield f"  path         {m['path']}"
        if m["reason"]:
            yield f"  reason       {m['reason']}"
        c = report["check"]
        yield f"\ncheck value: IK at chi = {fmt_vec(c['chi'], 'g')} [m, m, m, rad]"
        yield f"  theta = {fmt_vec(c['theta_deg'], '.2f')} deg"

    return emit(ctx, args.json, report, text)


# ---------------------------------------------------------------------------------- ik / fk
def _pose_arguments(p: argparse.ArgumentParser) -> None:
    for name, unit in (("X", "m"), ("Y", "m"), ("Z", "m"), ("PHI", "rad")):
        p.add_argument(name, type=finite_float, help=f"{name.lower()} [{unit}]")
    p.add_argument("--degrees", action="store_true", help="PHI is given in degrees")
    add_json(p)


def ik_report(ctx: Context, chi: np.ndarray) -> dict[str, Any]:
    """θ, joint points and singularity measures at pose χ (raises WorkspaceError)."""
    robot = ctx.robot
    theta = robot.inverse_kinematics(chi)
    points = robot.joint_positions(chi, theta)
    s = robot.singularity(theta, chi)
    limit = robot.singularity_limit
    return {
        "robot": ctx.robot_info(),
        "chi": chi,
        "theta": theta,
        "theta_deg": np.degrees(theta),
        "joints": {"A": points.a, "B": points.b, "C": points.c},
        "singularity": {
            "cond_chi": float(s.cond_chi),
            "cond_theta": float(s.cond_theta),
            "w": s.w,
            "limit": limit,
            "singular": not (s.cond_chi <= limit and s.cond_theta <= limit),
        },
        "units": {"chi": "m, m, m, rad", "theta": "rad", "theta_deg": "deg", "joints": "m"},
    }


@command("ik", _pose_arguments)
def ik(args: argparse.Namespace, ctx: Context) -> int:
    """Inverse kinematics: joint angles theta of a pose (x, y, z, phi).

    Inverse kinematics (elbow-out branch) of the pose chi = (X, Y, Z, PHI) [m, m, m, rad]:
    joint angles, joint points A_i, B_i, C_i, singularity measures.
    """
    phi = math.radians(args.PHI) if args.degrees else args.PHI
    chi = np.array([args.X, args.Y, args.Z, phi])
    r = ik_report(ctx, chi)

    def text():
        yield f"chi   = {fmt_vec(chi, '.6g')} [m, m, m, rad]"
        yield f"theta = {fmt_vec(r['theta'], '.9f')} rad"
        yield f"      = {fmt_vec(r['theta_deg'], '.4f')} deg"
        yield (
            "joint points [m]   A_i (actuated joint)         B_i (elbow)                  "
            "C_i (platform)"
        )
        for k in range(len(r["theta"])):
            a, b, c = (r["joints"][key][k] for key in "ABC")
            points = "  ".join(fmt_vec(v, "8.5f") for v in (a, b, c))
            yield f"  limb {k + 1}  {points}"
        s = r["singularity"]
        flag = "  NEAR SINGULAR" if s["singular"] else ""
        cond = {k: fmt_num(s[k], ".4g", "unbounded (singular)") for k in ("cond_chi", "cond_theta")}
        yield (
            f"singularity: cond(J_chi) = {cond['cond_chi']}, "
            f"cond(J_theta) = {cond['cond_theta']} (limit {s['limit']:.3g}){flag}"
        )
        yield f"  w = {fmt_vec(s['w'], '.4f')}"

    return emit(ctx, args.json, r, text)


def _fk_arguments(p: argparse.ArgumentParser) -> None:
    for k in range(1, 5):
        p.add_argument(f"T{k}", type=finite_float, help=f"theta_{k} [rad]")
    p.add_argument(
        "--guess",
        nargs=4,
        type=finite_float,
        metavar=("X", "Y", "Z", "PHI"),
        help="initial pose for Newton's method [m, m, m, rad] (default: a built-in guess)",
    )
    p.add_argument("--degrees", action="store_true", help="T1..T4 (and the guess's PHI) in deg")
    add_json(p)


@command("fk", _fk_arguments)
def fk(args: argparse.Namespace, ctx: Context) -> int:
    """Forward kinematics: the pose (x, y, z, phi) of joint angles theta.

    Forward kinematics by Newton's method: the pose chi = (x, y, z, phi) [m, m, m, rad] of the
    joint angles T1..T4 [rad], its residual (the largest rod-length error of eq 1) and its
    assembly mode; a pose outside the working mode is an error.
    """
    theta = np.array([args.T1, args.T2, args.T3, args.T4])
    guess = None if args.guess is None else np.array(args.guess)
    if args.degrees:
        theta = np.radians(theta)
        if guess is not None:
            guess[3] = math.radians(guess[3])
    from par4_pino.kinematics import describe_mode

    robot = ctx.robot
    chi = robot.forward_kinematics(theta, guess=guess)
    residual = float(robot.rod_residual(chi, theta))
    mode = robot.assembly_mode(chi)
    detail = describe_mode(robot.params, chi)
    if args.json:
        dump_json(
            {
                "robot": ctx.robot_info(),
                "theta": theta,
                "chi": chi,
                "guess": guess,
                "residual": residual,
                "assembly_mode": mode,
                "assembly_mode_detail": detail,
                "units": {"theta": "rad", "chi": "m, m, m, rad", "residual": "m"},
            },
            ctx.stdout,
        )
        return 0
    w = ctx.stdout.write
    w(f"theta = {fmt_vec(theta, '.9f')} rad\n")
    w(f"chi   = {fmt_vec(chi, '.9f')} [m, m, m, rad]\n")
    w(f"phi   = {math.degrees(chi[3]):.6f} deg\n")
    w(f"residual = {residual:.3g} m (largest rod-length error of eq 1)\n")
    w(f"assembly mode: {mode}: {detail}\n")
    return 0
