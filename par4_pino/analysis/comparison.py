"""The paper's controller comparison (§V, Table III, Figs 13–15) on both plants.

BA-TFFPD (optimised widths), TFFPD with the default widths of Fig. 9/10, TFPD and CTC are
each run on the simplified and on the complete plant in the §V setting, and their metrics
are tabulated beside the paper's Table III. On the complete plant two rows more run TFPD and
CTC on the exact model (``model="complete"``: the exact feedforward, and CTC's exact online
terms) in place of the paper's simplified one.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import format_figure
from ..control import uncertainty
from ..simulation import SimulationResult, SimulationSettings, simulate
from .figures import joint_color, png_figure

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot
    from ..trajectory import PickAndPlaceSpec, Trajectory

#: Table III of the paper: mean tracking error per joint [10⁻³ rad].
PAPER_TABLE_III = {
    "BA-TFFPD": (-0.41, 0.41, -0.44, 0.48),
    "TFPD": (-0.90, 0.94, -0.98, 0.98),
    "CTC": (-0.67, 0.63, -0.81, 0.70),
}
#: Convergence time of joint 2 stated in §V [s].
PAPER_CONVERGENCE_JOINT2 = {"BA-TFFPD": 0.0056, "CTC": 0.0089, "TFPD": 0.0147}
#: Line style of each controller in Figs 14–15: colour, dash pattern and a sparse marker, so
#: curves that lie on top of each other stay apart (and readable in grey print).
CONTROLLER_STYLES: dict[str, dict[str, Any]] = {
    "BA-TFFPD": {"color": "#1f77b4", "linestyle": "-", "marker": "o"},
    "TFFPD": {"color": "#ff7f0e", "linestyle": "--", "marker": "s"},
    "TFPD": {"color": "#2ca02c", "linestyle": "-.", "marker": "^"},
    "CTC": {"color": "#d62728", "linestyle": ":", "marker": "D"},
    "TFPD (exact model)": {"color": "#9467bd", "linestyle": (0, (5, 1, 1, 1)), "marker": "v"},
    "CTC (exact model)": {"color": "#8c564b", "linestyle": (0, (1, 2)), "marker": "P"},
}
#: Markers per curve in Figs 14–15 (at evenly spaced samples, offset per controller).
MARKERS_PER_CURVE = 12
#: The controllers compared: label → (controller name, uses the optimised widths, model).
CONTROLLER_SET = {
    "BA-TFFPD": ("tffpd", True, "simplified"),
    "TFFPD": ("tffpd", False, "simplified"),
    "TFPD": ("tfpd", False, "simplified"),
    "CTC": ("ctc", False, "simplified"),
    "TFPD (exact model)": ("tfpd", False, "complete"),
    "CTC (exact model)": ("ctc", False, "complete"),
}
#: The plants of the comparison (the numeric ``pinocchio`` plant is the same physics as the
#: compiled ``complete`` one, to 1e-6 rad, and ten times slower).
DEFAULT_PLANTS = ("simplified", "complete")


#: Unit of each column of :meth:`ControllerComparison.rows` (the CSV header's brackets).
TABLE_UNITS: dict[str, str] = {
    **{f"{p}_e{j}": "1e-3 rad" for p in ("mean", "paper", "mean_abs") for j in range(1, 5)},
    "mean_abs_e": "1e-3 rad",
    "rms_e": "1e-3 rad",
    "max_abs_e_after": "1e-3 rad",
    "conv_time_j2": "s",
    "conv_time_max": "s",
    "peak_torque": "N m",
    "saturation_time_max": "s",
    "controller_us_per_step": "us",
}


@dataclass(frozen=True)
class ControllerComparison:
    """Runs and metrics of every controller on every plant.

    Attributes:
        results: (label, plant) → :class:`SimulationResult`.
        widths: the optimised widths used for BA-TFFPD (None: BA-TFFPD not run).
    """

    results: dict[tuple[str, str], SimulationResult]
    widths: np.ndarray | None = None
    metrics: dict[tuple[str, str], Any] = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "metrics", {k: r.metrics() for k, r in self.results.items()})

    def rows(self) -> list[dict[str, Any]]:
        """One row per (controller, plant): the metrics, errors in 10⁻³ rad."""
        out = []
        for (label, plant), m in self.metrics.items():
            paper = PAPER_TABLE_III.get(label)
            out.append(
                {
                    "controller": label,
                    "plant": plant,
                    **{f"mean_e{j + 1}": 1e3 * m.mean_error[j] for j in range(4)},
                    **{f"mean_abs_e{j + 1}": 1e3 * m.mean_abs_error[j] for j in range(4)},
                    **{f"paper_e{j + 1}": (paper[j] if paper else None) for j in range(4)},
                    "mean_abs_e": 1e3 * float(np.mean(m.mean_abs_error)),
                    "rms_e": 1e3 * float(np.sqrt(np.mean(m.rms_error**2))),
                    "max_abs_e_after": 1e3 * float(np.max(m.max_abs_error_after)),
                    "conv_time_j2": float(m.convergence_time[1]),
                    "conv_time_max": float(np.max(m.convergence_time)),
                    "peak_torque": float(np.max(m.peak_torque)),
                    "saturation_time_max": float(np.max(m.saturation_time)),
                    "controller_us_per_step": m.controller_us_per_step,
                }
            )
        return out

    @property
    def convention(self) -> str:
        """The initial error's convention of the runs (:mod:`par4_pino.kinematics.senses`)."""
        any_run = next(iter(self.results.values()))
        return str(any_run.settings.get("initial_error_convention", "coordinates"))

    def table_markdown(self) -> str:
        """Table III beside the paper's, and the further metrics, as Markdown: the signed
        mean of e per joint (what Table III reports) and the mean of |e| per joint."""
        lines = [
            f"Initial error: {self.convention} convention. Signed mean e = mean of θ − θ_d "
            "(Table III's quantity); mean |e| = mean of |θ − θ_d|; both per joint over the "
            "whole cycle [10⁻³ rad].",
            "",
            "| controller | plant | signed mean e₁ | e₂ | e₃ | e₄ | mean abs(e)₁ | ₂ | ₃ | ₄ |"
            " paper (signed) e₁…e₄ | mean abs(e), joints | RMS | max abs(e), t ≥ 0.1 s |"
            " conv. time j2 [s] (paper) | peak τ [N m] | saturated [s] | controller µs/step |",
            "|" + "---|" * 18,
        ]
        for r in self.rows():
            paper = (
                ", ".join(f"{r[f'paper_e{j}']:+.2f}" for j in range(1, 5))
                if r["paper_e1"] is not None
                else "—"
            )
            pc = PAPER_CONVERGENCE_JOINT2.get(r["controller"])
            lines.append(
                f"| {r['controller']} | {r['plant']} | "
                + " | ".join(f"{r[f'mean_e{j}']:+.3f}" for j in range(1, 5))
                + " | "
                + " | ".join(f"{r[f'mean_abs_e{j}']:.3f}" for j in range(1, 5))
                + f" | {paper} | {r['mean_abs_e']:.3f} | {r['rms_e']:.3f} | "
                f"{r['max_abs_e_after']:.3f} | "
                f"{format_figure(r['conv_time_j2'], '.4f', 'not converged')}"
                + (f" ({pc})" if pc else "")
                + f" | {r['peak_torque']:.1f} | {r['saturation_time_max']:.4f} | "
                f"{format_figure(r['controller_us_per_step'], '.1f', 'n/a')} |"
            )
        return "\n".join(lines) + "\n"

    def table_csv(self) -> str:
        """The rows as CSV, each column's unit in its header (``mean_e1 [1e-3 rad]``); a
        figure that does not exist (a never-converged time, an unmeasured cost) is an empty
        cell, never ``nan``."""
        rows = self.rows()
        names = {k: f"{k} [{TABLE_UNITS[k]}]" if TABLE_UNITS.get(k) else k for k in rows[0]}
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(names.values()))
        w.writeheader()
        for r in rows:
            w.writerow(
                {
                    names[k]: (None if isinstance(v, float) and not np.isfinite(v) else v)
                    for k, v in r.items()
                }
            )
        return buf.getvalue()

    def to_dict(self) -> dict[str, Any]:
        """Plain data (strict JSON: a never-converged time is None): rows, widths, provenance
        and the paper's numbers."""
        any_run = next(iter(self.results.values()))
        rows = [
            {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()}
            for r in self.rows()
        ]
        return {
            "rows": rows,
            "robot": any_run.settings.get("robot"),
            "robot_fingerprint": any_run.settings.get("robot_fingerprint"),
            "initial_error_convention": self.convention,
            "versions": any_run.versions,
            "widths": None if self.widths is None else self.widths.tolist(),
            "paper_table_iii": PAPER_TABLE_III,
            "paper_convergence_joint2": PAPER_CONVERGENCE_JOINT2,
        }


def compare_controllers(
    robot: Robot | None = None,
    *,
    widths: np.ndarray | None = None,
    plants: tuple[str, ...] = DEFAULT_PLANTS,
    settings: SimulationSettings | None = None,
    trajectory: Trajectory | PickAndPlaceSpec | None = None,
    progress: Callable[[str, str], Any] | None = None,
) -> ControllerComparison:
    """Run BA-TFFPD (if ``widths`` is given), TFFPD, TFPD and CTC on each plant, and TFPD
    and CTC on the exact model on each plant but the simplified one.

    Args:
        robot: the robot (default robot if None).
        widths: optimised widths for BA-TFFPD; without them BA-TFFPD is left out.
        plants: plants to run on (:data:`DEFAULT_PLANTS`).
        settings: the §V setting.
        trajectory: the reference (default: the paper's cycle).
        progress: optional callable ``progress(label, plant)`` called before each run.
    """
    from ..robot import Robot

    robot = robot if robot is not None else Robot.default()
    traj = trajectory if trajectory is not None else robot.trajectory()
    results = {}
    for plant in plants:
        for label, (name, optimised, model) in CONTROLLER_SET.items():
            if (optimised and widths is None) or (model != "simplified" and plant == "simplified"):
                continue
            if progress is not None:
                progress(label, plant)
            results[(label, plant)] = simulate(
                name,
                plant,
                widths=widths if optimised else None,
                robot=robot,
                trajectory=traj,
                settings=settings,
                model=model,
            )
    return ControllerComparison(results=results, widths=widths)


def write_control_figures(comparison: ControllerComparison, out_dir: str | Path) -> list[Path]:
    """Figs 13 (uncertainty along the cycle), 14 (tracking) and 15 (tracking error) as PNG."""
    out = Path(out_dir)
    paths = []
    any_run = next(iter(comparison.results.values()))
    t = any_run.t
    f = uncertainty(any_run.theta_d, any_run.dtheta_d, any_run.settings["uncertainty"])
    p = out / "fig13_uncertainty.png"
    with png_figure(p, size=(7, 4)) as (fig, ax):
        for j in range(4):
            ax.plot(t, f[:, j], color=joint_color(j + 1), label=f"joint {j + 1}")
        ax.set(
            xlabel="t [s]",
            ylabel="f [N m]",
            title="Fig. 13: un-modelled uncertainty (eq 50) along the reference",
        )
        ax.legend()
    paths.append(p)
    plants = list(dict.fromkeys(pl for _, pl in comparison.results))
    for plant in plants:
        runs = {lab: r for (lab, pl), r in comparison.results.items() if pl == plant}
        for fig_no, what in ((14, "tracking"), (15, "error")):
            p = out / f"fig{fig_no}_{what}_{plant}.png"
            with png_figure(p, 2, 2, size=(10, 7.0), sharex=True) as (fig, axes):
                for j, ax in enumerate(axes.ravel()):
                    if what == "tracking":
                        ax.plot(
                            t,
                            np.degrees(any_run.theta_d[:, j]),
                            "k",
                            lw=2.5,
                            alpha=0.35,
                            label="reference",
                        )
                    for k, (lab, r) in enumerate(runs.items()):
                        y = np.degrees(r.theta[:, j]) if what == "tracking" else 1e3 * r.error[:, j]
                        ax.plot(r.t, y, lw=1.2, ms=4, **_curve_style(lab, k, len(runs), len(y)))
                    ax.set(
                        title=f"joint {j + 1}",
                        ylabel="θ [deg]" if what == "tracking" else "e [10⁻³ rad]",
                    )
                    if what == "error":
                        ax.set_ylim(-10, 10)
                    if j >= 2:
                        ax.set_xlabel("t [s]")
                fig.suptitle(
                    f"Fig. {fig_no}: {'tracking' if what == 'tracking' else 'tracking error'}"
                    f" per joint ({plant} plant)"
                )
                # one legend for the four panels, below them
                handles, labels = axes[0, 0].get_legend_handles_labels()
                fig.legend(handles, labels, loc="outside lower center", ncols=len(labels))
            paths.append(p)
    return paths


def _curve_style(label: str, k: int, n_curves: int, n_samples: int) -> dict[str, Any]:
    """Line style of controller ``label`` (the k-th of ``n_curves``): its colour, dashes and
    markers, the markers staggered between the controllers so they do not coincide."""
    style = dict(CONTROLLER_STYLES.get(label, {"linestyle": "-", "marker": "x"}))
    step = max(1, n_samples // MARKERS_PER_CURVE)
    style["markevery"] = (int(step * k / max(n_curves, 1)), step)
    return {"label": label, **style}


def write_convergence_figure(history_best: np.ndarray, path: str | Path) -> Path:
    """The best objective per bat-algorithm iteration (PNG)."""
    path = Path(path)
    with png_figure(path, size=(6, 4)) as (fig, ax):
        h = np.asarray(history_best, dtype=float)
        ax.plot(np.arange(h.size), h, "o-", ms=3)
        ax.set(xlabel="iteration", ylabel="best g (eq 48)", title="Bat algorithm: best objective")
    return path


__all__ = [
    "CONTROLLER_SET",
    "DEFAULT_PLANTS",
    "CONTROLLER_STYLES",
    "PAPER_CONVERGENCE_JOINT2",
    "PAPER_TABLE_III",
    "ControllerComparison",
    "compare_controllers",
    "write_control_figures",
    "write_convergence_figure",
]
