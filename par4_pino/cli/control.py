"""``par4 simulate`` and ``par4 optimize``: closed-loop runs and the bat-algorithm search."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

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
    fmt_num,
    fmt_vec,
    resolve_model,
    usage_errors,
)
from par4_pino.errors import OutputError


def _simulate_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.control import CONTROLLERS
    from par4_pino.kinematics import INITIAL_ERROR_CONVENTIONS
    from par4_pino.simulation import ENGINES, PLANTS, SimulationSettings
    from par4_pino.simulation.result import FORMATS
    from par4_pino.trajectory import PickAndPlaceSpec

    s, spec = SimulationSettings(), PickAndPlaceSpec()
    _add_config(p, "robot, controller, plant, gains, limits, trajectory")
    add_choice(p, "--controller", "controller", CONTROLLERS, None, "the control law (tffpd)")
    add_choice(
        p,
        "--plant",
        "plant",
        PLANTS,
        None,
        "the simulated robot (simplified); the first run of complete compiles it, once, for "
        "a few minutes",
    )
    add_choice(
        p,
        "--engine",
        "engine",
        (*ENGINES, "auto"),
        None,
        "the loop that runs it (auto, the default: the compiled loop if it is cached, else "
        "the reference)",
    )
    add_model(
        p,
        "the model of the feedforward (TFPD, TFFPD) or of the online terms (CTC) (simplified)",
        identified=True,
    )
    p.set_defaults(model=None)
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
        metavar="N",
        help="traverse the cycle N times: back and forth, or repeated as is when the path "
        "returns to its start (default 1)",
    )
    p.add_argument(
        "--dwell",
        type=finite_float,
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
    for flag, metavar, text in (
        (
            "--initial-error",
            "RAD",
            "initial error e0 [rad]: θ(0) = θ_d(0) − e0 in the sense of "
            f"--initial-error-convention ({s.initial_offset:g})",
        ),
        (
            "--torque-limit",
            "NM",
            "flat saturation of every joint [N m] (default: the robot's [actuators] peak "
            "torque, at its torque-speed envelope if a knee speed is set)",
        ),
        (
            "--uncertainty",
            "NM",
            f"a of eq (50), f = a sin θ − a sin θ̇ [N m]; 0: off ({s.uncertainty:g})",
        ),
    ):
        p.add_argument(flag, type=finite_float, metavar=metavar, help=text)
    p.add_argument(
        "--initial-error-convention",
        choices=tuple(INITIAL_ERROR_CONVENTIONS),
        help="physical (default, the paper's protocol): every elbow moves the same way, up "
        "for e0 > 0; coordinates: θ_i(0) = θ_d,i(0) − e0 on every joint coordinate",
    )
    p.add_argument(
        "--out",
        metavar="FILE",
        help="save the result, in the format of FILE's suffix: "
        + "; ".join(f"{k} {v}" for k, v in FORMATS.items())
        + "; the resolved run file goes beside it (FILE.settings.toml)",
    )
    add_json(p)


#: The defaults of ``par4 simulate`` for what neither the command line nor --config sets.
_SIMULATE_DEFAULTS = {
    "controller": "tffpd",
    "plant": "simplified",
    "engine": "auto",
    "model": "simplified",
    "cycles": 1,
    "dwell": 0.0,
}
_SPEC_FIELDS = ("start", "end", "lift", "rotation", "phi0", "duration", "dt")


def _resolve_simulate(args: argparse.Namespace, ctx: Context) -> dict:
    """The run's settings: the command line over --config over the library's defaults."""
    from par4_pino.cli.runconfig import load_run_config, merge
    from par4_pino.simulation import SimulationSettings
    from par4_pino.trajectory import PickAndPlaceSpec

    if args.config:
        config = load_run_config(args.config, "simulate")
        if config.get("robot") and args.robot is None:
            ctx.robot_file = Path(config["robot"])
        merge(args, config)
    for k, v in _SIMULATE_DEFAULTS.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    s, spec = SimulationSettings(), PickAndPlaceSpec()
    with usage_errors():
        settings = SimulationSettings(
            torque_limit=s.torque_limit if args.torque_limit is None else args.torque_limit,
            initial_offset=s.initial_offset if args.initial_error is None else args.initial_error,
            initial_error_convention=args.initial_error_convention or s.initial_error_convention,
            uncertainty=s.uncertainty if args.uncertainty is None else args.uncertainty,
        )
        if args.trajectory and args.duration is not None:
            raise UsageError("--trajectory FILE gives the cycle; drop --duration")
        given = {k: getattr(args, k, None) for k in _SPEC_FIELDS}
        spec = PickAndPlaceSpec(**{k: v for k, v in given.items() if v is not None})
        if args.cycles < 1:
            raise UsageError(f"--cycles must be a positive integer, got {args.cycles}")
        if args.dwell < 0:
            raise UsageError(f"--dwell must be non-negative [s], got {args.dwell:g}")
        if args.sim_time is not None and not args.sim_time > 0:
            raise UsageError(f"--sim-time must be positive [s], got {args.sim_time:g}")
    return {"settings": settings, "spec": spec}


def _run_settings(args, ctx: Context, result, spec, settings) -> dict:
    """What the run used, by argument name and in the units of the command line."""
    return {
        "robot": None if ctx.robot_file is None else str(ctx.robot_file.resolve()),
        "controller": args.controller,
        "plant": args.plant,
        "engine": args.engine,
        "model": str(Path(args.model).resolve()) if args.model.endswith(".json") else args.model,
        "widths": None if args.widths is None else str(Path(args.widths).resolve()),
        "trajectory": None if args.trajectory is None else str(Path(args.trajectory).resolve()),
        "duration": None if args.trajectory else spec.duration,
        "cycles": args.cycles,
        "dwell": args.dwell,
        "sim_time": args.sim_time,
        "initial_error": settings.initial_offset,
        "initial_error_convention": settings.initial_error_convention,
        "uncertainty": settings.uncertainty,
        "kp": result.controller.get("kp", [None])[0],
        "kd": result.controller.get("kd", [None])[0],
        "torque_limit": settings.torque_limit,  # None: the robot's [actuators]
        "start": list(spec.start),
        "end": list(spec.end),
        "lift": spec.lift,
        "rotation": spec.rotation,
        "phi0": spec.phi0,
        "dt": spec.dt,
    }


#: Units of the settings of :func:`_run_settings` and of the metrics, for ``--json``.
SIMULATE_UNITS = {
    "duration": "s",
    "dwell": "s",
    "sim_time": "s",
    "initial_error": "rad",
    "uncertainty": "N m",
    "kp": "N m/rad",
    "kd": "N m s/rad",
    "torque_limit": "N m",
    "start": "m",
    "end": "m",
    "lift": "m",
    "rotation": "rad",
    "phi0": "rad",
    "dt": "s",
    "mean_error": "rad",
    "mean_abs_error": "rad",
    "rms_error": "rad",
    "max_abs_error_after": "rad",
    "convergence_time": "s (null: not converged)",
    "peak_torque": "N m",
    "saturation_time": "s",
    "controller_us_per_step": "us (null: not measured, compiled engine)",
    "band": "rad",
    "settle_time": "s",
    "ee_rms_position_mm": "mm",
    "ee_max_position_mm_after": "mm",
    "ee_rms_rotation_mrad": "mrad",
    "ee_max_rotation_mrad_after": "mrad",
}


def _gain_units(controller: str) -> dict:
    """The units of the controller's kp and kd (CTC's are 1/s^2 and 1/s: it scales by M)."""
    from par4_pino.control import CONTROLLERS

    units = getattr(CONTROLLERS[controller], "units", None)
    return {} if units is None else {"kp": units[0], "kd": units[1]}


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
    """One closed-loop run (paper §V) and its metrics.

    The settings come from the options, then from --config RUN.toml, then from the paper's
    setting. A figure that does not exist is printed as "not converged" or "n/a" (null in
    the JSON), never as nan.
    """
    from par4_pino.optimisation.widths import load_widths
    from par4_pino.simulation import simulate
    from par4_pino.simulation.result import check_result_format

    resolved = _resolve_simulate(args, ctx)
    settings, spec = resolved["settings"], resolved["spec"]
    options = {k: getattr(args, k) for k in ("kp", "kd") if getattr(args, k) is not None}
    widths = None
    if args.widths:
        if args.controller != "tffpd":
            raise UsageError("--widths applies to --controller tffpd only")
    if args.out:
        out = Path(args.out)
        with usage_errors():
            check_result_format(out)  # before the run: a bad suffix loses no work
        if not out.parent.is_dir():
            raise OutputError(out, f"directory {out.parent} does not exist")
    if args.widths:
        widths = load_widths(args.widths)
    options["model"] = resolve_model(ctx, args.model)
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
    for name in ("mean_error", "mean_abs_error", "rms_error", "peak_torque", "saturation_time"):
        check_finite(f"metric {name}", getattr(m, name))  # figures that must exist
    run = _run_settings(args, ctx, result, spec, settings)
    if args.out:
        from par4_pino._io import atomic_together, atomic_write_text
        from par4_pino.cli.runconfig import dumps

        side = Path(f"{args.out}.settings.toml")
        with atomic_together():  # the result never without its run file
            result.save(args.out)
            header = f"the run of {args.out}: par4 simulate --config {side}"
            atomic_write_text(side, dumps(run, "simulate", header=header))
        ctx.note(f"saved {args.out} and its run file {side}")
    data = {
        "controller": result.controller,
        "plant": result.plant,
        "engine": args.engine,
        "settings": run,
        "samples": len(result.t),
        "metrics": m.to_dict(),
        "units": {**SIMULATE_UNITS, **_gain_units(args.controller)},
        "versions": result.versions,
    }

    rows = (
        ("mean error [1e-3 rad]", m.mean_error * 1e3, "8.3f", None),
        ("mean |e| [1e-3 rad]", m.mean_abs_error * 1e3, "8.3f", None),
        ("RMS [1e-3 rad]", m.rms_error * 1e3, "8.3f", None),
        (f"max |e|, t>={m.settle_time:g} s [1e-3 rad]", m.max_abs_error_after * 1e3, "8.3f", "n/a"),
        ("convergence time [s]", m.convergence_time, "8.4f", "not converged"),
        ("peak torque [N m]", m.peak_torque, "8.2f", None),
        ("time saturated [s]", m.saturation_time, "8.4f", None),
    )
    cost = m.controller_us_per_step

    ee = (
        ("EE position RMS [mm]", m.ee_rms_position_mm),
        (f"EE max |dp|, t>={m.settle_time:g} s [mm]", m.ee_max_position_mm_after),
        ("EE rotation RMS [mrad]", m.ee_rms_rotation_mrad),
        (f"EE max |dphi|, t>={m.settle_time:g} s [mrad]", m.ee_max_rotation_mrad_after),
    )
    limit = result.settings.get("torque_limit", settings.torque_limit)
    limit = fmt_vec(limit, "g", None) if isinstance(limit, list) else f"{limit:g}"
    cycle = f"T = {spec.duration:g} s" if not args.trajectory else f"reference {args.trajectory}"

    def text():
        yield (
            f"{result.name} ({args.engine} engine): {len(result.t)} samples, "
            f"{cycle}, {result.t[-1]:g} s simulated, dt = {result.settings['dt']:g} s, "
            f"torque limit {limit} N m, initial error {settings.initial_offset:g} rad "
            f"({settings.initial_error_convention})"
        )
        yield from (f"{label:<34}{fmt_vec(v, fs, missing)}" for label, v, fs, missing in rows)
        yield from (f"{label:<34}{fmt_num(v, '8.3f', 'n/a')}" for label, v in ee)
        shown = fmt_num(cost, "8.2f", "n/a (not measured by the compiled engine)")
        yield f"{'controller cost [us/step]':<34}{shown}"

    return emit(ctx, args.json, data, text)


def _add_config(p: argparse.ArgumentParser, contents: str) -> None:
    """The ``--config RUN.toml`` option of a command whose run file holds ``contents``."""
    p.add_argument(
        "--config",
        metavar="RUN.toml",
        help=f"a run file ({contents}...; see docs/cli.md): its settings, overridden by the "
        "options given here",
    )


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.optimisation.bat import DEFAULT_BATS, DEFAULT_ITERATIONS

    _add_config(p, "robot, plant, model, limits, trajectory, budget")
    p.add_argument("--iterations", type=int, help=f"BA iterations ({DEFAULT_ITERATIONS})")
    p.add_argument("--bats", type=int, help=f"population size ({DEFAULT_BATS})")
    p.add_argument("--seed", type=int, help="random seed (0)")
    add_backend(p)
    add_objective(p)
    add_choice(
        p,
        "--plant",
        "plant",
        ("simplified", "complete"),
        None,
        "where bats fly (simplified); the first run of complete compiles it, once, for a few "
        "minutes",
    )
    add_model(p, "the model of TFFPD's offline feedforward")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--overwrite", action="store_true", help="discard an existing checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--out",
        metavar="FILE",
        required=True,
        help="widths JSON to write; the resolved run file goes beside it (FILE.settings.toml)",
    )
    # None: not given, so that --config can set it (the defaults: _optimize_defaults)
    p.set_defaults(backend=None, objective=None, model=None)


#: Run-file key -> field of :class:`~par4_pino.simulation.SimulationSettings`.
_SETTING_FIELDS = {
    "torque_limit": "torque_limit",
    "initial_error": "initial_offset",
    "uncertainty": "uncertainty",
}


def _optimize_defaults() -> dict:
    from par4_pino.optimisation.bat import DEFAULT_BATS, DEFAULT_ITERATIONS
    from par4_pino.optimisation.objective import FORMS

    return {
        "iterations": DEFAULT_ITERATIONS,
        "bats": DEFAULT_BATS,
        "seed": 0,
        "backend": "batched",
        "objective": FORMS[0],
        "plant": "simplified",
        "model": "simplified",
    }


def _resolve_optimize(args: argparse.Namespace, ctx: Context) -> tuple[dict, dict]:
    """--config under the command line, then the defaults; (trajectory, settings) of the
    objective: only what the run file or the options set (the paper's setting otherwise)."""
    from par4_pino.cli.runconfig import load_run_config, merge

    config = load_run_config(args.config, "optimize") if args.config else {}
    if config.get("robot") and args.robot is None:
        ctx.robot_file = Path(config["robot"])
    merge(args, config)
    for k, v in _optimize_defaults().items():
        if getattr(args, k, None) is None:
            setattr(args, k, v)
    trajectory = {k: config[k] for k in _SPEC_FIELDS if k in config}
    settings = {field: config[k] for k, field in _SETTING_FIELDS.items() if k in config}
    return trajectory, settings


@command("optimize", _optimize_arguments)
def optimize_command(args: argparse.Namespace, ctx: Context) -> int:
    """Bat-algorithm search of the 21 fuzzy widths (BA-TFFPD, §IV-C)."""
    from par4_pino.optimisation.bat import check_budget
    from par4_pino.optimisation.objective import WidthsObjective

    trajectory, settings = _resolve_optimize(args, ctx)
    check_backend(args)
    with usage_errors():
        check_budget(bats=args.bats, iterations=args.iterations, seed=args.seed)
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite contradict each other")
    out = Path(args.out)
    if not out.parent.is_dir():
        raise OutputError(out, f"directory {out.parent} does not exist")
    objective = WidthsObjective(
        args.objective,
        robot=ctx.robot.params,
        plant=args.plant,
        model=args.model,
        trajectory=trajectory or None,
        settings=settings or None,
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
        "progress": not (args.no_progress or args.quiet),
    }
    try:
        result = optimize_widths(resume=resume, overwrite=args.overwrite, **run)
    except CheckpointError as exc:
        if not finished:
            raise
        raise UsageError(f"{exc}: pass --overwrite to replace it") from None
    if finished:
        ctx.note(f"already complete: {checkpoint} holds all {args.iterations} iterations")
    from par4_pino._io import atomic_together

    with atomic_together():  # the widths never without their run file
        save_widths(result, out, objective)
        _write_optimize_settings(args, ctx, objective, out)
    ctx.note(
        f"wrote {out} (objective {result.f:.6g}, {result.n_evaluations} evaluations, "
        f"{result.wall_time:.1f} s)"
    )
    return 0


def _write_optimize_settings(args, ctx: Context, objective, out: Path) -> Path:
    """The resolved run file of ``par4 optimize`` beside its widths (OUT.settings.toml)."""
    from par4_pino._io import atomic_write_text
    from par4_pino.cli.runconfig import dumps

    names = {field: k for k, field in _SETTING_FIELDS.items()}
    run = {
        "robot": None if ctx.robot_file is None else str(ctx.robot_file.resolve()),
        "plant": args.plant,
        "model": args.model,
        **{k: v for k, v in objective.trajectory.items()},
        **{names[k]: v for k, v in objective.settings.items() if k in names},
        "objective": args.objective,
        "iterations": args.iterations,
        "bats": args.bats,
        "seed": args.seed,
        "backend": args.backend,
        "workers": args.workers,
    }
    side = Path(f"{out}.settings.toml")
    header = f"the run of {out}: par4 optimize --config {side} --out {out}"
    return atomic_write_text(side, dumps(run, "optimize", header=header))
