"""``par4 plan``: the shortest cycle within the actuator limits (issue 20)."""

from __future__ import annotations

import argparse
import importlib.util
import math
from pathlib import Path

from par4_pino.cli._core import (
    Context,
    UsageError,
    add_choice,
    add_json,
    command,
    dump_json,
    finite_float,
    output_directory,
    write_csv,
)
from par4_pino.cli.dynamics import trajectory_header

#: Methods of ``par4 plan`` (``par4_pino.planning.METHODS``, named here so --help needs no
#: planning import).
METHODS = ("scaled", "topp", "topp-ipopt", "ocp")


def _margin(text: str) -> float:
    v = finite_float(text)
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text!r}")
    return v


def _grid(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    from par4_pino.planning.result import MAX_GRID

    if v < 4:
        raise argparse.ArgumentTypeError(f"must be at least 4, got {v}")
    if v > MAX_GRID:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_GRID} (MAX_GRID), got {v}")
    return v


def _seconds(text: str) -> float:
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 seconds, got {text!r}")
    return v


def _dt(text: str) -> float:
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return v


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--cycle",
        default="paper",
        metavar="paper|adept|FILE",
        help="the path: the paper's cycle one way, the Adept cycle (round trip), or a "
        "waypoint CSV with columns t, x, y, z, phi (default paper)",
    )
    add_choice(p, "--method", "method", METHODS, "topp", "the planner")
    add_choice(
        p,
        "--model",
        "model",
        ("simplified", "lumped", "complete"),
        "complete",
        "the dynamic model of the torque limits (default complete: the exact closed chain)",
    )
    p.add_argument(
        "--margin", type=_margin, default=1.0, help="fraction of every limit used (default 1)"
    )
    p.add_argument(
        "--grid", type=_grid, default=500, help="grid intervals of the path (default 500)"
    )
    p.add_argument(
        "--dwell", type=_seconds, default=0.0, help="rest at pick and place [s] (default 0)"
    )
    p.add_argument(
        "--dt", type=_dt, default=1e-4, help="sample time of trajectory.csv [s] (default 1e-4)"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="directory for trajectory.csv and summary.json (created if missing)",
    )
    add_json(p)


@command("plan", _arguments)
def plan(args: argparse.Namespace, ctx: Context) -> int:
    """The shortest cycle within the actuator limits (trajectory.csv, summary.json).

    Time a path (--cycle) as fast as the actuators allow (peak torque, joint speed, the
    torque-speed envelope of the robot's [actuators], times --margin), computed with the
    exact closed-chain model by default: the paper's 4-5-6-7 law scaled in time (scaled),
    time-optimal on the fixed path by TOPP-RA (topp) or by our convex program solved by
    IPOPT (topp-ipopt), or free-path optimal control (ocp). Writes DIR/trajectory.csv (the
    columns and units of 'par4 trajectory', sampled at --dt) and DIR/summary.json (cycle
    time, picks/min = 60/T, binding constraints, solve time, settings), each atomically.
    """
    cycle = args.cycle
    if cycle.lower() not in ("paper", "adept") and not Path(cycle).is_file():
        raise UsageError(f"--cycle: not paper, adept or an existing CSV file: {cycle!r}")
    if args.method == "ocp" and importlib.util.find_spec("par4_pino.planning.ocp") is None:
        raise UsageError("--method ocp: the OCP (par4_pino/planning/ocp.py) is not installed")
    from par4_pino.planning import check_path, make_path

    robot = ctx.robot
    path = make_path(cycle, dwell=args.dwell)  # a bad waypoint file fails before any work
    check_path(robot, path)  # and a path the robot cannot follow
    with output_directory(args.out) as (stage, final):  # DIR appears only on success
        return _plan(args, ctx, robot, cycle, path, stage, final)


def _plan(args, ctx: Context, robot, cycle: str, path, stage: Path, final) -> int:
    """``par4 plan`` once its path is read and its output directory is staged."""
    ctx.note(f"planning the {cycle} cycle by {args.method} on the {args.model} model ...")
    res = robot.plan(
        path,
        args.method,
        model=args.model,
        margin=args.margin,
        grid=args.grid,
        dwell=args.dwell,
    )
    ctx.note(f"solved in {res.solve_time:.3g} s; sampling at dt = {args.dt:g} s ...")
    tr = res.sample(args.dt)
    summary = {
        "robot": ctx.robot_info(),
        "cycle": cycle,
        **res.summary(),
        "samples": len(tr),
        "dt": args.dt,
    }
    with open(stage / "trajectory.csv", "w", newline="", encoding="utf-8") as fh:
        cols = (tr.t, tr.chi, tr.dchi, tr.ddchi, tr.theta, tr.dtheta, tr.ddtheta)
        write_csv(fh, trajectory_header(), cols, time_step=args.dt)
    with open(stage / "summary.json", "w", encoding="utf-8") as fh:
        dump_json(summary, fh)
    out = final(stage)
    if args.json:
        dump_json(summary, ctx.stdout)
    else:
        w = ctx.stdout.write
        T = res.cycle_time
        w(f"cycle time {T:.6g} s ({60 / T:.4g} picks/min) by {res.method} on {res.model}\n")
        for b in res.binding[:12]:
            w(
                f"  {'tool' if b['joint'] is None else 'joint ' + str(b['joint'])} "
                f"{b['limit']} ({b['sign']}) over s = "
                f"{b['s'][0]:.4g}..{b['s'][1]:.4g}, t = {b['t'][0]:.4g}..{b['t'][1]:.4g} s\n"
            )
        if len(res.binding) > 12:
            w(f"  ... {len(res.binding) - 12} more in summary.json\n")
        w(f"wrote {out / 'trajectory.csv'} ({len(tr)} samples) and {out / 'summary.json'}\n")
    return 0 if math.isfinite(res.cycle_time) else 1
