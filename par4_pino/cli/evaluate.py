"""``par4 evaluate``: the simplified model against the complete one (§III-C, Figs 4–7)."""

from __future__ import annotations

import argparse
from pathlib import Path

from par4_pino.cli._core import Context, add_json, command, dump_json, output_directory

#: Default output directory of ``par4 evaluate``.
DEFAULT_OUT = Path("results") / "evaluation"


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        metavar="DIR",
        default=str(DEFAULT_OUT),
        help=f"output directory, created (or its files replaced) when the command succeeds "
        f"(default {DEFAULT_OUT})",
    )
    add_json(p)


@command("evaluate", _arguments)
def evaluate(args: argparse.Namespace, ctx: Context) -> int:
    """Compare the simplified and the complete model's torques along the cycle (Figs 4-7).

    Actuator torques of the simplified model (eq 22) and of the complete closed-chain model
    (Pinocchio) along the paper's pick-and-place cycle: Figs 4-7 as PNG, the table of max
    |torque difference| per joint (with the time and the joint's max acceleration, beside the
    paper's 0.8/1.7/0.9/2.3 N m) as CSV and Markdown, a JSON summary and the data (npz), all in
    DIR. Prints a summary (or the JSON summary); progress goes to stderr.
    """
    from par4_pino.analysis import LUMPED_RTOL, evaluate_models, write_evaluation_figures

    robot = ctx.robot  # a bad --robot file fails here, before DIR is created
    with output_directory(args.out) as (stage, final):
        out = final(stage)
        ev = evaluate_models(robot, progress=ctx.note)
        ctx.note(f"figures and tables into {out}")
        files = [final(f) for f in ev.save(stage) + write_evaluation_figures(ev, stage)]
    if args.json:
        dump_json({**ev.to_dict(), "files": [str(f) for f in files]}, ctx.stdout)
    else:
        ctx.stdout.writelines(f"{line}\n" for line in ev.summary())
        ctx.note(f"wrote {len(files)} files to {out}: " + ", ".join(f.name for f in files))
    if not ev.lumped_ok:
        ctx.note(
            f"error: the lumped complete model differs from the simplified model by "
            f"{ev.lumped_rel_diff:.3g} (relative) > {LUMPED_RTOL:g}: one of the models is wrong"
        )
        return 1
    return 0
