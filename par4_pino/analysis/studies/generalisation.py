r"""Generalisation: widths optimised on the paper's cycle, tested on other cycles and on a
smooth start (``par4 study generalisation``).

See docs/results-depend-on.md, §Generalisation
(Module notes: `par4_pino.analysis.studies.generalisation`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InvalidInputError
from ..figures import png_figure
from ._common import BA_BUDGET, ba_widths, bootstrap_ci
from .base import BatWidthsStudy, Block, fmt

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...robot import Robot

__all__ = ["GeneralisationStudy", "random_cycles"]

#: Protocols: name → (initial offset [rad], start of the post-transient window [s]).
PROTOCOLS = {"paper": (0.2, 0.1), "smooth": (0.0, 0.1)}
LABELS = ("BA-TFFPD", "TFFPD", "TFPD", "CTC")
#: Largest feedforward of an accepted cycle, as a fraction of the torque limit.
FEEDFORWARD_FRACTION = 0.8


def random_cycles(robot, n: int, seed: int, *, max_tries: int = 100) -> list[dict[str, Any]]:
    """``n`` seeded random cycles the robot can follow (see the module docstring), as
    :class:`~par4_pino.trajectory.PickAndPlaceSpec` fields.

    Raises:
        ValueError: fewer than ``n`` acceptable cycles in ``max_tries``·n draws.
    """
    from dataclasses import asdict

    from ...errors import Par4Error
    from ...trajectory import PickAndPlaceSpec

    rng = np.random.default_rng(seed)
    limit = min(robot.params.actuators.peak_torque) * FEEDFORWARD_FRACTION
    out: list[dict[str, Any]] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > max_tries * n:
            raise InvalidInputError(f"only {len(out)} of {n} random cycles are feasible")
        centre = np.array(
            [rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(-0.49, -0.41)]
        )
        length, angle = rng.uniform(0.20, 0.35), rng.uniform(0.0, math.pi)
        half = 0.5 * length * np.array([math.cos(angle), math.sin(angle), 0.0])
        spec = PickAndPlaceSpec(
            start=tuple(centre - half),
            end=tuple(centre + half),
            lift=rng.uniform(0.01, 0.04),
            rotation=rng.uniform(-2 * math.pi, 2 * math.pi),
        )
        try:
            tr = robot.trajectory(spec)
            if np.max(np.abs(robot.feedforward(tr))) > limit:
                continue
            robot.forward_kinematics(tr.theta[0] - PROTOCOLS["paper"][0], guess=tr.chi[0])
        except Par4Error:
            continue
        out.append(asdict(spec))
    return out


def _scores(theta, theta_d, t, window: float) -> dict[str, np.ndarray]:
    """Per run (axis 0): eq (48)'s max_after g, RMS and max |e| after ``window``, mean |e|."""
    e = theta - theta_d[None]
    after = t >= window - 1e-12
    return {
        "g": np.linalg.norm(np.max(np.abs(e[:, after]), axis=1), axis=1),
        "rms_after": np.sqrt(np.mean(e[:, after] ** 2, axis=(1, 2))),
        "max_after": np.max(np.abs(e[:, after]), axis=(1, 2)),
        "rms_whole": np.sqrt(np.mean(e**2, axis=(1, 2))),
        "mean_abs": np.mean(np.abs(e), axis=(1, 2)),
    }


class GeneralisationStudy(
    BatWidthsStudy, name="generalisation", title="Generalisation: other cycles, and a smooth start"
):
    """The study of the module docstring.

    Args:
        robot: the robot.
        cycles: the number of random cycles (default: 5 with ``quick``, else 24).
        **options: ``quick`` (5 cycles and a short BA run), ``seed`` (of the cycles and the
            bat algorithm), ``widths``, ``ba_dir`` (:class:`~.base.BatWidthsStudy`).
    """

    def __init__(self, robot: Robot, *, cycles: int | None = None, **options: Any) -> None:
        super().__init__(robot, **options)
        self.n_cycles = int(cycles) if cycles is not None else (5 if self.quick else 24)
        if self.n_cycles < 1:
            raise InvalidInputError(f"cycles must be at least 1, got {cycles!r}")

    def config(self) -> dict[str, Any]:
        return {
            "cycles": self.n_cycles,
            "seed": self.seed,
            "widths": self.widths,
            "ba_budget": None if self.widths else list(BA_BUDGET[self.quick]),
            "protocols": {k: list(v) for k, v in PROTOCOLS.items()},
            "initial_error_convention": "physical",
            "plant": "complete",
        }

    def tasks(self) -> list[str]:
        return ["widths", "cycles", *(f"cycle/{k}" for k in range(self.n_cycles + 1))]

    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        if key == "widths":
            if self.widths is not None:
                return {"widths": self.widths, "given": True}
            where = self.ba_dir if self.ba_dir is not None else self.out
            return ba_widths(
                self.robot.params, where, quick=self.quick, seed=self.seed, backend=backend
            )
        if key == "cycles":
            from dataclasses import asdict

            from ...trajectory import PickAndPlaceSpec

            return [
                asdict(PickAndPlaceSpec()),
                *random_cycles(self.robot, self.n_cycles, self.seed),
            ]
        k = int(key.split("/")[1])
        return self._run_cycle(done["cycles"][k], done["widths"]["widths"])

    def _run_cycle(self, spec: dict[str, Any], widths) -> dict[str, Any]:
        from ...control.fuzzy import DEFAULT_WIDTHS
        from ...simulation import ClosedLoop, SimulationSettings
        from ...trajectory import PickAndPlaceSpec

        tr = self.robot.trajectory(
            PickAndPlaceSpec(
                **{k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items()}
            )
        )
        out: dict[str, Any] = {
            "peak_feedforward": float(np.max(np.abs(self.robot.feedforward(tr))))
        }
        for protocol, (offset, window) in PROTOCOLS.items():
            settings = SimulationSettings(
                initial_offset=offset, initial_error_convention="physical"
            )

            def loop(name, settings=settings):
                return ClosedLoop(
                    name, "complete", robot=self.robot, trajectory=tr, settings=settings
                ).compiled()

            fuzzy = loop("tffpd").population(np.vstack([widths, np.asarray(DEFAULT_WIDTHS)]))
            thetas = [fuzzy.theta, loop("tfpd").run_theta()[None], loop("ctc").run_theta()[None]]
            theta = np.concatenate(thetas)
            s = _scores(theta, tr.theta, tr.t, window)
            out[protocol] = {
                label: {k: float(v[i]) for k, v in s.items()} for i, label in enumerate(LABELS)
            }
        return out

    # ------------------------------------------------------------------ outputs
    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        runs = [done[f"cycle/{k}"] for k in range(self.n_cycles + 1)]
        summary: dict[str, Any] = {}
        for protocol in PROTOCOLS:
            summary[protocol] = {}
            for metric in ("g", "rms_after", "rms_whole", "mean_abs"):
                random_ = runs[1:]
                vals = {
                    lab: np.array([r[protocol][lab][metric] for r in random_]) for lab in LABELS
                }
                ba = vals["BA-TFFPD"]
                summary[protocol][metric] = {
                    "default_cycle": {lab: runs[0][protocol][lab][metric] for lab in LABELS},
                    "median": {lab: float(np.median(v)) for lab, v in vals.items()},
                    "ratio_to_ba": {
                        lab: {
                            "median": float(np.median(ba / v)),
                            "ci95": bootstrap_ci(ba / v, seed=self.seed),
                            "ba_better": float(np.mean(ba < v * (1 - 1e-3))),
                            "ba_worse": float(np.mean(ba > v * (1 + 1e-3))),
                        }
                        for lab, v in vals.items()
                        if lab != "BA-TFFPD"
                    },
                }
        figures = [self._figure(runs, out)]
        data = {
            "widths": done["widths"],
            "cycles": done["cycles"],
            "runs": runs,
            "summary": summary,
        }
        return data, self._section(data, figures)

    def _figure(self, runs, out: Path) -> str:
        name = "generalisation.png"
        with png_figure(out / name, 1, 2, size=(12.0, 4.4)) as (fig, axes):
            for ax, (protocol, metric, title) in zip(
                axes,
                (
                    ("paper", "g", "paper's protocol: eq (48) g, t ≥ 0.1 s"),
                    ("smooth", "rms_whole", "smooth start: RMS |e| over the cycle"),
                ),
            ):
                x = np.arange(len(runs))
                for k, (lab, marker) in enumerate(zip(LABELS, "os^D")):
                    y = np.array([1e3 * r[protocol][lab][metric] for r in runs])
                    ax.plot(x + 0.12 * (k - 1.5), y, marker, ms=5, ls="none", label=lab)
                ax.set_xticks(x, ["paper", *(str(i) for i in range(1, len(runs)))], fontsize=7)
                ax.set(
                    xlabel="cycle (0: the paper's, then the random ones)",
                    ylabel="[10⁻³ rad]",
                    yscale="log",
                    title=title,
                )
            axes[0].legend(loc="upper left", fontsize=8)
        return name

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        s = d["summary"]
        n = self.n_cycles

        def row(protocol, metric, label_text):
            m = s[protocol][metric]
            cells = [label_text]
            for lab in LABELS:
                ours, typical = m["default_cycle"][lab], m["median"][lab]
                cells.append(f"{fmt(1e3 * ours, '.3f')} / {fmt(1e3 * typical, '.3f')}")
            return cells

        head = ["metric [10⁻³ rad]: paper's cycle / median of the random ones", *LABELS]
        rows = [
            head,
            row("paper", "g", "paper's protocol: g of eq (48), t ≥ 0.1 s (the objective)"),
            row("paper", "rms_after", "paper's protocol: RMS, t ≥ 0.1 s"),
            row("paper", "mean_abs", "paper's protocol: mean |e| over the cycle"),
            row("smooth", "rms_whole", "smooth start: RMS over the cycle"),
            row("smooth", "g", "smooth start: g of eq (48), t ≥ 0.1 s"),
        ]
        ratio_rows = [
            [
                "BA-TFFPD / other, per cycle",
                "protocol, metric",
                "median [95 % CI]",
                "BA better",
                "BA worse",
            ]
        ]
        for protocol, metric in (("paper", "g"), ("smooth", "rms_whole")):
            for lab, r in s[protocol][metric]["ratio_to_ba"].items():
                lo, hi = r["ci95"]
                ratio_rows.append(
                    [
                        lab,
                        f"{protocol}, {metric}",
                        f"{r['median']:.3f} [{lo:.3f}–{hi:.3f}]",
                        f"{100 * r['ba_better']:.0f} %",
                        f"{100 * r['ba_worse']:.0f} %",
                    ]
                )
        g = s["paper"]["g"]["ratio_to_ba"]
        sm = s["smooth"]["rms_whole"]["ratio_to_ba"]
        return [
            (
                "p",
                "The widths of BA-TFFPD were optimised on the paper's cycle and protocol (the "
                "0.2 rad initial error in the physical convention: every elbow raised); "
                f"{n} random cycles (seed {self.seed}) test them elsewhere, on the complete "
                "plant with eq (50). On the random cycles BA-TFFPD's objective is "
                f"{g['TFFPD']['median']:.3f}× the default widths' and {g['TFPD']['median']:.3f}× "
                f"plain TFPD's (medians of the per-cycle ratios).",
            ),
            ("table", rows),
            ("table", ratio_rows),
            (
                "p",
                "From a smooth start the fuzzy tuner has almost nothing to do: the errors stay "
                "near the centre of its universe, where the gains are the base gains; BA-TFFPD's "
                f"RMS is {sm['TFPD']['median']:.3f}× TFPD's. The paper's protocol, which "
                "starts every joint 0.2 rad off, is what the widths learn.",
            ),
            (
                "figure",
                (
                    figures[0],
                    "Per cycle: eq (48) after the transient (paper's protocol) "
                    "and the RMS error from a smooth start, every controller.",
                ),
            ),
        ]
