"""The figures of one saved closed-loop run (``par4 plot``): joint errors, torques, and the
end-effector's path against the reference."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .figures import joint_color, png_figure

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot
    from ..simulation import SimulationResult

__all__ = ["PATH_SAMPLES", "RUN_FIGURES", "end_effector_path", "write_run_figures"]

#: The figures of :func:`write_run_figures`, by file name.
RUN_FIGURES = ("joint_errors.png", "torques.png", "end_effector_path.png")
#: Samples of the path solved by forward kinematics (evenly spaced, both ends kept).
PATH_SAMPLES = 400


def end_effector_path(
    result: SimulationResult, robot: Robot, samples: int = PATH_SAMPLES
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, χ measured, χ reference) at up to ``samples`` evenly spaced samples of the run,
    by forward kinematics (eq 1) of θ and θ_d; times (M,) [s], poses (M, 4) [m, m, m, rad].

    Raises:
        ForwardKinematicsError, AssemblyModeError: a measured θ has no working assembly.
    """
    k = np.unique(np.linspace(0, len(result.t) - 1, min(samples, len(result.t))).astype(int))
    chi_d = robot.forward_kinematics(result.theta_d[k])
    chi = robot.forward_kinematics(result.theta[k], guess=chi_d)
    return result.t[k], chi, chi_d


def write_run_figures(
    result: SimulationResult, robot: Robot, directory: str | os.PathLike
) -> list[Path]:
    """Write :data:`RUN_FIGURES` of ``result`` into ``directory`` (PNG, each atomically).

    joint_errors.png: e = θ − θ_d per joint [1e-3 rad]; torques.png: τ applied and the
    feedforward τ_d (eq 31) per joint [N m]; end_effector_path.png: the lower sub-platform's
    centre (x, z) and φ(t), measured against the reference (:func:`end_effector_path`).
    """
    out = Path(directory)
    t, e = result.t, result.error
    name = result.name
    paths = []
    with png_figure(out / RUN_FIGURES[0], size=(7.0, 4.0)) as (fig, ax):
        for j in range(e.shape[1]):
            ax.plot(t, e[:, j] * 1e3, color=joint_color(j + 1), label=f"joint {j + 1}")
        ax.set(xlabel="t [s]", ylabel="e = θ − θ_d [1e-3 rad]", title=f"tracking error, {name}")
        ax.legend(loc="upper right")
    paths.append(out / RUN_FIGURES[0])
    with png_figure(out / RUN_FIGURES[1], 2, 2, size=(8.0, 5.5), sharex=True) as (fig, axes):
        for j, ax in enumerate(axes.flat):
            ax.plot(t, result.tau[:, j], color=joint_color(j + 1), label="τ applied")
            ax.plot(t, result.tau_d[:, j], "k--", lw=0.9, label="τ_d feedforward")
            ax.set(title=f"joint {j + 1}", ylabel="τ [N m]")
            if j >= 2:
                ax.set_xlabel("t [s]")
        axes.flat[0].legend(loc="upper right")
        fig.suptitle(f"actuator torques, {name}")
    paths.append(out / RUN_FIGURES[1])
    tp, chi, chi_d = end_effector_path(result, robot)
    with png_figure(out / RUN_FIGURES[2], 1, 2, size=(9.0, 4.0)) as (fig, axes):
        axes[0].plot(chi_d[:, 0], chi_d[:, 2], "k--", lw=0.9, label="reference")
        axes[0].plot(chi[:, 0], chi[:, 2], color=joint_color(1), label="measured")
        axes[0].set(xlabel="x [m]", ylabel="z [m]", title="path of the lower sub-platform")
        axes[0].legend(loc="best")
        axes[1].plot(tp, chi_d[:, 3], "k--", lw=0.9, label="reference")
        axes[1].plot(tp, chi[:, 3], color=joint_color(2), label="measured")
        axes[1].set(xlabel="t [s]", ylabel="φ [rad]", title="end-effector angle")
        fig.suptitle(f"end effector, {name}")
    paths.append(out / RUN_FIGURES[2])
    return paths
