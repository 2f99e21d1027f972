"""``par4 trajectory``, ``par4 feedforward``, ``par4 codegen``: the cycle, τ_d, the C library."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from par4_pino._io import atomic_open
from par4_pino.cli._core import (
    Context,
    UsageError,
    add_json,
    add_model,
    command,
    dump_json,
    finite_float,
    output_directory,
    resolve_model,
    write_csv,
)
from par4_pino.trajectory import PickAndPlaceSpec
from par4_pino.trajectory.files import CSV_HEADER


def trajectory_header() -> list[str]:
    """CSV header of ``par4 trajectory``: t, χ, χ̇, χ̈, θ, θ̇, θ̈, each with its unit
    (:data:`par4_pino.trajectory.files.CSV_HEADER`, which ``Trajectory.from_csv`` reads)."""
    return list(CSV_HEADER)


FEEDFORWARD_HEADER = ["t [s]"] + [f"tau{k} [N m]" for k in range(1, 5)]


def _spec_arguments(p: argparse.ArgumentParser) -> None:
    d = PickAndPlaceSpec()
    g = p.add_argument_group("trajectory (default: the paper's cycle)")
    for name, doc in (("start", "start point"), ("end", "end point")):
        g.add_argument(
            f"--{name}",
            nargs=3,
            type=finite_float,
            metavar=("X", "Y", "Z"),
            help=f"{doc} of the lower sub-platform's centre [m] (default {getattr(d, name)})",
        )
    for name, unit, doc in (
        ("lift", "m", "height of the bump at mid-cycle"),
        ("rotation", "rad", "end-effector rotation over the cycle"),
        ("phi0", "rad", "end-effector angle at t = 0"),
        ("duration", "s", "cycle time T"),
        ("dt", "s", "sample time"),
    ):
        g.add_argument(
            f"--{name}",
            type=finite_float,
            metavar=name.upper(),
            help=f"{doc} [{unit}] (default {getattr(d, name):g})",
        )
    p.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of stdout")
    add_json(p)


def trajectory_file(robot: Any, path: str) -> Any:
    """The :class:`~par4_pino.trajectory.Trajectory` of a CSV (``--trajectory FILE``),
    checked against ``robot``: at its first, middle and last samples the file's θ must be
    the inverse kinematics of its χ (forward kinematics of θ within 1e-6 m or rad of χ).

    Raises:
        InputFileNotFoundError, TrajectoryFileError: naming the file, line and column.
    """
    from par4_pino.errors import Par4Error, TrajectoryFileError
    from par4_pino.trajectory import Trajectory

    tr = Trajectory.from_csv(path)
    for k in sorted({0, len(tr) // 2, len(tr) - 1}):
        try:
            chi = robot.forward_kinematics(tr.theta[k], guess=tr.chi[k])
        except Par4Error as exc:
            raise TrajectoryFileError(path, f"theta of this sample: {exc}", row=k + 2) from None
        gap = float(np.max(np.abs(chi - tr.chi[k])))
        if not gap <= 1e-6:
            raise TrajectoryFileError(
                path,
                f"theta and chi disagree by {gap:.3g} (m or rad) for robot "
                f"{robot.params.name!r}: not this robot's trajectory",
                row=k + 2,
            )
    return tr


def check_no_spec_options(args: argparse.Namespace, names=None) -> None:
    """Refuse the cycle's options beside ``--trajectory FILE`` (a usage error)."""
    names = names or ("start", "end", "lift", "rotation", "phi0", "duration", "dt")
    given = [n for n in names if getattr(args, n, None) is not None]
    if getattr(args, "trajectory", None) and given:
        flags = ", ".join(f"--{n.replace('_', '-')}" for n in given)
        raise UsageError(f"--trajectory FILE replaces the cycle's options; drop {flags}")


def spec_from_args(args: argparse.Namespace) -> PickAndPlaceSpec:
    """The :class:`PickAndPlaceSpec` of the options given (defaults for the others)."""
    names = ("start", "end", "lift", "rotation", "phi0", "duration", "dt")
    given = {n: getattr(args, n) for n in names if getattr(args, n) is not None}
    try:
        return PickAndPlaceSpec(**given)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


@contextmanager
def _output(path: str | None, stdout: IO[str]) -> Iterator[IO[str]]:
    """stdout, or ``path`` opened atomically (before the work starts, so a bad path fails
    at once and a failed computation leaves nothing behind)."""
    if path is None:
        yield stdout
    else:
        with atomic_open(path, "w", newline="") as fh:
            yield fh


def _write_samples(args, ctx: Context, compute) -> Any:
    """Write one sampled quantity as CSV or JSON, to stdout or ``--out`` (opened first).

    ``compute()`` returns (trajectory, CSV header, CSV columns, JSON data, result)."""
    with _output(args.out, ctx.stdout) as out:
        tr, header, columns, data, result = compute()
        if args.json:
            dump_json({"robot": ctx.robot_info(), **data}, out, compact=True)
        else:
            write_csv(out, header, columns, time_step=tr.dt)
    if args.out is not None:
        ctx.note(f"wrote {len(tr)} samples to {args.out}")
    return result


@command("trajectory", _spec_arguments)
def trajectory(args: argparse.Namespace, ctx: Context) -> int:
    """The sampled pick-and-place cycle (t, chi, dchi, ddchi, theta, dtheta, ddtheta).

    The pick-and-place cycle sampled at DT, in task space (chi = x, y, z, phi and its
    derivatives) and joint space (theta and its derivatives), as CSV with a header row (units
    in brackets) or as JSON.
    """
    spec = spec_from_args(args)

    def compute():
        tr = ctx.robot.trajectory(spec)
        data = tr.to_dict()
        data.pop("jerk")
        data["units"] = {
            "t": "s",
            "chi": "m, m, m, rad",
            "dchi": "m/s, m/s, m/s, rad/s",
            "ddchi": "m/s^2, m/s^2, m/s^2, rad/s^2",
            "theta": "rad",
            "dtheta": "rad/s",
            "ddtheta": "rad/s^2",
        }
        cols = (tr.t, tr.chi, tr.dchi, tr.ddchi, tr.theta, tr.dtheta, tr.ddtheta)
        return tr, trajectory_header(), cols, data, None

    _write_samples(args, ctx, compute)
    return 0


def peak_torques(t: np.ndarray, tau: np.ndarray) -> dict[str, Any]:
    """Peak |τ| per joint [N m] and the time [s] of each peak."""
    k = np.argmax(np.abs(tau), axis=0)
    return {"peak_abs_tau": np.abs(tau)[k, range(tau.shape[1])], "peak_time": t[k]}


def _feedforward_arguments(p: argparse.ArgumentParser) -> None:
    _spec_arguments(p)
    p.add_argument(
        "--trajectory",
        metavar="FILE",
        help="the reference from a CSV in the columns of 'par4 trajectory' (or 'par4 plan'), "
        "instead of the cycle's options",
    )
    add_model(p, "the model of the feedforward (the exact closed chain: complete)", identified=True)


@command("feedforward", _feedforward_arguments)
def feedforward(args: argparse.Namespace, ctx: Context) -> int:
    """The feedforward torques tau_d along the cycle (eq 31).

    The offline feedforward torques tau_d = M theta_dd + C theta_d + G [N m] along the pick-
    and-place cycle (same options as 'par4 trajectory'), as CSV or JSON; the peak |tau| of each
    joint goes to stderr (or into the JSON). --model takes a model name or the
    identification.json of 'par4 identify' (the identified model).
    """
    check_no_spec_options(args)
    spec = None if args.trajectory else spec_from_args(args)
    model = resolve_model(ctx, args.model)  # a bad identification file fails before --out
    given = trajectory_file(ctx.robot, args.trajectory) if args.trajectory else None

    def compute():
        tr = given if given is not None else ctx.robot.trajectory(spec)
        tau = ctx.robot.feedforward(tr, model=model)
        peaks = peak_torques(tr.t, tau)
        data = {
            "spec": tr.to_dict()["spec"],
            **({"trajectory_file": args.trajectory} if args.trajectory else {}),
            "model": args.model,
            "t": tr.t,
            "tau": tau,
            **peaks,
            "units": {"t": "s", "tau": "N m", "peak_abs_tau": "N m", "peak_time": "s"},
        }
        return tr, FEEDFORWARD_HEADER, (tr.t, tau), data, peaks

    peaks = _write_samples(args, ctx, compute)
    if not args.json:
        items = ", ".join(
            f"{v:.4g} (t = {t:.4g} s)" for v, t in zip(peaks["peak_abs_tau"], peaks["peak_time"])
        )
        ctx.note(f"peak |tau| per joint [N m]: {items}")
    return 0


# ---------------------------------------------------------------------------------- codegen
def _library_name(text: str) -> str:
    """argparse type of ``--name``: a name :func:`check_library_name` accepts."""
    import argparse as _argparse

    from par4_pino.codegen.export import check_library_name

    try:
        return check_library_name(text)
    except ValueError as exc:
        raise _argparse.ArgumentTypeError(str(exc)) from None


def _codegen_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "outdir", metavar="OUTDIR", help="output directory (created when the export succeeds)"
    )
    p.add_argument(
        "--name",
        type=_library_name,
        default="par4_model",
        help="library name: C file stem and symbol prefix; a C identifier, not a C keyword, "
        "main or a C library name (default par4_model)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace files of OUTDIR that an earlier export did not write (Makefile, "
        "README.txt, build.sh, NAME.c, NAME.h)",
    )
    add_model(p, "the dynamics exported beside the kinematics")
    add_json(p)


def _codegen_plan(outdir: Path, name: str, force: bool) -> tuple[str | None, list[str]]:
    """(the earlier export's name, its files to remove) of OUTDIR, checked before any work:
    files of an earlier export are replaced or removed (its sources and build products);
    files of the same names not written by an export are refused without --force."""
    from par4_pino.codegen.export import build_products, export_files, exported_library

    if not outdir.is_dir():
        return None, []
    earlier = exported_library(outdir)
    if earlier is None:
        clash = [f for f in export_files(name) if (outdir / f).exists()]
        if clash and not force:
            raise UsageError(
                f"{outdir} holds {', '.join(clash)}, not of an earlier 'par4 codegen' export: "
                "pass --force to replace them"
            )
        return None, []
    ours = set(export_files(name))
    stale = [
        f
        for f in (*export_files(earlier), *build_products(earlier), *build_products(name))
        if f not in ours and (outdir / f).is_file()
    ]
    return earlier, sorted(set(stale))


@command("codegen", _codegen_arguments)
def codegen(args: argparse.Namespace, ctx: Context) -> int:
    """Write the model functions as a standalone C library.

    Write the robot's kinematic functions and those of one dynamic model (--model: the
    paper's simplified model, or the exact closed chain) as a standalone C library (NAME.c,
    NAME.h, build.sh, Makefile, README.txt) into OUTDIR. OUTDIR appears only when the export
    succeeds. Into an OUTDIR of an earlier export (its README.txt tells), the earlier files
    are replaced and those of the earlier library that the new one does not write (OLD.c,
    OLD.h, libOLD.so, libOLD.a, and the now outdated libNAME.so, libNAME.a) are removed, each
    named on stderr; files of those names that no export wrote are refused without --force.
    Other files in OUTDIR are left alone.
    """
    from par4_pino.codegen import export_c_library
    from par4_pino.codegen.export import export_files

    target = Path(args.outdir).expanduser()
    earlier, stale = _codegen_plan(target, args.name, args.force)
    functions = ctx.robot.symbolic_functions(args.model)
    with output_directory(target) as (stage, final):
        export_c_library(functions, stage, name=args.name)
        files = [final(stage / n) for n in export_files(args.name)]
        sizes = [(stage / n).stat().st_size for n in export_files(args.name)]
    for f in stale:
        (target / f).unlink(missing_ok=True)
    if earlier is not None:
        removed = f"; removed {', '.join(stale)}" if stale else ""
        ctx.note(f"replaced the earlier export {earlier!r} in {target}{removed}")
    outdir = target
    if args.json:
        dump_json(
            {
                "robot": ctx.robot_info(),
                "outdir": str(outdir),
                "name": args.name,
                "model": args.model,
                "functions": sorted(functions),
                "files": [{"path": str(f), "bytes": n} for f, n in zip(files, sizes)],
                "replaced_export": earlier,
                "removed": stale,
            },
            ctx.stdout,
        )
        return 0
    w = ctx.stdout.write
    w(f"wrote C library {args.name!r} ({len(functions)} functions) to {outdir}:\n")
    for f, n in zip(files, sizes):
        w(f"  {f.name:<20} {n:>10} bytes\n")
    w(f"functions: {', '.join(f'{args.name}_{f}' for f in sorted(functions))}\n")
    w(f"build it:  sh {Path(outdir) / 'build.sh'}\n")
    return 0
