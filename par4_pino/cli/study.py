"""``par4 study NAME``: what the paper's results depend on, one checkpointed study at a time."""

from __future__ import annotations

import argparse
from pathlib import Path

from par4_pino.cli._core import Context, add_backend, add_json, check_backend, command, emit
from par4_pino.errors import InvalidInputError

#: Default parent directory of the studies' outputs.
DEFAULT_OUT = Path("studies")


def _arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.analysis.studies import STUDIES
    from par4_pino.cli._core import one_of

    names = (*STUDIES, "all")
    p.add_argument(
        "name",
        type=one_of("study", names),
        metavar="NAME",
        help="the study: " + ", ".join(names) + " (every study, in this order)",
    )
    p.add_argument(
        "--quick", action="store_true", help="the reduced configuration (each study <= 2 min)"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help=f"output directory (default {DEFAULT_OUT}/NAME; for 'all' the parent, default "
        f"{DEFAULT_OUT}, of one directory per study and of their shared bat-algorithm run, ba/)",
    )
    add_backend(p)
    p.add_argument(
        "--widths",
        metavar="FILE",
        help="BA-TFFPD widths JSON (from par4 optimize) for robustness and generalisation, "
        "instead of optimising them",
    )
    p.add_argument(
        "--restart",
        action="store_true",
        help="discard the checkpoint in DIR (of this or another configuration) and start afresh",
    )
    add_json(p)


@command("study", _arguments)
def study_command(args: argparse.Namespace, ctx: Context) -> int:
    """Run a study of what the paper's results depend on; resumable.

    attribution: Table III's mean errors and the convergence times attributed (the identity
    of the mean error of a PD from rest, what saturation adds, the least time at 100 N m);
    inertia: Fig. 7 against the end-effector's I_zz and the rods' inertia; robustness: a
    seeded Monte-Carlo over payload, friction, encoder, rotor inertia and torque bandwidth for
    every controller; generalisation: the BA widths on random cycles and from a smooth start;
    optimisers: BA, DE, CMA-ES and random search at equal budget over seeds. Each study writes
    NAME.json, PNG figures and NAME.md (its section of par4 reproduce --extended) into DIR and
    checkpoints every task there: a re-run with the same arguments continues where an
    interrupted one stopped, and a finished study recomputes nothing. The Monte-Carlo and
    the optimisers' populations go through the optimisation backends; --scheduler ADDR runs
    them on that Dask cluster.
    """
    from par4_pino._io import output_dir
    from par4_pino.analysis.studies import STUDIES, make_study, run_studies, run_study
    from par4_pino.cli._core import usage_errors
    from par4_pino.optimisation.widths import load_widths

    given = [f"--{k}" for k in ("scheduler", "workers") if getattr(args, k) is not None]
    given += ["--backend"] if args.backend != "batched" else []
    if args.scheduler and args.backend == "batched":  # a scheduler means Dask
        args.backend = "dask"
    check_backend(args)
    names = list(STUDIES) if args.name == "all" else [args.name]
    widths = load_widths(args.widths) if args.widths else None
    with usage_errors():
        if widths is not None and not {"robustness", "generalisation"} & set(names):
            raise InvalidInputError("--widths applies to the robustness and generalisation studies")
        if given and not any(STUDIES[n].uses_backend for n in names):
            users = ", ".join(n for n in STUDIES if STUDIES[n].uses_backend)
            raise InvalidInputError(
                f"{' and '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to the studies "
                "that evaluate populations "
                f"({users}), not to {args.name}"
            )
    robot = ctx.robot  # a bad --robot file fails here, before any directory is made
    options = {
        "backend": args.backend,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "restart": args.restart,
        "on_task": lambda key, k, n: ctx.note(f"  {k}/{n} {key}"),
    }
    if args.name == "all":
        root = Path(args.out) if args.out else DEFAULT_OUT
        runs = run_studies(
            names,
            root,
            robot,
            quick=args.quick,
            widths=widths,
            on_study=lambda name: ctx.note(f"study {name} into {root / name}"),
            **options,
        )
    else:
        out = Path(args.out) if args.out else DEFAULT_OUT / args.name
        extra = {"widths": widths} if widths is not None else {}
        with usage_errors():
            study = make_study(args.name, robot, quick=args.quick, **extra)
        output_dir(out)  # a bad DIR fails before the note and the work
        ctx.note(f"study {args.name} into {out}")
        runs = [run_study(study, out, **options)]
    for r in runs:
        if r.ran == 0:
            ctx.note(f"study {r.name} was finished: nothing recomputed, outputs re-rendered")
        elif r.ran < r.tasks:
            ctx.note(f"study {r.name} resumed: {r.ran} of {r.tasks} tasks run now")
    data = [
        {
            "study": r.name,
            "out": str(r.out),
            "tasks": r.tasks,
            "ran": r.ran,
            "wall_time_s": r.wall_time,
            "files": [str(p) for p in r.paths],
        }
        for r in runs
    ]

    def lines():
        for r in runs:
            yield (
                f"{r.name}: {r.tasks} tasks ({r.ran} run now) in {r.wall_time:.1f} s -> "
                f"{r.out / (r.name + '.md')}"
            )

    return emit(ctx, args.json, data, lines)
