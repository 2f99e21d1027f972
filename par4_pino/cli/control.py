"""``par4 simulate`` and ``par4 optimize``: closed-loop runs and the bat-algorithm search."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from par4_pino._checks import check_finite
from par4_pino._io import output_lock
from par4_pino.cli._core import (
    Context,
    UsageError,
    add_backend,
    add_choice,
    add_json,
    add_model,
    add_objective,
    check_backend,
    command,
    emit,
    finite_float,
    resolve_model,
    usage_errors,
)


def _simulate_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.control import CONTROLLERS
    from par4_pino.simulation import ENGINES, PLANTS, SimulationSettings
    from par4_pino.trajectory import PickAndPlaceSpec

    s, spec = SimulationSettings(), PickAndPlaceSpec()
    add_choice(p, "--controller", "controller", CONTROLLERS, "tffpd", "the control law")
    add_choice(p, "--plant", "plant", PLANTS, "simplified", "the simulated robot")
    add_choice(p, "--engine", "engine", ENGINES, "reference", "the loop that runs it")
    add_model(
        p,
        "the model of the feedforward (TFPD, TFFPD) or of the online terms (CTC)",
        identified=True,
    )
    p.add_argument("--widths", metavar="FILE", help="fuzzy widths JSON (from par4 optimize)")
    gains = ", ".join(
        f"{n} {c.kp:g} {c.units[0]}" for n, c in CONTROLLERS.items() if hasattr(c, "kp")
    )
    p.add_argument(
        "--kp", type=finite_float, metavar="K", help=f"proportional gain (default {gains})"
    )
    kd = ", ".join(f"{n} {c.kd:g} {c.units[1]}" for n, c in CONTROLLERS.items() if hasattr(c, "kd"))
    p.add_argument("--kd", type=finite_float, metavar="K", help=f"derivative gain (default {kd})")
    p.add_argument(
        "--trajectory",
        metavar="FILE",
        help="the reference from a CSV in the columns of 'par4 trajectory' (or 'par4 plan'), "
        "instead of the paper's cycle (not with --duration)",
    )
    p.add_argument(
        "--duration",
        type=finite_float,
        metavar="S",
        help=f"cycle time T of the paper's cycle, one way pick to place [s] "
        f"(default {spec.duration:g}); not the simulated time (--sim-time)",
    )
    p.add_argument(
        "--cycles",
        type=int,
        default=1,
        metavar="N",
        help="traverse the cycle N times: back and forth, or repeated as is when the path "
        "returns to its start (default 1)",
    )
    p.add_argument(
        "--dwell",
        type=finite_float,
        default=0.0,
        metavar="S",
        help="rest at pick and place between cycles [s], a multiple of the sample time (default 0)",
    )
    p.add_argument(
        "--sim-time",
        type=finite_float,
        metavar="S",
        help="simulated time [s], at least the cycles' (and dwells') time; the reference "
        "holds at its end beyond it (default: the cycles' time)",
    )
    for flag, metavar, default, text in (
        ("--initial-error", "RAD", s.initial_offset, "θ(0) = θ_d(0) − this, every joint [rad]"),
        (
            "--torque-limit",
            "NM",
            s.torque_limit,
            "flat saturation of every joint [N m] (default: the robot's [actuators] peak "
            "torque, at its torque-speed envelope if a knee speed is set)",
        ),
        ("--uncertainty", "NM", s.uncertainty, "a of eq (50), f = a sin θ − a sin θ̇ [N m]; 0: off"),
    ):
        p.add_argument(flag, type=finite_float, metavar=metavar, default=default, help=text)
    p.add_argument("--out", metavar="FILE", help="save the result (.npz)")
    add_json(p)


def _reference(args: argparse.Namespace, ctx: Context, spec) -> Any:
    """The reference of ``par4 simulate``: the cycle (or ``--trajectory FILE``), repeated
    ``--cycles`` times with ``--dwell``, held until ``--sim-time``."""
    from par4_pino.cli.dynamics import trajectory_file
    from par4_pino.errors import TrajectoryError

    if args.trajectory:
        tr = trajectory_file(ctx.robot, args.trajectory)
    else:
        tr = ctx.robot.trajectory(spec)
    try:
        tr = tr.repeated(args.cycles, dwell=args.dwell)
        if args.sim_time is not None:
            tr = tr.held(args.sim_time)
    except TrajectoryError as exc:
        raise UsageError(str(exc)) from None
    return tr


@command("simulate", _simulate_arguments)
def simulate_command(args: argparse.Namespace, ctx: Context) -> int:
    """One closed-loop run (paper §V) and its metrics."""
    from par4_pino.optimisation.widths import load_widths
    from par4_pino.simulation import SimulationSettings, simulate
    from par4_pino.trajectory import PickAndPlaceSpec

    options = {k: getattr(args, k) for k in ("kp", "kd") if getattr(args, k) is not None}
    options["model"] = resolve_model(ctx, args.model)
    with usage_errors():
        settings = SimulationSettings(
            torque_limit=args.torque_limit,
            initial_offset=args.initial_error,
            uncertainty=args.uncertainty,
        )
        if args.trajectory and args.duration is not None:
            raise UsageError("--trajectory FILE gives the cycle; drop --duration")
        spec = PickAndPlaceSpec(**({} if args.duration is None else {"duration": args.duration}))
        if args.cycles < 1:
            raise UsageError(f"--cycles must be a positive integer, got {args.cycles}")
        if args.dwell < 0:
            raise UsageError(f"--dwell must be non-negative [s], got {args.dwell:g}")
        if args.sim_time is not None and not args.sim_time > 0:
            raise UsageError(f"--sim-time must be positive [s], got {args.sim_time:g}")
    widths = None
    if args.widths:
        if args.controller != "tffpd":
            raise UsageError("--widths applies to --controller tffpd only")
        widths = load_widths(args.widths)
    if args.out:
        out = Path(args.out)
        if not out.parent.is_dir():
            raise OSError(f"cannot write {out}: directory {out.parent} does not exist")
    trajectory = _reference(args, ctx, spec)
    result = simulate(
        args.controller,
        args.plant,
        widths=widths,
        robot=ctx.robot,
        trajectory=trajectory,
        settings=settings,
        engine=args.engine,
        **options,
    )
    for name in ("theta", "dtheta", "tau"):  # no NaN run reported or saved as a result
        check_finite(f"simulated {name}", getattr(result, name), inputs={"t": result.t})
    m = result.metrics()
    if args.out:
        result.save(args.out)
        ctx.note(f"saved {args.out}")
    data = {
        "controller": result.controller,
        "plant": result.plant,
        "metrics": m.to_dict(),
        "versions": result.versions,
    }

    rows = (
        ("mean error [1e-3 rad]", m.mean_error * 1e3, "8.3f"),
        ("mean |e| [1e-3 rad]", m.mean_abs_error * 1e3, "8.3f"),
        ("RMS [1e-3 rad]", m.rms_error * 1e3, "8.3f"),
        (f"max |e|, t>={m.settle_time:g} s [1e-3]", m.max_abs_error_after * 1e3, "8.3f"),
        ("convergence time [s]", m.convergence_time, "conv"),
        ("peak torque [N m]", m.peak_torque, "8.2f"),
        ("time saturated [s]", m.saturation_time, "8.4f"),
    )

    def text():
        yield f"{result.name}: {len(result.t)} samples, dt = {result.settings['dt']:g} s"
        for label, v, spec in rows:  # a figure that does not exist: "n/a", "not converged"
            missing = "not converged" if spec == "conv" else "     n/a"
            fmt = "8.4f" if spec == "conv" else spec
            items = (missing if not np.isfinite(x) else format(float(x), fmt) for x in v)
            yield f"{label:<29}({', '.join(items)})"
        for label, v in (
            ("EE position RMS [mm]", m.ee_rms_position_mm),
            (f"EE max |dp| t>={m.settle_time:g}s [mm]", m.ee_max_position_mm_after),
            ("EE rotation RMS [mrad]", m.ee_rms_rotation_mrad),
            (f"EE max |dphi| t>={m.settle_time:g}s [mrad]", m.ee_max_rotation_mrad_after),
        ):
            yield f"{label:<29}{'     n/a' if v is None else format(v, '8.3f')}"
        cost = m.controller_us_per_step
        yield f"{'controller cost [us/step]':<29}{'     n/a' if cost is None else f'{cost:8.2f}'}"

    return emit(ctx, args.json, data, text)


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.optimisation.bat import DEFAULT_BATS, DEFAULT_ITERATIONS

    p.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS, help="BA iterations")
    p.add_argument("--bats", type=int, default=DEFAULT_BATS, help="population size")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    add_backend(p)
    add_objective(p)
    add_choice(p, "--plant", "plant", ("simplified", "complete"), "simplified", "where bats fly")
    add_model(p, "the model of TFFPD's offline feedforward")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--overwrite", action="store_true", help="discard an existing checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", metavar="FILE", required=True, help="widths JSON to write")


@command("optimize", _optimize_arguments)
def optimize_command(args: argparse.Namespace, ctx: Context) -> int:
    """Bat-algorithm search of the 21 fuzzy widths (BA-TFFPD, §IV-C)."""
    from par4_pino.optimisation.bat import check_budget
    from par4_pino.optimisation.objective import WidthsObjective

    check_backend(args)
    with usage_errors():
        check_budget(bats=args.bats, iterations=args.iterations, seed=args.seed)
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite contradict each other")
    out = Path(args.out)
    if not out.parent.is_dir():
        raise OSError(f"cannot write {out}: directory {out.parent} does not exist")
    objective = WidthsObjective(
        args.objective, robot=ctx.robot.params, plant=args.plant, model=args.model
    )
    checkpoint = out.with_suffix(".checkpoint.npz")
    # one run per output: a second one writing the same widths or checkpoint is refused
    with output_lock(out), output_lock(checkpoint):
        return _optimize(args, ctx, objective, out, checkpoint)


def _optimize(args, ctx: Context, objective, out: Path, checkpoint: Path) -> int:
    """``par4 optimize`` once it holds the locks of its output and checkpoint."""
    from par4_pino.optimisation.checkpoint import CheckpointError, read_checkpoint
    from par4_pino.optimisation.widths import optimize_widths, save_widths

    resume = args.resume
    finished = False
    if checkpoint.exists() and not (args.resume or args.overwrite):
        done = read_checkpoint(checkpoint).meta.get("iteration")
        if done != args.iterations:
            raise UsageError(
                f"{checkpoint} exists (an interrupted run, {done} of {args.iterations} "
                "iterations): pass --resume to continue it or --overwrite to start again"
            )
        resume = finished = True  # a finished run: its result, if it is this run's
    run = {
        "iterations": args.iterations,
        "bats": args.bats,
        "seed": args.seed,
        "backend": args.backend,
        "scheduler": args.scheduler,
        "workers": args.workers,
        "objective": objective,
        "checkpoint": checkpoint,
        "progress": not args.no_progress,
    }
    try:
        result = optimize_widths(resume=resume, overwrite=args.overwrite, **run)
    except CheckpointError as exc:
        if not finished:
            raise
        raise UsageError(f"{exc}: pass --overwrite to replace it") from None
    if finished:
        ctx.note(f"already complete: {checkpoint} holds all {args.iterations} iterations")
    save_widths(result, out, objective)
    ctx.note(
        f"wrote {out} (objective {result.f:.6g}, {result.n_evaluations} evaluations, "
        f"{result.wall_time:.1f} s)"
    )
    return 0
