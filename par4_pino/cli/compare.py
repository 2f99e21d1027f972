"""``par4 compare-optimizers``: does the bat algorithm earn its place (BA vs baselines, eq 48)."""

from __future__ import annotations

import argparse

from par4_pino.cli._core import (
    Context,
    add_backend,
    add_objective,
    check_backend,
    command,
    finite_float,
    output_directory,
    usage_errors,
)
from par4_pino.optimisation.bat import DEFAULT_BATS, DEFAULT_ITERATIONS

DEFAULT_BUDGET = 200
#: The default optimisation's budget: 20 bats × (50 iterations + the initial population).
FULL_BUDGET = DEFAULT_BATS * (DEFAULT_ITERATIONS + 1)


def _arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.analysis.optimisers import METHODS
    from par4_pino.trajectory import PickAndPlaceSpec

    p.add_argument(
        "--budget",
        type=int,
        default=DEFAULT_BUDGET,
        help="evaluations per run, rounded down to a multiple of --population "
        f"(the full-budget study is --budget {FULL_BUDGET})",
    )
    p.add_argument("--seeds", type=int, default=3, help="runs per method, seeds 0..K-1")
    p.add_argument(
        "--population", type=int, default=DEFAULT_BATS, help="bats / DE population / batch size"
    )
    p.add_argument(
        "--methods",
        default=",".join(METHODS),
        help=f"comma-separated subset of {','.join(METHODS)}",
    )
    add_backend(p, scheduler=False)
    add_objective(p)
    p.add_argument(
        "--settle-time", type=finite_float, default=0.1, help="t_s of the max_after form [s]"
    )
    p.add_argument(
        "--duration",
        type=finite_float,
        default=PickAndPlaceSpec().duration,
        help="duration of the pick-and-place cycle [s]",
    )
    from par4_pino.kinematics import INITIAL_ERROR_CONVENTIONS

    p.add_argument(
        "--initial-error-convention",
        choices=tuple(INITIAL_ERROR_CONVENTIONS),
        default="physical",
        help="the sense of the initial error of every run (see par4 simulate; default physical)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="compare-optimizers",
        help="output directory, created (or its files replaced) when the run succeeds",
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
        f"{DEFAULT_BATS} bats x {DEFAULT_ITERATIONS} iterations)."
    ),
)
def compare_optimizers_command(args: argparse.Namespace, ctx: Context) -> int:
    from par4_pino.analysis.optimisers import check_comparison
    from par4_pino.optimisation.objective import WidthsObjective
    from par4_pino.trajectory import PickAndPlaceSpec

    check_backend(args)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    seeds = tuple(range(args.seeds)) if args.seeds >= 1 else ()
    robot = ctx.robot  # a bad --robot file is a data error (exit 1), not a usage error
    with usage_errors():
        methods, seeds, population, budget = check_comparison(
            methods, seeds, args.population, args.budget
        )
        default = args.duration == PickAndPlaceSpec().duration  # the paper's cycle as it is
        trajectory = None if default else {"duration": args.duration}
        objective = WidthsObjective(
            args.objective,
            args.settle_time,
            robot=robot.params,
            trajectory=trajectory,
            settings={"initial_error_convention": args.initial_error_convention},
        )
    with output_directory(args.out) as (stage, final):  # one run per output directory
        return _compare(args, ctx, objective, methods, seeds, population, budget, stage, final)


def _compare(args, ctx: Context, objective, methods, seeds, population, budget, out, final) -> int:
    """``par4 compare-optimizers`` once it holds the lock of its output directory."""
    from par4_pino.analysis.optimisers import compare_optimisers, write_comparison_outputs
    from par4_pino.optimisation import make_backend

    def note(method: str, seed: int, result) -> None:
        ctx.note(
            f"{method} seed {seed}: best {result.f:.6g} "
            f"({result.n_evaluations} evaluations, {result.wall_time:.1f} s)"
        )

    backend = make_backend(args.backend, workers=args.workers)
    try:
        comparison = compare_optimisers(
            objective,
            budget=budget,
            seeds=seeds,
            methods=methods,
            backend=backend,
            population=population,
            on_run=note,
        )
    finally:
        backend.close()
    paths = write_comparison_outputs(comparison, out)
    ctx.stdout.write(comparison.table_markdown())
    ctx.note("wrote " + ", ".join(str(final(p)) for p in paths.values()))
    return 0
