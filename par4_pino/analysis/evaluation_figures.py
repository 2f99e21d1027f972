"""Figs 4–7 of the model evaluation (§III-C) as PNG files, from a
:class:`~.model_evaluation.ModelEvaluation`."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import output_dir
from .figures import (
    annotate_max,
    joint_color,
    merged_legend,
    png_figure,
)

if TYPE_CHECKING:  # pragma: no cover
    pass

from .model_evaluation import ModelEvaluation

__all__ = ["FIGURE_FILES", "write_evaluation_figures"]

#: Figure name -> PNG file written by :func:`write_evaluation_figures`.
FIGURE_FILES: dict[str, str] = {
    "fig4": "fig4_path.png",
    "fig5": "fig5_motion_profiles.png",
    "fig6": "fig6_torques.png",
    "fig7": "fig7_torque_error.png",
}


def _fig4(ev: ModelEvaluation, path: Path) -> None:
    tr, spec = ev.trajectory, ev.trajectory.spec
    p = tr.chi[:, :3] * 1e3  # mm
    with png_figure(path, size=(7.5, 5.0), subplot_kw={"projection": "3d"}) as (fig, ax):
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="0.2", lw=1.6, label="lower sub-platform centre")
        ticks = np.linspace(0, len(tr) - 1, 13).astype(int)
        arm = 12.0  # length of the orientation marks [mm]
        for n, k in enumerate(ticks):
            phi = tr.chi[k, 3]
            ax.plot(
                [p[k, 0], p[k, 0] + arm * math.cos(phi)],
                [p[k, 1], p[k, 1] + arm * math.sin(phi)],
                [p[k, 2], p[k, 2]],
                color=joint_color(4),
                lw=1.0,
                label="end-effector direction φ" if n == 0 else "_",
            )
        ax.scatter(
            *p[0], color=joint_color(3), s=40, marker="o", label="start (t = 0)", depthshade=False
        )
        ax.scatter(
            *p[-1],
            color=joint_color(1),
            s=40,
            marker="s",
            label=f"end (t = {tr.t[-1]:g} s)",
            depthshade=False,
        )
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]")
        ax.set_box_aspect((3.0, 1.2, 1.0))
        dx = float(np.linalg.norm(np.subtract(spec.end, spec.start))) * 1e3
        ax.set_title(
            f"Fig. 4: path of the end-effector (lower sub-platform centre)\n"
            f"{dx:.0f} mm horizontal, {spec.lift * 1e3:.0f} mm lift, "
            f"Δφ = {math.degrees(spec.rotation):.0f}°, T = {spec.duration:g} s"
        )
        ax.legend(loc="upper left")


def _fig5(ev: ModelEvaluation, path: Path) -> None:
    tr = ev.trajectory
    with png_figure(path, 2, 1, size=(8.0, 6.5), sharex=True) as (fig, axes):
        for ax, data, unit, title in (
            (axes[0], tr.dchi, "/s", "(a) velocity"),
            (axes[1], tr.ddchi, "/s²", "(b) acceleration"),
        ):
            for k, name in enumerate(("x", "y", "z")):
                ax.plot(tr.t, data[:, k], color=joint_color(k + 1), label=f"{name} [m{unit}]")
            ax.set_ylabel(f"x, y, z [m{unit}]")
            ax.set_title(f"Fig. 5{title}")
            twin = ax.twinx()
            twin.grid(False)
            twin.plot(tr.t, data[:, 3], "--", color=joint_color(4), label=f"φ [rad{unit}]")
            twin.set_ylabel(f"φ [rad{unit}]")
            merged_legend(ax, twin, loc="upper right")
        axes[1].set_xlabel("t [s]")
        fig.suptitle("Motion profiles of the end-effector along the cycle")


def _fig6(ev: ModelEvaluation, path: Path) -> None:
    with png_figure(path, 2, 2, size=(9.0, 6.0), sharex=True) as (fig, axes):
        for j, ax in enumerate(axes.flat):
            c = joint_color(j + 1)
            ax.plot(ev.t, ev.tau_simplified[:, j], "-", color=c, label="simplified (eq 22)")
            ax.plot(ev.t, ev.tau_complete[:, j], "--", color="black", lw=1.0, label="complete")
            ax.set_title(f"joint {j + 1}")
            ax.set_ylabel(f"τ{j + 1} [N m]")
            ax.legend(loc="best")
        for ax in axes[1]:
            ax.set_xlabel("t [s]")
        fig.suptitle("Fig. 6: actuator torques, simplified model (solid) vs complete (dashed)")


def _fig7(ev: ModelEvaluation, path: Path) -> None:
    err, acc = ev.abs_error, np.abs(ev.trajectory.ddtheta)
    with png_figure(path, 2, 2, size=(9.0, 6.0), sharex=True) as (fig, axes):
        for row, ax in zip(ev.joints, axes.flat):
            j = row.joint - 1
            twin = ax.twinx()
            twin.grid(False)
            twin.plot(ev.t, acc[:, j], color="0.6", lw=0.9, label=f"|θ̈{j + 1}| (right)")
            twin.set_ylabel("|θ̈| [rad/s²]", color="0.4")
            twin.axvline(row.t_max_ddtheta, color="0.4", ls=":", lw=1.0, label="max |θ̈|")
            ax.set_zorder(twin.get_zorder() + 1)
            ax.patch.set_visible(False)
            ax.plot(ev.t, err[:, j], color=joint_color(j + 1), label=f"|Δτ{j + 1}|")
            annotate_max(
                ax,
                ev.t,
                err[:, j],
                color=joint_color(j + 1),
                text=f"max {row.max_abs_error:.2f} N m at t = {row.t_max_error:.3f} s\n"
                f"(paper: {row.paper_max_error:g} N m)",
            )
            ax.set_ylim(0.0, 1.6 * row.max_abs_error)
            twin.set_ylim(0.0, 1.6 * row.max_abs_ddtheta)
            ax.set_title(f"joint {j + 1}")
            ax.set_ylabel(f"|Δτ{j + 1}| [N m]")
            left = row.t_max_error < 0.5 * (ev.t[0] + ev.t[-1])
            merged_legend(ax, twin, loc="upper right" if left else "upper left")
        for ax in axes[1]:
            ax.set_xlabel("t [s]")
        fig.suptitle("Fig. 7: absolute torque difference |τ_complete − τ_simplified|")


def write_evaluation_figures(evaluation: ModelEvaluation, out_dir: str | os.PathLike) -> list[Path]:
    """Draw Figs 4–7 of the evaluation as PNG files in ``out_dir`` (created if missing).

    Fig. 4: the 3-D path of the lower sub-platform centre with start and end marked (and the
    end-effector direction φ along it); Fig. 5: velocity and acceleration of x, y, z and φ;
    Fig. 6: the torques of both models per joint; Fig. 7: |Δτ| per joint with its maximum
    marked, and |θ̈_j| with its maximum for comparison. Each file is written atomically
    (names in :data:`FIGURE_FILES`), replacing an older one.

    Returns:
        The four paths, in figure order.

    Raises:
        OutputError: the directory or a file cannot be written.
    """
    out = output_dir(out_dir)
    paths = []
    for key, draw in (("fig4", _fig4), ("fig5", _fig5), ("fig6", _fig6), ("fig7", _fig7)):
        path = out / FIGURE_FILES[key]
        draw(evaluation, path)
        paths.append(path)
    return paths
