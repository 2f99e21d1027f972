"""``par4 reproduce``: the paper's figures and tables, and one report, into a directory."""

from __future__ import annotations

import argparse

from par4_pino.cli._core import Context, command


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", default="results", help="output directory (results)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="short bat-algorithm budget (10 bats x 3 iterations), ~1 min",
    )
    p.add_argument("--iterations", type=int, help="bat-algorithm iterations (default 50)")
    p.add_argument("--bats", type=int, help="bat-algorithm population (default 20)")
    p.add_argument("--seed", type=int, default=0, help="bat-algorithm seed (0)")
    p.add_argument(
        "--extended",
        action="store_true",
        help="also the studies of what the results depend on (par4 study all, into "
        "OUT/studies; with --quick their reduced configurations), gathered in the report",
    )


@command("reproduce", _arguments)
def reproduce_command(args: argparse.Namespace, ctx: Context) -> int:
    """The whole paper: Figs 4-7, 13-15, Table III, report.md/html (--extended: and what the
    results depend on)."""
    from dataclasses import replace

    from par4_pino._io import output_lock
    from par4_pino.cli._core import usage_errors
    from par4_pino.report import ReproduceSettings, reproduce

    s = ReproduceSettings.quick() if args.quick else ReproduceSettings()
    changes = {
        k: v for k, v in (("iterations", args.iterations), ("bats", args.bats)) if v is not None
    }
    with usage_errors():  # the settings check budget and seed before any stage runs
        s = replace(s, seed=args.seed, extended=args.extended, quick_studies=args.quick, **changes)
    with output_lock(args.out):  # one run per output directory
        report = reproduce(args.out, s, robot=ctx.robot, progress=ctx.note)
    ctx.note(f"report: {report} and {report.with_suffix('.html')}")
    return 0
