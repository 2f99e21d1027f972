"""``par4 compare-optimizers``: does the bat algorithm earn its place (BA vs baselines, eq 48)."""

from __future__ import annotations

import argparse
from pathlib import Path

from par4_pino.cli._core import Context, UsageError, command, finite_float

DEFAULT_BUDGET = 200
FULL_BUDGET = 1020  # 20 bats x (50 iterations + 1): the default optimisation's budget


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--budget",
        type=int,
        default=DEFAULT_BUDGET,
        help=f"evaluations per run, rounded down to a multiple of --population "
        f"(default {DEFAULT_BUDGET}; the full-budget study is --budget {FULL_BUDGET})",
    )
    p.add_argument("--seeds", type=int, default=3, help="runs per method, seeds 0..K-1 (3)")
    p.add_argument(
        "--population", type=int, default=20, help="bats / DE population / batch size (20)"
    )
    p.add_argument(
        "--methods", default="bat,random,cma,de", help="comma-separated subset of bat,random,cma,de"
    )
    p.add_argument("--backend", default="batched", help="serial, batched, process or dask")
    p.add_argument("--workers", type=int, help="workers of the process or dask backend")
    p.add_argument(
        "--objective",
        default="max_after",
        help="form of eq (48): max_after, signed_max, iae or abs_max (default max_after)",
    )
    p.add_argument(
        "--settle-time",
        type=finite_float,
        default=0.1,
        help="t_s of the max_after form [s] (0.1)",
    )
    p.add_argument(
        "--duration",
        type=finite_float,
        help="duration of the pick-and-place cycle [s] (default: the paper's 0.5 s)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="compare-optimizers",
        help="output directory, created if missing (default ./compare-optimizers)",
    )


@command(
    "compare-optimizers",
    help="bat algorithm vs random search, CMA-ES and DE on eq (48), same budget",
    arguments=_arguments,
    description=(
        "Run the bat algorithm, random search, CMA-ES (nevergrad) and differential evolution "
        "(scipy) on the same objective (eq 48 on the compiled TFFPD loop), box and evaluation "
        "budget for several seeds; write the table (Markdown, CSV), every run (JSON, CSV) and "
        f"the convergence figure. The full-budget study is --budget {FULL_BUDGET} (the default "
        "20 bats x 50 iterations)."
    ),
)
def compare_optimizers_command(args: argparse.Namespace, ctx: Context) -> int:
    from par4_pino.analysis.optimisers import (
        METHODS,
        compare_optimisers,
        write_comparison_outputs,
    )
    from par4_pino.optimisation import BACKEND_NAMES, make_backend
    from par4_pino.optimisation.objective import FORMS, WidthsObjective

    methods = tuple(m.strip().lower() for m in args.methods.split(",") if m.strip())
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise UsageError(f"unknown method {bad[0] if bad else ''!r}; choose {', '.join(METHODS)}")
    if len(set(methods)) != len(methods):
        raise UsageError(f"--methods repeats a method: {args.methods}")
    if args.backend not in BACKEND_NAMES:
        raise UsageError(f"unknown backend {args.backend!r}; choose {', '.join(BACKEND_NAMES)}")
    if args.workers is not None and args.backend not in ("process", "dask"):
        raise UsageError("--workers needs --backend process or dask")
    if args.objective not in FORMS:
        raise UsageError(f"unknown objective {args.objective!r}; choose {', '.join(FORMS)}")
    if args.seeds < 1:
        raise UsageError(f"--seeds must be >= 1, got {args.seeds}")
    if args.population < 1 or ("de" in methods and args.population < 5):
        raise UsageError(
            f"--population must be >= 5 with de (>= 1 otherwise), got {args.population}"
        )
    if args.budget < args.population:
        raise UsageError(f"--budget ({args.budget}) must be >= --population ({args.population})")
    duration = 0.5 if args.duration is None else args.duration
    if duration <= 0:
        raise UsageError(f"--duration must be positive, got {args.duration}")
    if args.objective == "max_after" and not 0 <= args.settle_time < duration:
        raise UsageError(
            f"--settle-time must lie in [0, duration = {duration:g} s), got {args.settle_time:g}"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    trajectory = None if args.duration is None else {"duration": args.duration}
    objective = WidthsObjective(
        args.objective, args.settle_time, robot=ctx.robot.params, trajectory=trajectory
    )

    def note(method: str, seed: int, result) -> None:
        ctx.note(
            f"{method} seed {seed}: best {result.f:.6g} "
            f"({result.n_evaluations} evaluations, {result.wall_time:.1f} s)"
        )

    backend = make_backend(args.backend, workers=args.workers)
    try:
        comparison = compare_optimisers(
            objective,
            budget=args.budget,
            seeds=tuple(range(args.seeds)),
            methods=methods,
            backend=backend,
            population=args.population,
            on_run=note,
        )
    finally:
        backend.close()
    paths = write_comparison_outputs(comparison, out)
    ctx.stdout.write(comparison.table_markdown())
    ctx.note("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
