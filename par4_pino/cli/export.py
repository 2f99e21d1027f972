"""``par4 urdf``, ``par4 mjcf``: the robot's files for other tools (Pinocchio, yourdfpy, ROS
tools, MuJoCo).

Both read only the parameter file (``--robot``, ``--payload``): no model is compiled.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from par4_pino.cli._core import Context, command, finite_float, output_directory


def _params(ctx: Context):
    return ctx.parameters()  # --robot, with --payload applied


def _report(ctx: Context, what: str, paths: list[Path], sizes: list[int] | None = None) -> None:
    ctx.stdout.write(f"wrote {what}:\n")
    for p, n in zip(paths, sizes or [p.stat().st_size for p in paths]):
        ctx.stdout.write(f"  {p}  ({n} bytes)\n")


def _urdf_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "outdir", metavar="OUTDIR", help="output directory (created when the command succeeds)"
    )


@command("urdf", _urdf_arguments)
def urdf(args: argparse.Namespace, ctx: Context) -> int:
    """Write the robot's URDF files and closures sidecar.

    Write the open-chain URDF of the robot (par4_pino.urdf: solid bodies; par4_pino_lumped.urdf:
    the simplified model's mass distribution) and the sidecar par4_pino.closures.json (the eight
    point closures, the actuated joints, the helical pair) into OUTDIR, for --robot or the
    default robot. OUTDIR appears only when every file is written; in an existing OUTDIR the
    files of these names are replaced atomically, others left alone.
    """
    from par4_pino.complete.urdf import write_urdf

    params = _params(ctx)
    with output_directory(args.outdir) as (stage, final):
        staged = write_urdf(params, stage)
        sizes = [p.stat().st_size for p in staged]
    _report(ctx, "the URDF files", [final(p) for p in staged], sizes)
    return 0


def _mjcf_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.complete.mjcf import HOME_CHI

    p.add_argument("out_file", metavar="FILE", help="the MJCF file to write (e.g. par4_pino.xml)")
    p.add_argument(
        "--home",
        nargs=4,
        type=finite_float,
        metavar=("X", "Y", "Z", "PHI"),
        default=HOME_CHI,
        help="pose of the assembled keyframe 'home' [m, m, m, rad]",
    )


@command("mjcf", _mjcf_arguments)
def mjcf(args: argparse.Namespace, ctx: Context) -> int:
    """Write the robot as a MuJoCo model (MJCF).

    Write the robot as a MuJoCo model: the URDF's bodies and inertias, the eight loop closures
    as <connect> equalities, the helical pair as a joint equality (polycoef), motors on
    theta1..theta4 (control = torque [N m], clipped to +-actuators.peak_torque by ctrlrange
    and forcerange), the reflected rotor inertia as joint armature, a payload body (--payload
    or the file's [payload]), options chosen for accuracy (RK4 at 1e-4 s, Newton solver,
    stiff equalities) and the keyframe 'home', assembled at --home.
    """
    from par4_pino.complete.mjcf import write_mjcf

    path = write_mjcf(args.out_file, _params(ctx), chi=args.home)
    _report(ctx, "the MuJoCo model", [path])
    return 0
