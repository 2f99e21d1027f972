"""``par4 simulate`` and ``par4 optimize``: closed-loop runs and the bat-algorithm search."""

from __future__ import annotations

import argparse
from pathlib import Path

from par4_pino.cli._core import Context, UsageError, command, dump_json, fmt_vec


def _simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", default="tffpd", help="ctc, tfpd or tffpd (default tffpd)")
    p.add_argument("--plant", default="simplified", help="simplified or complete")
    p.add_argument("--widths", metavar="FILE", help="fuzzy widths JSON (from par4 optimize)")
    p.add_argument("--out", metavar="FILE", help="save the result (.npz)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")


@command(
    "simulate", help="one closed-loop run (paper §V) and its metrics", arguments=_simulate_arguments
)
def simulate_command(args: argparse.Namespace, ctx: Context) -> int:
    from par4_pino.control import CONTROLLERS
    from par4_pino.optimisation.widths import load_widths
    from par4_pino.simulation import PLANTS, simulate

    if args.controller.lower() not in CONTROLLERS:
        raise UsageError(f"unknown controller {args.controller!r}; choose {', '.join(CONTROLLERS)}")
    if args.plant.lower() not in PLANTS:
        raise UsageError(f"unknown plant {args.plant!r}; choose {', '.join(PLANTS)}")
    widths = None
    if args.widths:
        if args.controller.lower() != "tffpd":
            raise UsageError("--widths applies to --controller tffpd only")
        widths = load_widths(args.widths)
    if args.out:
        out = Path(args.out)
        if not out.parent.is_dir():
            raise OSError(f"cannot write {out}: directory {out.parent} does not exist")
    result = simulate(args.controller, args.plant, widths=widths, robot=ctx.robot)
    m = result.metrics()
    if args.out:
        result.save(args.out)
        ctx.note(f"saved {args.out}")
    if args.json:
        dump_json(
            {
                "controller": result.controller,
                "plant": result.plant,
                "metrics": m.to_dict(),
                "versions": result.versions,
            },
            ctx.stdout,
        )
        return 0
    w = ctx.stdout.write
    w(f"{result.name}: {len(result.t)} samples, dt = {result.settings['dt']:g} s\n")
    w(f"mean error [1e-3 rad]        {fmt_vec(m.mean_error * 1e3, '8.3f')}\n")
    w(f"mean |e| [1e-3 rad]          {fmt_vec(m.mean_abs_error * 1e3, '8.3f')}\n")
    w(f"RMS [1e-3 rad]               {fmt_vec(m.rms_error * 1e3, '8.3f')}\n")
    w(f"max |e|, t>=0.1 s [1e-3]     {fmt_vec(m.max_abs_error_after * 1e3, '8.3f')}\n")
    w(f"convergence time [s]         {fmt_vec(m.convergence_time, '8.4f')}\n")
    w(f"peak torque [N m]            {fmt_vec(m.peak_torque, '8.2f')}\n")
    w(f"time saturated [s]           {fmt_vec(m.saturation_time, '8.4f')}\n")
    w(f"controller cost [us/step]    {m.controller_us_per_step:8.2f}\n")
    return 0


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--iterations", type=int, default=50, help="bat-algorithm iterations (50)")
    p.add_argument("--bats", type=int, default=20, help="population size (20)")
    p.add_argument("--seed", type=int, default=0, help="random seed (0)")
    p.add_argument("--backend", default="batched", help="serial, batched, process or dask")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--workers", type=int, help="workers of the process or dask backend")
    p.add_argument(
        "--objective",
        default="max_after",
        help="form of eq (48): max_after, signed_max, iae or abs_max",
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--overwrite", action="store_true", help="discard an existing checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", metavar="FILE", required=True, help="widths JSON to write")


@command(
    "optimize",
    help="bat-algorithm search of the 21 fuzzy widths (BA-TFFPD, §IV-C)",
    arguments=_optimize_arguments,
)
def optimize_command(args: argparse.Namespace, ctx: Context) -> int:
    from par4_pino.optimisation import BACKEND_NAMES
    from par4_pino.optimisation.objective import FORMS, WidthsObjective
    from par4_pino.optimisation.widths import optimize_widths, save_widths

    if args.backend not in BACKEND_NAMES:
        raise UsageError(f"unknown backend {args.backend!r}; choose {', '.join(BACKEND_NAMES)}")
    if args.objective not in FORMS:
        raise UsageError(f"unknown objective {args.objective!r}; choose {', '.join(FORMS)}")
    if args.scheduler and args.backend != "dask":
        raise UsageError("--scheduler needs --backend dask")
    if args.bats < 1 or args.iterations < 0:
        raise UsageError("--bats must be ≥ 1 and --iterations ≥ 0")
    out = Path(args.out)
    if not out.parent.is_dir():
        raise OSError(f"cannot write {out}: directory {out.parent} does not exist")
    objective = WidthsObjective(args.objective, robot=ctx.robot.params)
    checkpoint = out.with_suffix(".checkpoint.npz")
    if checkpoint.exists() and not (args.resume or args.overwrite):
        raise UsageError(
            f"{checkpoint} exists (an earlier or interrupted run): pass --resume to continue it "
            "or --overwrite to start again"
        )
    result = optimize_widths(
        iterations=args.iterations,
        bats=args.bats,
        seed=args.seed,
        backend=args.backend,
        scheduler=args.scheduler,
        workers=args.workers,
        objective=objective,
        checkpoint=checkpoint,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=not args.no_progress,
    )
    save_widths(result, out, objective)
    ctx.note(
        f"wrote {out} (objective {result.f:.6g}, {result.n_evaluations} evaluations, "
        f"{result.wall_time:.1f} s)"
    )
    return 0
