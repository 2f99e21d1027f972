r"""Evaluation of the simplified dynamic model against the complete one (§III-C, Figs 4–7).

Along the pick-and-place cycle: τ_simplified (eq 22), τ_complete (the Pinocchio closed
chain's exact inverse dynamics) and τ_lumped (the complete model with the simplified mass
distribution, equal to τ_simplified to ≤ 1e-8 relative), each (N, 4) [N m].
:func:`evaluate_models` returns a :class:`ModelEvaluation`, :func:`write_evaluation_figures`
draws Figs 4–7, :func:`error_budget` splits τ_complete − τ_lumped exactly into its physical
sources.

What the paper compares and reports: docs/results-depend-on.md, §Inertia (Module notes:
``par4_pino.analysis.model_evaluation``) and docs/paper-notes.md.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text, output_dir
from .._versions import versions
from ..errors import InvalidInputError
from ..trajectory import PickAndPlaceSpec, Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "LUMPED_RTOL",
    "PAPER_MAX_ERRORS",
    "JointError",
    "ModelEvaluation",
    "evaluate_models",
]

#: The paper's max absolute torque errors of joints 1–4 [N m] (§III-C, Fig. 7).
PAPER_MAX_ERRORS: tuple[float, float, float, float] = (0.8, 1.7, 0.9, 2.3)
#: Largest accepted max |τ_lumped − τ_simplified| / max |τ_simplified|.
LUMPED_RTOL = 1e-8
TABLE_CSV = "evaluation_table.csv"
TABLE_MARKDOWN = "evaluation_table.md"
SUMMARY_JSON = "evaluation.json"
DATA_NPZ = "evaluation.npz"

_UNITS = {
    "t": "s",
    "tau": "N m",
    "max_abs_error": "N m",
    "t_max_error": "s",
    "error_at_max": "N m",
    "paper_max_error": "N m",
    "max_abs_ddtheta": "rad/s^2",
    "t_max_ddtheta": "s",
    "abs_ddtheta_at_error": "rad/s^2",
    "t_nearest_ddtheta_peak": "s",
    "peak_abs_tau": "N m",
    "relative_error": "1",
}


def _local_peaks(a: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of a (N,) curve (plateaus: their first sample), sorted."""
    k = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    return np.union1d(k, [int(np.argmax(a))])


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class JointError:
    """One joint's row of the evaluation table (Fig. 7 and the paper's claim about it).

    Attributes:
        joint: 1-based joint number.
        max_abs_error: max over t of |τ_complete − τ_simplified| [N m].
        t_max_error: time of that maximum [s].
        error_at_max: τ_complete − τ_simplified there, signed [N m].
        max_abs_ddtheta: max over t of |θ̈_j| [rad/s²].
        t_max_ddtheta: time of that maximum [s].
        abs_ddtheta_at_error: |θ̈_j| at ``t_max_error`` [rad/s²].
        t_nearest_ddtheta_peak: time of the local maximum of |θ̈_j| nearest ``t_max_error``
            (a peak of θ̈_j of either sign) [s].
        peak_abs_tau: max over t of |τ_simplified,j| [N m].
        paper_max_error: the paper's max error for this joint [N m].
    """

    joint: int
    max_abs_error: float
    t_max_error: float
    error_at_max: float
    max_abs_ddtheta: float
    t_max_ddtheta: float
    abs_ddtheta_at_error: float
    t_nearest_ddtheta_peak: float
    peak_abs_tau: float
    paper_max_error: float

    @property
    def at_max_ddtheta(self) -> bool:
        """The paper's claim for this joint: the error peaks at the peak of max |θ̈_j|."""
        return self.t_nearest_ddtheta_peak == self.t_max_ddtheta

    @property
    def relative_error(self) -> float:
        """max |Δτ_j| / max |τ_simplified,j|."""
        return self.max_abs_error / self.peak_abs_tau if self.peak_abs_tau > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        """The row as plain data, with the derived columns."""
        return {
            **asdict(self),
            "at_max_ddtheta": self.at_max_ddtheta,
            "relative_error": self.relative_error,
        }


def _joint_errors(t, ddtheta, tau_s, tau_c, paper) -> tuple[JointError, ...]:
    diff = tau_c - tau_s
    rows = []
    for j in range(4):
        err, acc = np.abs(diff[:, j]), np.abs(ddtheta[:, j])
        k, ka = int(np.argmax(err)), int(np.argmax(acc))
        peaks = _local_peaks(acc)
        kn = int(peaks[np.argmin(np.abs(peaks - k))])
        rows.append(
            JointError(
                joint=j + 1,
                max_abs_error=float(err[k]),
                t_max_error=float(t[k]),
                error_at_max=float(diff[k, j]),
                max_abs_ddtheta=float(acc[ka]),
                t_max_ddtheta=float(t[ka]),
                abs_ddtheta_at_error=float(acc[k]),
                t_nearest_ddtheta_peak=float(t[kn]),
                peak_abs_tau=float(np.max(np.abs(tau_s[:, j]))),
                paper_max_error=float(paper[j]),
            )
        )
    return tuple(rows)


_TABLE_COLUMNS = (
    # (key, CSV header, Markdown header, format)
    ("joint", "joint", "joint", "d"),
    ("max_abs_error", "max_abs_error [N m]", "max \\|Δτ\\| [N m]", ".3f"),
    ("paper_max_error", "paper_max_error [N m]", "paper [N m]", ".1f"),
    ("t_max_error", "t_max_error [s]", "at t [s]", ".4f"),
    ("error_at_max", "error_at_max [N m]", "Δτ there [N m]", "+.3f"),
    ("relative_error", "relative_error [1]", "/ max \\|τ\\|", ".1%"),
    ("max_abs_ddtheta", "max_abs_ddtheta [rad/s^2]", "max \\|θ̈\\| [rad/s²]", ".1f"),
    ("t_max_ddtheta", "t_max_ddtheta [s]", "at t [s]", ".4f"),
    ("abs_ddtheta_at_error", "abs_ddtheta_at_error [rad/s^2]", "\\|θ̈\\| at error peak", ".1f"),
    ("t_nearest_ddtheta_peak", "t_nearest_ddtheta_peak [s]", "nearest θ̈ peak at t [s]", ".4f"),
    ("at_max_ddtheta", "at_max_ddtheta", "error at max \\|θ̈\\|?", ""),
    ("peak_abs_tau", "peak_abs_tau [N m]", "max \\|τ\\| [N m]", ".2f"),
)


@dataclass(frozen=True, eq=False)
class ModelEvaluation:
    """Simplified vs complete actuator torques along a trajectory (§III-C, Figs 4–7).

    Attributes:
        trajectory: the motion (t, χ, θ and derivatives, time-first).
        tau_simplified: τ of the simplified model (eq 22), (N, 4) [N m].
        tau_complete: τ of the complete closed-chain model, (N, 4) [N m].
        tau_lumped: τ of the complete model with lumped masses, (N, 4) [N m].
        robot: the robot's identity: name, source file, fingerprint, parameters.
        versions: versions of par4_pino, numpy, casadi and pinocchio that produced it.
        paper_max_errors: the paper's max errors of joints 1–4 [N m].
    """

    trajectory: Trajectory
    tau_simplified: np.ndarray
    tau_complete: np.ndarray
    tau_lumped: np.ndarray
    robot: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    paper_max_errors: tuple[float, ...] = PAPER_MAX_ERRORS

    def __post_init__(self):
        n = len(self.trajectory)
        for name in ("tau_simplified", "tau_complete", "tau_lumped"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n, 4):
                raise InvalidInputError(f"{name} must have shape ({n}, 4), got {a.shape}")
            object.__setattr__(self, name, a)
        if len(self.paper_max_errors) != 4:
            raise InvalidInputError(
                f"paper_max_errors must have 4 values, got {self.paper_max_errors}"
            )
        object.__setattr__(self, "paper_max_errors", tuple(map(float, self.paper_max_errors)))

    # --------------------------------------------------------------------- derived data
    @property
    def t(self) -> np.ndarray:
        """Sample times (N,) [s]."""
        return self.trajectory.t

    @property
    def difference(self) -> np.ndarray:
        """τ_complete − τ_simplified, (N, 4) [N m]."""
        return self.tau_complete - self.tau_simplified

    @property
    def abs_error(self) -> np.ndarray:
        """|τ_complete − τ_simplified|, (N, 4) [N m] (Fig. 7)."""
        return np.abs(self.difference)

    @cached_property
    def lumped_rel_diff(self) -> float:
        """max |τ_lumped − τ_simplified| / max |τ_simplified| (should be round-off)."""
        scale = float(np.max(np.abs(self.tau_simplified)))
        return float(np.max(np.abs(self.tau_lumped - self.tau_simplified))) / scale

    @property
    def lumped_ok(self) -> bool:
        """True if :attr:`lumped_rel_diff` ≤ :data:`LUMPED_RTOL`."""
        return self.lumped_rel_diff <= LUMPED_RTOL

    @cached_property
    def joints(self) -> tuple[JointError, ...]:
        """The table: one :class:`JointError` per joint 1–4."""
        return _joint_errors(
            self.t,
            self.trajectory.ddtheta,
            self.tau_simplified,
            self.tau_complete,
            self.paper_max_errors,
        )

    @property
    def max_abs_error(self) -> np.ndarray:
        """max |Δτ_j| per joint, (4,) [N m]."""
        return np.array([r.max_abs_error for r in self.joints])

    # --------------------------------------------------------------------- tables
    def table(self) -> list[dict[str, Any]]:
        """The table as one dict per joint (the columns of :meth:`table_csv`)."""
        return [r.to_dict() for r in self.joints]

    def table_csv(self) -> str:
        """The table as CSV: a header row with units, then one row per joint."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([c[1] for c in _TABLE_COLUMNS])
        for row in self.table():
            w.writerow([_csv_value(row[c[0]]) for c in _TABLE_COLUMNS])
        return buf.getvalue()

    def table_markdown(self) -> str:
        """The table as GitHub Markdown, with the lumped-model check below it."""
        lines = [
            "| " + " | ".join(c[2] for c in _TABLE_COLUMNS) + " |",
            "|" + "|".join("---:" for _ in _TABLE_COLUMNS) + "|",
        ]
        for row in self.table():
            cells = []
            for key, _, _, spec in _TABLE_COLUMNS:
                v = row[key]
                cells.append(("yes" if v else "no") if isinstance(v, bool) else format(v, spec))
            lines.append("| " + " | ".join(cells) + " |")
        lines += [
            "",
            f"Δτ = τ_complete − τ_simplified along {len(self.trajectory)} samples "
            f"(t = 0 … {self.t[-1]:g} s). Lumped complete model vs simplified model: max "
            f"relative difference {self.lumped_rel_diff:.1e} (tolerance {LUMPED_RTOL:g}, "
            f"{'ok' if self.lumped_ok else 'FAILED'}).",
        ]
        return "\n".join(lines) + "\n"

    def summary(self) -> list[str]:
        """A few readable lines: each joint's largest torque difference beside the paper's,
        and the lumped-model check."""
        n = len(self.trajectory)
        lines = [f"simplified vs complete model along {n} samples (t = 0 ... {self.t[-1]:g} s):"]
        for j in self.joints:
            lines.append(
                f"  joint {j.joint}: max |dtau| = {j.max_abs_error:.3f} N m at t = "
                f"{j.t_max_error:.4f} s ({100 * j.relative_error:.1f} % of its peak "
                f"{j.peak_abs_tau:.2f} N m; paper {j.paper_max_error:g} N m)"
            )
        verdict = "ok" if self.lumped_ok else "FAILED"
        lines.append(
            f"lumped complete model = simplified model to {self.lumped_rel_diff:.1e} "
            f"(relative; tolerance {LUMPED_RTOL:g}): {verdict}"
        )
        return lines

    # --------------------------------------------------------------------- persistence
    def to_dict(self, series: bool = False) -> dict[str, Any]:
        """Plain data for JSON: provenance, the lumped check, the table (and the series).

        Args:
            series: include t and the three torque series, (N,) and (N, 4) as lists.
        """
        d: dict[str, Any] = {
            "robot": self.robot,
            "versions": self.versions,
            "spec": asdict(self.trajectory.spec),
            "n_samples": len(self.trajectory),
            "lumped_check": {
                "max_rel_diff": self.lumped_rel_diff,
                "tolerance": LUMPED_RTOL,
                "ok": self.lumped_ok,
            },
            "paper_max_errors": list(self.paper_max_errors),
            "joints": self.table(),
            "units": _UNITS,
        }
        if series:
            d["series"] = {
                "t": self.t.tolist(),
                "tau_simplified": self.tau_simplified.tolist(),
                "tau_complete": self.tau_complete.tolist(),
                "tau_lumped": self.tau_lumped.tolist(),
            }
        return d

    def save(self, directory: str | os.PathLike) -> list[Path]:
        """Write the table (CSV, Markdown), a JSON summary and the data (npz) to ``directory``.

        Every file is written atomically; the directory is created if missing. Read back with
        :meth:`load`.

        Returns:
            The paths written: ``evaluation_table.csv``, ``evaluation_table.md``,
            ``evaluation.json``, ``evaluation.npz``.

        Raises:
            OutputError: a file or the directory cannot be written.
        """
        out = output_dir(directory)
        tr = self.trajectory
        buf = io.BytesIO()
        np.savez(
            buf,
            **{k: getattr(tr, k) for k in ("t", "chi", "dchi", "ddchi", "jerk")},
            **{k: getattr(tr, k) for k in ("theta", "dtheta", "ddtheta")},
            tau_simplified=self.tau_simplified,
            tau_complete=self.tau_complete,
            tau_lumped=self.tau_lumped,
        )
        summary = json.dumps(self.to_dict(), indent=2, ensure_ascii=False, allow_nan=False)
        return [
            atomic_write_text(out / TABLE_CSV, self.table_csv()),
            atomic_write_text(out / TABLE_MARKDOWN, self.table_markdown()),
            atomic_write_text(out / SUMMARY_JSON, summary + "\n"),
            atomic_write_bytes(out / DATA_NPZ, buf.getvalue()),
        ]

    @classmethod
    def load(cls, directory: str | os.PathLike) -> ModelEvaluation:
        """Read an evaluation written by :meth:`save`."""
        d = Path(directory)
        meta = json.loads((d / SUMMARY_JSON).read_text(encoding="utf-8"))
        with np.load(d / DATA_NPZ) as z:
            arrays = {k: z[k] for k in z.files}
        names = ("t", "chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
        tr = Trajectory(**{k: arrays[k] for k in names}, spec=PickAndPlaceSpec(**meta["spec"]))
        return cls(
            trajectory=tr,
            tau_simplified=arrays["tau_simplified"],
            tau_complete=arrays["tau_complete"],
            tau_lumped=arrays["tau_lumped"],
            robot=meta["robot"],
            versions=meta["versions"],
            paper_max_errors=tuple(meta["paper_max_errors"]),
        )


def _csv_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _robot_info(robot: Robot) -> dict[str, Any]:
    p = robot.params
    return {
        "name": p.name,
        "source": p.source,
        "fingerprint": p.fingerprint(),
        "parameters": p.to_dict(),
    }


def _complete_tau(model, tr: Trajectory) -> np.ndarray:
    return model.inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)


def evaluate_models(
    robot: Robot | None = None,
    trajectory: Trajectory | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> ModelEvaluation:
    """Simplified vs complete (and lumped complete) actuator torques along a trajectory.

    Args:
        robot: the robot (default: ``Robot.default()``).
        trajectory: the motion (default: ``robot.trajectory()``, the paper's cycle); it must
            belong to ``robot`` (its χ and θ satisfy eq 1).
        progress: called with one line before each stage.

    Raises:
        AssemblyError: a sample's χ and θ do not close the loops of ``robot``.
    """
    if robot is None:
        from ..robot import Robot

        robot = Robot.default()
    say = progress if progress is not None else (lambda _line: None)
    tr = robot.trajectory() if trajectory is None else trajectory
    say(f"simplified model (compiled) along {len(tr)} samples")
    tau_s = robot.feedforward(tr)
    say("complete model (Pinocchio closed chain), exact inverse dynamics")
    tau_c = _complete_tau(robot.complete_model(), tr)
    say("lumped complete model (the simplified model's masses), as a check")
    tau_l = _complete_tau(robot.complete_model(lumped=True), tr)
    return ModelEvaluation(
        trajectory=tr,
        tau_simplified=tau_s,
        tau_complete=tau_c,
        tau_lumped=tau_l,
        robot=_robot_info(robot),
        versions=versions(),
    )
