"""``par4 reproduce``: the whole paper on the defaults, into one directory, with one report.

Stages: model evaluation (Figs 4–7), bat-algorithm optimisation of the fuzzy widths
(checkpointed in the output directory, so a killed run resumes), the controller comparison
on both plants (Table III, Figs 13–15), with ``extended`` the five studies of what the results
depend on (:mod:`par4_pino.analysis.studies`, each checkpointed in ``studies/<name>``), the
cycle time under the actuators' limits (issue 20: the scaled 4-5-6-7 law and TOPP-RA on the
paper's path and the Adept cycle per payload, ``cycle_time.md``/``.json``), and the report
(``report.md`` and a self-contained ``report.html`` with the figures embedded).
Every file is written to a temporary name and renamed, so re-running into an existing
directory never leaves a half-written file.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text, output_dir
from .._versions import versions
from ..optimisation.bat import DEFAULT_BATS, DEFAULT_ITERATIONS, check_budget


def _write(path: Path, data: str | bytes) -> Path:
    return (atomic_write_bytes if isinstance(data, bytes) else atomic_write_text)(path, data)


@dataclass(frozen=True)
class ReproduceSettings:
    """What ``par4 reproduce`` runs.

    Attributes:
        bats, iterations: bat-algorithm budget (paper: 20 bats; iterations not given, 50).
        seed: random seed of the bat algorithm.
        plants: plants of the controller comparison.
        optimise_on: the plant the bat algorithm optimises the widths on: the one Table III
            scores (``"complete"``, the exact closed chain compiled), or ``"simplified"``.
        backend: evaluation backend of the optimisation (and of the studies).
        extended: also run the studies of what the results depend on
            (:data:`~par4_pino.analysis.studies.STUDIES`) and add their sections to the report.
        quick_studies: the studies' reduced configurations.
        cycle_time_payloads: payloads [kg] of the "Cycle time" section (issue 20 item 6:
            the scaled 4-5-6-7 law and TOPP-RA on the paper's path and the Adept cycle,
            about a second per row; the free-path OCP, whose first compile takes minutes,
            is not run here); empty: no section.

    Raises:
        OptimisationInputError: a budget or seed the bat algorithm would refuse (checked
            here, before any stage runs).
    """

    bats: int = DEFAULT_BATS
    iterations: int = DEFAULT_ITERATIONS
    seed: int = 0
    plants: tuple[str, ...] = ("simplified", "complete")
    optimise_on: str = "complete"
    backend: str = "batched"
    extended: bool = False
    quick_studies: bool = False
    cycle_time_payloads: tuple[float, ...] = (0.0, 0.1, 1.0, 2.0)

    def __post_init__(self) -> None:
        check_budget(bats=self.bats, iterations=self.iterations, seed=self.seed)
        from ..errors import InvalidInputError

        for m in self.cycle_time_payloads:
            if isinstance(m, bool) or not isinstance(m, int | float) or not 0 <= m < math.inf:
                raise InvalidInputError(
                    f"cycle_time_payloads: a payload must be a finite mass ≥ 0 kg, got {m!r}"
                )

    @classmethod
    def quick(cls) -> ReproduceSettings:
        """A short budget (≤ 60 s here): 10 bats × 3 iterations (the cycle-time section as
        in the full run, about 10 s more once the payloads' models are compiled)."""
        return cls(bats=10, iterations=3)


def reproduce(
    out: str | Path,
    settings: ReproduceSettings | None = None,
    *,
    robot=None,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Run the whole pipeline into ``out``; returns the path of ``report.md``."""
    from ..analysis.comparison import (
        compare_controllers,
        write_control_figures,
        write_convergence_figure,
    )
    from ..analysis.evaluation import evaluate_models, write_evaluation_figures
    from ..optimisation.objective import WidthsObjective
    from ..optimisation.widths import optimize_widths, save_widths
    from ..robot import Robot

    s = settings if settings is not None else ReproduceSettings()
    say = progress if progress is not None else (lambda _msg: None)
    out = output_dir(out)
    figs, raw = output_dir(out / "figures"), output_dir(out / "raw")
    robot = robot if robot is not None else Robot.default()
    clock = {}

    t0 = time.perf_counter()
    n = 4 + bool(s.extended) + bool(s.cycle_time_payloads)
    say(f"1/{n} model evaluation (Figs 4-7): simplified vs complete model torques")
    evaluation = evaluate_models(robot=robot)
    evaluation.save(out / "evaluation")
    eval_figs = write_evaluation_figures(evaluation, figs)
    clock["model evaluation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say(
        f"2/{n} bat-algorithm optimisation on the {s.optimise_on} plant: {s.bats} bats x "
        f"{s.iterations} iterations"
    )
    objective = WidthsObjective(robot=robot.params, plant=s.optimise_on)
    ckpt = out / checkpoint_name(s, robot.params.fingerprint())
    say(_checkpoint_note(ckpt, s.iterations))
    ba = optimize_widths(
        iterations=s.iterations,
        bats=s.bats,
        seed=s.seed,
        backend=s.backend,
        objective=objective,
        checkpoint=ckpt,
        resume=ckpt.exists(),
        progress=progress is not None,
    )
    save_widths(ba, out / "widths.json", objective)
    conv_fig = write_convergence_figure(ba.history_best, figs / "bat_convergence.png")
    clock["optimisation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say(f"3/{n} controller comparison on the {' and '.join(s.plants)} plants (Table III)")
    comparison = compare_controllers(
        robot, widths=ba.x, plants=s.plants, progress=lambda lab, pl: say(f"    {lab} on {pl}")
    )
    for (label, plant), result in comparison.results.items():
        slug = re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")  # "tfpd-exact-model"
        result.save(raw / f"{slug}_{plant}.npz")
    _write(out / "table3.md", comparison.table_markdown())
    _write(out / "table3.csv", comparison.table_csv())
    _write(out / "table3.json", json.dumps(comparison.to_dict(), indent=1, allow_nan=False))
    ctrl_figs = write_control_figures(comparison, figs)
    clock["controller comparison"] = time.perf_counter() - t0

    studies = []
    if s.extended:
        from ..analysis.studies import STUDIES, run_studies

        t0 = time.perf_counter()
        say(f"4/{n} what the results depend on: {', '.join(STUDIES)}")
        studies = run_studies(
            list(STUDIES),
            out / "studies",
            robot,
            quick=s.quick_studies,
            widths=ba.x if s.optimise_on == "complete" else None,
            backend=s.backend,
            on_study=lambda name: say(f"    study {name} into {out / 'studies' / name}"),
        )
        clock["studies"] = time.perf_counter() - t0

    cycle_blocks: list[Block] = []
    if s.cycle_time_payloads:
        t0 = time.perf_counter()
        say(f"{n - 1}/{n} cycle time: scaled 4-5-6-7 and TOPP-RA, paper's path and Adept cycle")
        cycle_blocks = _cycle_time_section(robot, s.cycle_time_payloads, out, figs, say)
        clock["cycle time"] = time.perf_counter() - t0

    say(f"{n}/{n} report")
    blocks = _report_blocks(
        robot, s, evaluation, ba, comparison, clock, [*eval_figs, conv_fig, *ctrl_figs], out
    )
    if studies:
        blocks = _with_studies(blocks, studies, out)
    if cycle_blocks:
        k = next(i for i, b in enumerate(blocks) if b == ("h2", "Figures"))
        blocks = [*blocks[:k], *cycle_blocks, *blocks[k:]]
    md = _write(out / "report.md", render_markdown(blocks))
    _write(out / "report.html", render_html(blocks, out))
    return md


def _cycle_time_section(robot, payloads, out: Path, figs: Path, say) -> list[Block]:
    """The "Cycle time" section (issue 20 item 6): the side-by-side table of
    :func:`~par4_pino.analysis.cycle_time.cycle_time_table` (scaled and TOPP-RA at every
    payload, the free-path OCP at the first: each payload's OCP compiles once, minutes),
    beside the published figures, and the cycle-time-vs-payload figure; cycle_time.json/.md."""
    import matplotlib.pyplot as plt

    from ..analysis.cycle_time import PUBLISHED, CycleTimeTable, cycle_time_table, payload_figure

    options = {
        "robot_factory": lambda p: _robot_for(robot, p),
        "progress": lambda line: say(f"    {line}"),
    }
    fixed = cycle_time_table(robot.params, payloads=payloads, methods=("scaled", "topp"), **options)
    free = cycle_time_table(robot.params, payloads=payloads[:1], methods=("ocp",), **options)
    table = CycleTimeTable(fixed.rows + free.rows, fixed.results + free.results)
    md = table.markdown()
    _write(out / "cycle_time.md", md + "\n")
    _write(out / "cycle_time.json", json.dumps(table.rows, indent=1, allow_nan=False) + "\n")
    fig = payload_figure(table)
    path = figs / "cycle_time_payload.png"
    _write(path, _png(fig))
    plt.close(fig)
    published = "; ".join(
        f"{name} {t:.3g} s" + (f" at {m:g} kg" if m is not None else "") + f" ({note})"
        for name, m, t, note in PUBLISHED
    )
    return [
        ("h2", "Cycle time (issue 20)"),
        (
            "p",
            "The shortest cycle under the actuators' limits (the parameter file's [actuators]: "
            "peak torque, joint speed, envelope), on the exact compiled model: the paper's "
            "4-5-6-7 law scaled in time to its shortest feasible duration (scaled) and the "
            "time-optimal parameterisation of the same path by TOPP-RA (topp, 500 grid "
            "intervals), on the paper's path (one way, pick to place) and the Adept cycle "
            "(25 mm up, 305 mm across, 25 mm down and back), per payload; cycle time [s] and "
            f"picks per minute; the free-path optimum (ocp: minimum time by collocation on the "
            f"exact model, clearing a gate of the lift height, planning/ocp.py) at "
            f"{payloads[0]:g} kg (each payload's OCP compiles once, for minutes: the other "
            "payloads' rows are in docs/cycle-time.md, and par4 --payload KG plan --method ocp "
            "gives them).",
        ),
        ("md", md + "\n"),
        (
            "p",
            f"Published Adept-cycle figures: {published}. Their actuators, gears, arms and "
            "tooling are not ours (ours: the parameter file's limits), and vendors' cycles "
            "differ in detail: they place these numbers, they do not validate them.",
        ),
        ("img", path),
    ]


def _robot_for(robot, params):
    """The report's robot for its own parameters, else a new robot of ``params``."""
    from ..robot import Robot

    return robot if params.fingerprint() == robot.params.fingerprint() else Robot(params)


def _png(fig) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def checkpoint_name(settings: ReproduceSettings, fingerprint: str) -> str:
    """File name of the optimisation checkpoint in the output directory.

    One checkpoint per budget, seed, plant and robot, so a re-run with other settings starts
    afresh: ``widths.checkpoint-<bats>x<iterations>-seed<seed>-<plant>-<robot
    fingerprint[:8]>.npz``.
    """
    s = settings
    return (
        f"widths.checkpoint-{s.bats}x{s.iterations}-seed{s.seed}-{s.optimise_on}-"
        f"{fingerprint[:8]}.npz"
    )


def _checkpoint_note(path: Path, iterations: int) -> str:
    """What the optimisation stage does with its checkpoint, for the progress messages."""
    if not path.exists():
        return f"    checkpoint {path.name} (rewritten after every iteration; a re-run resumes it)"
    from ..optimisation.checkpoint import CheckpointError, read_checkpoint

    try:
        done = int(read_checkpoint(path).meta.get("iteration", -1))
    except (CheckpointError, TypeError, ValueError):
        return f"    reusing checkpoint {path.name} (its state is checked on loading)"
    if done >= iterations:
        return f"    reusing checkpoint {path.name}: the optimisation finished, not re-run"
    return f"    reusing checkpoint {path.name}: resuming after iteration {done} of {iterations}"


# ------------------------------------------------------------------------------ the report
Block = tuple[str, Any]

#: Caption of every figure of the report, by file stem (``{plant}`` filled in).
FIGURE_CAPTIONS: dict[str, str] = {
    "fig4_path": "Fig. 4: path of the lower sub-platform's centre along the pick-and-place "
    "cycle (305 mm across, 25 mm lift), start and end marked, end-effector angle along it.",
    "fig5_motion_profiles": "Fig. 5: velocity and acceleration of x, y, z and φ along the "
    "cycle (4-5-6-7 polynomial, T = 0.5 s).",
    "fig6_torques": "Fig. 6: actuator torques of the simplified and the complete model per "
    "joint along the cycle.",
    "fig7_torque_error": "Fig. 7: absolute torque difference between the simplified and the "
    "complete model per joint, its maximum marked, beside |θ̈| of the joint.",
    "bat_convergence": "Bat algorithm: best objective g (eq 48) per iteration.",
    "fig13_uncertainty": "Fig. 13: the un-modelled uncertainty f of eq (50) along the "
    "reference, per joint.",
    "fig14_tracking": "Fig. 14: joint angles of every controller against the reference, per "
    "joint, on the {plant} plant.",
    "cycle_time_payload": "Cycle time against payload: scaled 4-5-6-7 law and TOPP-RA on "
    "the paper's path (one way) and the Adept cycle (round trip), beside the published "
    "Adept-cycle figures (stars; other actuators).",
    "fig15_error": "Fig. 15: tracking error e = θ − θ_d of every controller, per joint, on "
    "the {plant} plant (axis clipped to ±10·10⁻³ rad).",
}


def figure_caption(path: str | Path) -> str:
    """The caption of a report figure from its file name (``fig15_error_complete.png``).

    Raises:
        KeyError: a figure the report does not know (every figure must have a caption).
    """
    stem = Path(path).stem
    if stem in FIGURE_CAPTIONS:
        return FIGURE_CAPTIONS[stem]
    base, _, plant = stem.rpartition("_")
    if base in FIGURE_CAPTIONS and "{plant}" in FIGURE_CAPTIONS[base]:
        return FIGURE_CAPTIONS[base].format(plant=plant)
    raise KeyError(f"no caption for report figure {Path(path).name!r}")


def _seconds_list(times: dict[str, float]) -> str:
    """``{"CTC": 0.0089}`` → ``"CTC 8.9 ms"`` (comma-separated)."""
    return ", ".join(f"{k} {1e3 * v:.1f} ms" for k, v in times.items())


def _report_blocks(robot, s, evaluation, ba, comparison, clock, figures, out) -> list[Block]:

    from ..analysis.comparison import PAPER_CONVERGENCE_JOINT2

    rows = comparison.rows()
    b: list[Block] = [
        (
            "h1",
            "par4_pino: reproduction of Lin, Cui, Wu (BA-TFFPD for a four-limb Schönflies robot)",
        ),
        (
            "p",
            ", ".join(f"{k} {v}" for k, v in versions().items())
            + f". Robot: {robot.params.name} ({robot.params.source or 'given in code'}, "
            f"fingerprint {robot.params.fingerprint()}).",
        ),
        ("h2", "Conditions: the paper's and ours"),
        (
            "table",
            [
                ["", "paper", "par4_pino"],
                [
                    "geometry",
                    "not given",
                    "public geometry of the same design family (parameter file)",
                ],
                ["masses", "Table I", "Table I"],
                [
                    "complete model",
                    "Simscape",
                    "Pinocchio closed chain (8 point closures, helical pair)",
                ],
                ["trajectory", "305 mm, 25 mm lift, 360°, 4-5-6-7", "same, T = 0.5 s (not stated)"],
                ["control sample", "1e-4 s", "1e-4 s, zero-order hold"],
                ["saturation", "±100 N m", "±100 N m"],
                ["uncertainty", "eq (50)", "eq (50), sampled with the controller"],
                [
                    "initial error",
                    "θ(0) = θ_d(0) − 0.2 rad",
                    "0.2 rad, every elbow raised (the physical convention: the paper's "
                    "eq (14) gives every θ_i one sense; ours alternate), θ̇(0) = 0",
                ],
                [
                    "BA",
                    "20 bats, α = γ = 0.9, A⁰ = 0.25, r⁰ = 0.5, f ∈ [0, 2]",
                    f"same; {s.bats} bats × {s.iterations} iterations, seed {s.seed}",
                ],
                [
                    "objective (48)",
                    "‖max(e)‖₂",
                    "max_after: ‖max_{t ≥ 0.1 s} abs(e)‖₂ (see docs/paper-notes.md)",
                ],
            ],
        ),
        ("h2", "Model evaluation (§III-C, Figs 4–7)"),
        (
            "p",
            "Maximum absolute torque difference between the simplified and the complete model "
            "per joint, the time it occurs, beside the paper's numbers. Our geometry differs "
            "from the paper's (it gives none): compare magnitudes and where they occur.",
        ),
        ("md", evaluation.table_markdown()),
        ("h2", "Bat-algorithm optimisation (§IV-C)"),
        (
            "p",
            f"Best objective {ba.f:.4g} after {ba.n_evaluations} evaluations "
            f"({ba.wall_time:.1f} s, backend {ba.backend}); initial best "
            f"{ba.history_best[0]:.4g}. Widths: " + ", ".join(f"{v:.3f}" for v in ba.x) + ".",
        ),
        ("h2", "Controller comparison (§V, Table III)"),
        (
            "p",
            "Signed mean tracking error per joint (Table III's quantity) and the mean of |e| "
            "per joint [10⁻³ rad] beside the paper's Table III, and further metrics; the "
            f"initial error in the {comparison.convention} convention "
            "(docs/conventions.md). The paper's convergence times of joint 2 [s] are in "
            "brackets "
            f"({_seconds_list(PAPER_CONVERGENCE_JOINT2)}).",
        ),
        ("md", comparison.table_markdown()),
        ("h2", "What differs from the paper, and why"),
        ("p", _discussion(rows, comparison, robot)),
        ("h2", "Figures"),
    ]
    for f in figures:
        b.append(("img", Path(f)))
    b.append(("h2", "Run"))
    b.append(
        (
            "p",
            "Wall time per stage: "
            + ", ".join(f"{k} {v:.1f} s" for k, v in clock.items())
            + ". Raw results in raw/, widths in widths.json (history in widths.history.json).",
        )
    )
    return b


def _discussion(rows: list[dict], comparison, robot) -> str:
    """The report's comparison with the paper, every figure computed from this run."""
    from ..analysis.comparison import PAPER_TABLE_III
    from ..control import CTC, TFPD

    by = {(r["controller"], r["plant"]): r for r in rows}
    key = ("TFPD", "complete") if ("TFPD", "complete") in by else next(iter(by))
    ref = by[key]
    ours = np.mean([abs(ref[f"mean_e{j}"]) for j in range(1, 5)])
    paper = np.mean(np.abs(PAPER_TABLE_III.get(key[0], PAPER_TABLE_III["TFPD"])))
    run = comparison.results[key]
    kp0 = float(np.max(np.abs(run.tau_command[0])))
    kp, kd = run.controller["kp"][0], run.controller["kd"][0]
    e0 = float(run.settings["initial_offset"])  # |e₀|; its signs are the start's
    T = float(run.t[-1] - run.t[0])
    ident = kd / kp * e0 / T  # |mean error| of a linear PD from rest (attribution study)
    signs = "".join("+" if v > 0 else "−" for v in run.error[0])
    convention = run.settings.get("initial_error_convention", "coordinates")
    adds = [abs(ref[f"mean_e{j}"]) / abs(1e3 * ident) - 1 for j in range(1, 5)]
    parts = [
        f"Our signed mean errors are {ours / paper:.0f} times the paper's ({key[0]} on the "
        f"{key[1]} plant: "
        + ", ".join(f"{ref[f'mean_e{j}']:+.2f}" for j in range(1, 5))
        + " ×10⁻³ rad). The gains and the initial error set them, not the model and not "
        "mainly the saturation: for a PD with exact feedforward started at rest, "
        "∫e dt = (K_d/K_p)·e₀ whatever the inertia, so the mean over the cycle is "
        f"(K_d/K_p)·|e₀|/T = {1e3 * ident:.1f}·10⁻³ rad with §V's gains "
        f"({abs(1e3 * ident) / paper:.1f}× Table III before any saturation; CTC's "
        "(K_cd/K_cp)·e₀/T is twice that). Saturation and eq (50) add "
        f"{100 * min(adds):.0f}–{100 * max(adds):.0f} % on top: the 0.2 rad error asks for "
        f"{kp0:.0f} N m at t = 0, the actuators sit at ±{run.settings['torque_limit']:.0f} N m "
        f"for up to {ref['saturation_time_max'] * 1e3:.0f} ms, and the error enters the "
        f"2·10⁻³ rad band after {ref['conv_time_max'] * 1e3:.0f} ms. The paper's 5.6–14.7 ms "
        "are below our estimate of the least time ±100 N m allow on these inertias (the "
        "attribution study; an estimate, not a bound). The initial error is applied in the "
        f"{convention} convention: e(0) has the signs ({', '.join(signs)}), so the signed "
        "means carry them; in the physical convention (every elbow raised) that is Table "
        "III's pattern (−, +, −, +), since our joints' senses alternate (docs/conventions.md)."
    ]
    ba, tf, ctc = (by.get((k, "complete")) for k in ("BA-TFFPD", "TFPD", "CTC"))
    if ba and tf and ctc:
        order = sorted(
            (("BA-TFFPD", ba), ("TFPD", tf), ("CTC", ctc)), key=lambda kv: kv[1]["mean_abs_e"]
        )
        m0 = float(np.trace(robot.mass_matrix(run.theta_d[0]))) / 4
        stiff_ratio = float(TFPD().kp[0] / (m0 * CTC().kp[0]))
        parts.append(
            "Ranking by mean |e| on the complete plant: "
            + " < ".join(f"{k} ({v['mean_abs_e']:.3f})" for k, v in order)
            + " ×10⁻³ rad (paper: BA-TFFPD < CTC < TFPD). CTC multiplies its gains by M(θ): "
            f"with a mean diagonal of M of {m0:.3f} kg m² its stiffness M·K_cp is "
            f"{stiff_ratio:.1f} times below TFPD's K_p, so it rejects the uncertainty f less and "
            "tracks worse after the transient"
            + _online_cost(ctc["controller_us_per_step"], tf["controller_us_per_step"])
        )
    return " ".join(parts)


def _online_cost(ctc_us: float | None, tfpd_us: float | None) -> str:
    """The sentence's end on CTC's and TFPD's online cost per step [µs], or that it was not
    measured (a run on the compiled engine has no Python controller to time)."""
    if ctc_us is None or tfpd_us is None:
        return "; its online cost was not measured (compiled engine)."
    return (
        f"; its online cost is {ctc_us:.0f} µs per step against {tfpd_us:.0f} µs for TFPD "
        "in our Python loop."
    )


def _with_studies(blocks: list[Block], studies, out: Path) -> list[Block]:
    """The report's blocks with a section "What the results depend on" before the figures:
    each study's section, its figures relative to the report."""
    k = next(i for i, b in enumerate(blocks) if b == ("h2", "Figures"))
    extra: list[Block] = [
        ("h2", "What the results depend on"),
        (
            "p",
            "Five studies of what the paper's numbers depend on (par4 study NAME; each "
            "checkpointed in studies/NAME, with its JSON and figures there).",
        ),
    ]
    for run in studies:
        extra.append(("h3", run.data["title"]))
        for kind, value in run.section:
            if kind == "figure":
                name, caption = value
                rel = Path(run.out).resolve().relative_to(Path(out).resolve()) / name
                extra.append(("figure", (rel, caption)))
            elif kind == "h3":
                extra.append(("h4", value))
            else:
                extra.append((kind, value))
    return [*blocks[:k], *extra, *blocks[k:]]


def render_markdown(blocks: list[Block]) -> str:
    """The report as Markdown (figures referenced by relative path)."""
    from ..analysis.studies.base import block_markdown

    out = []
    for kind, value in blocks:
        if kind == "md":
            out.append(value)
        elif kind == "img":
            caption = figure_caption(value)
            out.append(f"![{caption}](figures/{value.name})\n\n*{caption}*\n")
        else:
            out.append(block_markdown(kind, value))
    return "\n".join(out) + "\n"


def _md_table_to_html(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.startswith("|")]
    cell = re.compile(r"(?<!\\)\|")  # a pipe not escaped as \|
    rows = [[c.strip().replace("\\|", "|") for c in cell.split(ln[1:-1])] for ln in lines]
    rows = [r for r in rows if not all(set(c) <= {"-", ":"} for c in r)]
    head, body = rows[0], rows[1:]
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in body)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def render_html(blocks: list[Block], out: Path) -> str:
    """The report as one self-contained HTML page (figures embedded as base64 PNG)."""
    from ..analysis.studies.base import table_markdown

    body = []
    for kind, value in blocks:
        if kind in ("h1", "h2", "h3", "h4"):
            body.append(f"<{kind}>{html.escape(value)}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{html.escape(value)}</p>")
        elif kind == "md":
            body.append(_md_table_to_html(value))
        elif kind == "table":
            body.append(_md_table_to_html(table_markdown(value)))
        elif kind in ("img", "figure"):
            path, caption = (value, figure_caption(value)) if kind == "img" else value
            path = Path(path) if kind == "img" else out / path
            data = base64.b64encode(path.read_bytes()).decode()
            caption = html.escape(caption)
            body.append(
                f'<figure><img alt="{caption}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>"
            )
    css = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0;font-size:13px}"
        "td,th{border:1px solid #ccc;padding:3px 6px}img{max-width:100%}"
        "figure{margin:1.5em 0}figcaption{font-size:13px;color:#333;margin-top:.3em}"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>par4_pino report</title>"
        f"<style>{css}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )
