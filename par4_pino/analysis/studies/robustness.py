r"""Robustness: a seeded Monte-Carlo over what a real robot adds (``par4 study robustness``).

Eq (50)'s friction term replaced by a Coulomb-viscous law; failure rates with Wilson
intervals, quantiles over every run (a failure scored +inf).
See docs/results-depend-on.md, §Robustness
(Module notes: `par4_pino.analysis.studies.robustness`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InvalidInputError
from ..comparison import CONTROLLER_SET
from ..figures import png_figure
from ._common import (
    ba_widths,
    cached_loop,
    failure_rate,
    loop_key,
    quantiles_of_all,
    scores_of_all_runs,
    spearman,
)
from .base import BatWidthsStudy, Block, fmt

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...params import RobotParameters
    from ...robot import Robot

__all__ = [
    "DISTRIBUTIONS",
    "MIN_GAPS",
    "PROTOCOLS",
    "SCREW_TRAVELS",
    "RobustnessBatch",
    "RobustnessStudy",
    "interference_failures",
    "sample_variations",
]

#: The protocols: name → (initial error [rad], start of the metrics window [s], the initial
#: error's convention, :mod:`par4_pino.kinematics.senses`).
PROTOCOLS = {
    "paper": (0.2, 0.2, "physical"),
    "paper-coordinates": (0.2, 0.2, "coordinates"),
    "smooth": (0.0, 0.0, "physical"),
}
#: The interference limits swept after the fact [m]: the minimum gap between the
#: sub-platforms (at the robot's screw travel) and the screw travel (at its minimum gap);
#: the robot's own values are added.
MIN_GAPS = (1e-4, 5e-4, 2e-3, 5e-3, 1e-2)
SCREW_TRAVELS = (0.1, 0.15, 0.2, 0.3, 0.55)
#: The Monte-Carlo's distributions (see the module docstring): name → (kind, low, high).
DISTRIBUTIONS = {
    "payload_mass": ("uniform", 0.0, 0.5),
    "payload_inertia": ("uniform", 0.0, 3e-4),
    "coulomb": ("uniform", 0.5, 3.0),
    "viscous": ("uniform", 0.0, 0.5),
    "encoder_bits": ("uniform", 20.0, 26.0),
    "rotor_inertia": ("uniform", 0.0, 0.02),
    "torque_time_constant": ("loguniform", 5e-5, 1e-3),
}
_PER_JOINT = ("coulomb", "viscous", "rotor_inertia")
#: Two RMS values within this relative difference are a tie in the paired comparison.
TIE = 0.01
#: Metrics of one run: RMS |e| (4), max |e| (4), peak |τ| (4) in the window, plant ok (1),
#: the sub-platforms' smallest and largest gap over the run [m] (2), drift within tolerance (1).
N_METRICS = 16


def sample_variations(n: int, seed: int, n_joints: int = 4) -> tuple[np.ndarray, dict]:
    """``n`` plant variations drawn from :data:`DISTRIBUTIONS` (seeded):
    (n, PlantVariation.size) vectors and the drawn values by name."""
    from ...simulation import PlantVariation

    rng = np.random.default_rng(seed)
    drawn = {}
    for name, (kind, lo, hi) in DISTRIBUTIONS.items():
        shape = (n, n_joints) if name in _PER_JOINT else (n,)
        u = rng.random(shape)
        drawn[name] = lo + (hi - lo) * u if kind == "uniform" else lo * (hi / lo) ** u
    V = np.array(
        [
            PlantVariation(
                payload_mass=drawn["payload_mass"][k],
                payload_inertia=drawn["payload_inertia"][k],
                coulomb=drawn["coulomb"][k],
                viscous=drawn["viscous"][k],
                encoder_resolution=2 * np.pi / 2 ** drawn["encoder_bits"][k],
                rotor_inertia=drawn["rotor_inertia"][k],
                torque_time_constant=drawn["torque_time_constant"][k],
                differenced_velocity=True,
            ).vector(n_joints)
            for k in range(n)
        ]
    )
    return V, drawn


class RobustnessBatch:
    """The metrics of one controller on a chunk of plant variations (picklable: runs in the
    backends' workers, each building its compiled loop once).

    Args:
        robot: the robot's parameters.
        label: a controller of :data:`~par4_pino.analysis.comparison.CONTROLLER_SET`.
        widths: the BA widths (for BA-TFFPD).
        protocol: a key of :data:`PROTOCOLS`.
    """

    def __init__(self, robot: RobotParameters, label: str, widths: Any, protocol: str):
        self.robot = robot
        self.label = label
        self.widths = None if widths is None else [float(w) for w in widths]
        self.protocol = protocol

    def fingerprint(self) -> str:
        """Names the loop and the metrics (the per-process cache's key)."""
        return loop_key(
            robot=self.robot.fingerprint(),
            label=self.label,
            widths=self.widths,
            protocol=self.protocol,
        )

    def loop(self):
        """The compiled loop of the controller on the varied complete plant."""

        def build():
            from ...robot import Robot
            from ...simulation import ClosedLoop, PlantVariation, SimulationSettings

            name, optimised, model = CONTROLLER_SET[self.label]
            offset, _, convention = PROTOCOLS[self.protocol]
            settings = SimulationSettings(
                initial_offset=offset,
                velocity_uncertainty=False,
                initial_error_convention=convention,
            )
            return ClosedLoop(
                name,
                "complete",
                robot=Robot(self.robot),
                settings=settings,
                widths=self.widths if optimised else None,
                variation=PlantVariation(differenced_velocity=True),
                model=model,
            ).compiled()

        return cached_loop(self.fingerprint(), build)

    def __call__(self, V: np.ndarray) -> np.ndarray:
        """(P, :data:`N_METRICS`) for the variation rows ``V`` (P, n_variation)."""
        loop = self.loop()
        runs = loop.population(variations=V, torque=True)
        tr = loop.trajectory
        window = tr.t >= PROTOCOLS[self.protocol][1] - 1e-12
        e = np.abs(runs.theta - tr.theta[None])[:, window]
        drift_ok = runs.drift <= loop.loop.plant_kind.drift_tolerance
        out = np.column_stack(
            [
                np.sqrt(np.mean(e**2, axis=1)),
                np.max(e, axis=1),
                np.max(np.abs(runs.tau[:, window]), axis=1),
                runs.ok.astype(float),
                runs.gap,
                drift_ok.astype(float),
            ]
        )
        out[~runs.ok, :12] = np.nan
        return out


class RobustnessStudy(
    BatWidthsStudy,
    name="robustness",
    title="Robustness: payload, friction, encoder, rotor inertia, torque bandwidth",
):
    """The Monte-Carlo of the module docstring.

    Args:
        robot: the robot.
        runs: runs per controller and protocol (default: 20 with ``quick``, else 200).
        controllers: a subset of :data:`~par4_pino.analysis.comparison.CONTROLLER_SET`
            (default: every one).
        **options: ``quick`` (20 runs and a short BA run, 10 bats × 3 iterations; full:
            20 × 50), ``seed`` (of the sample and the bat algorithm), ``widths``, ``ba_dir``
            (:class:`~.base.BatWidthsStudy`).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        runs: int | None = None,
        controllers: Sequence[str] | None = None,
        **options: Any,
    ) -> None:
        super().__init__(robot, **options)
        quick = self.quick
        self.runs = int(runs) if runs is not None else (20 if quick else 200)
        if self.runs < 2:
            raise InvalidInputError(f"runs must be at least 2, got {runs!r}")
        self.chunk = 20 if quick else 50
        self.controllers = list(CONTROLLER_SET) if controllers is None else list(controllers)
        bad = [c for c in self.controllers if c not in CONTROLLER_SET]
        if bad or not self.controllers:
            raise InvalidInputError(
                f"controllers must be a non-empty subset of {', '.join(CONTROLLER_SET)}, got "
                f"{controllers!r}"
            )

    def config(self) -> dict[str, Any]:
        return {
            "runs": self.runs,
            "seed": self.seed,
            "chunk": self.chunk,
            "widths": self.widths,
            "ba_budget": None if self.widths else list(_ba_budget(self.quick)),
            "distributions": {k: list(v) for k, v in DISTRIBUTIONS.items()},
            "protocols": {k: list(v) for k, v in PROTOCOLS.items()},
            "controllers": self.controllers,
            "plant": "complete",
        }

    def tasks(self) -> list[str]:
        keys = ["widths"]
        for protocol in PROTOCOLS:
            for label in self.controllers:
                keys.append(f"nominal/{protocol}/{label}")
                keys += [f"mc/{protocol}/{label}/{i}" for i in range(0, self.runs, self.chunk)]
        return keys

    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        from ...simulation import PlantVariation

        if key == "widths":
            if self.widths is not None or "BA-TFFPD" not in self.controllers:
                return {"widths": self.widths, "given": True}
            where = self.ba_dir if self.ba_dir is not None else self.out
            return ba_widths(
                self.robot.params, where, quick=self.quick, seed=self.seed, backend=backend
            )
        kind, protocol, label, *rest = key.split("/")
        batch = RobustnessBatch(self.robot.params, label, done["widths"]["widths"], protocol)
        if kind == "nominal":
            V = PlantVariation(differenced_velocity=True).vector(4)[None]
        else:
            i0 = int(rest[0])
            V, _ = sample_variations(self.runs, self.seed)
            V = V[i0 : i0 + self.chunk]
        return backend.map_rows(batch, V)

    # ------------------------------------------------------------------ outputs
    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        _, drawn = sample_variations(self.runs, self.seed)
        limits = self.robot.params.gap_limits
        min_gaps = sorted({*MIN_GAPS, limits[0]})
        travels = sorted({*SCREW_TRAVELS, limits[1]})
        results: dict[str, dict[str, Any]] = {}
        for protocol in PROTOCOLS:
            results[protocol] = {}
            for label in self.controllers:
                rows = [
                    np.asarray(done[f"mc/{protocol}/{label}/{i}"], dtype=float)
                    for i in range(0, self.runs, self.chunk)
                ]
                m = np.vstack(rows)
                nominal = np.asarray(done[f"nominal/{protocol}/{label}"], dtype=float)[0]
                ok = m[:, 12] > 0.5
                rms, mx, tau = (scores_of_all_runs(m[:, k : k + 4], ok) for k in (0, 4, 8))
                worst_rms = np.max(rms, axis=1)
                nominal_ok = nominal[12] > 0.5
                nom = scores_of_all_runs(nominal[None, :12], [nominal_ok])[0]
                results[protocol][label] = {
                    "rms": rms,
                    "max": mx,
                    "peak_tau": tau,
                    "ok": m[:, 12],
                    "gap_range": m[:, 13:15],
                    "failures": failure_rate(ok),
                    "failed": int(np.sum(~ok)),
                    "worst_rms_quantiles": quantiles_of_all(worst_rms),
                    "worst_max_quantiles": quantiles_of_all(np.max(mx, axis=1)),
                    "peak_tau_quantiles": quantiles_of_all(np.max(tau, axis=1)),
                    "nominal_failed": not nominal_ok,
                    "nominal_worst_rms": float(np.max(nom[:4])),
                    "nominal_worst_max": float(np.max(nom[4:8])),
                    "nominal_peak_tau": float(np.max(nom[8:12])),
                    "sensitivity": {
                        name: spearman(_scalar(name, drawn[name]), _ranked(worst_rms))
                        for name in DISTRIBUTIONS
                    },
                    "interference_sweep": {
                        "min_gap": {
                            f"{g:g}": failure_rate(~interference_failures(m, g, limits[1]))
                            for g in min_gaps
                        },
                        "screw_travel": {
                            f"{t:g}": failure_rate(~interference_failures(m, limits[0], t))
                            for t in travels
                        },
                    },
                }
        pairs = {}
        rankings = {}
        for protocol, by in results.items():
            rankings[protocol] = sorted(
                by, key=lambda k: (by[k]["worst_rms_quantiles"][1], by[k]["failures"]["rate"])
            )
            pairs[protocol] = {}
            if "BA-TFFPD" not in by:
                continue
            a = np.max(by["BA-TFFPD"]["rms"], axis=1)
            for other in self.controllers:
                if other == "BA-TFFPD":
                    continue
                pairs[protocol][other] = _paired(a, np.max(by[other]["rms"], axis=1))
        figures = [self._figure(results, protocol, out) for protocol in PROTOCOLS]
        bins = np.linspace(0.0, DISTRIBUTIONS["payload_inertia"][2], 4)
        izz = np.asarray(drawn["payload_inertia"])
        by_izz = {}
        for protocol, by in results.items():
            by_izz[protocol] = {
                label: [
                    _median_in(np.max(r["rms"], axis=1), (izz >= a) & (izz < b))
                    for a, b in zip(bins[:-1], bins[1:])
                ]
                for label, r in by.items()
            }
        data = {
            "widths": done["widths"],
            "start_phi": self._start_phi(),
            "statistics": (
                "every run: failure rates with 95 % Wilson score intervals; quantiles over all "
                "runs with failures scored +inf (inverted-CDF order statistics)"
            ),
            "interference_limits": list(limits),
            "results": results,
            "rankings": rankings,
            "ba_tffpd_better_than": pairs,
            "payload_inertia_bins": bins,
            "median_rms_by_payload_inertia": by_izz,
            "sample": drawn,
        }
        return data, self._section(data, figures)

    def _start_phi(self) -> dict[str, float]:
        """φ(0) − φ_d(0) [rad] of each protocol's start: how far the start turns the
        end-effector."""
        from ...simulation import ClosedLoop, SimulationSettings

        phi = {}
        for protocol, (offset, _, convention) in PROTOCOLS.items():
            s = SimulationSettings(initial_offset=offset, initial_error_convention=convention)
            loop = ClosedLoop("tfpd", robot=self.robot, settings=s)
            phi[protocol] = float(loop.initial_state.chi[3] - loop.trajectory.chi[0][3])
        return phi

    def _figure(self, results, protocol: str, out: Path) -> str:
        name = f"robustness_{protocol}.png"
        labels = list(self.controllers)
        with png_figure(out / name, 1, 3, size=(14.0, 4.6)) as (fig, axes):
            for ax, (key, title, scale) in zip(
                axes,
                (
                    ("rms", "RMS |e|, worst joint [10⁻³ rad]", 1e3),
                    ("max", "max |e|, worst joint [10⁻³ rad]", 1e3),
                    ("peak_tau", "peak |τ| in the window, worst joint [N m]", 1.0),
                ),
            ):
                data = [
                    scale * np.max(np.asarray(results[protocol][k][key]), axis=1) for k in labels
                ]
                finite = np.concatenate([d[np.isfinite(d)] for d in data])
                log = key != "peak_tau" and finite.size > 0 and np.all(finite > 0)
                ceiling = (finite.max() * (3.0 if log else 1.2)) if finite.size else 1.0
                # every run drawn: a failed run at the ceiling (worse than every other)
                drawn = [np.where(np.isfinite(d), d, ceiling) for d in data]
                ax.boxplot(drawn, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
                ax.axhline(ceiling, color="0.5", ls="--", lw=0.8)
                for k, d in enumerate(data):
                    nf = int(np.sum(~np.isfinite(d)))
                    ax.annotate(
                        f"{nf}/{d.size} failed",
                        (k + 1, ceiling),
                        ha="center",
                        va="bottom",
                        fontsize=7,
                    )
                ax.set_xticks(
                    range(1, len(labels) + 1),
                    [lab.replace(" (exact model)", "\n(exact)") for lab in labels],
                    fontsize=8,
                )
                ax.set(title=title, yscale="log" if log else "linear")
            window = PROTOCOLS[protocol][1]
            fig.suptitle(
                f"{self.runs} varied plants per controller, {protocol} protocol "
                f"(metrics for t ≥ {window:g} s; every run, failures at the dashed line; "
                "whiskers 5–95 %)"
            )
        return name

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        phi = d["start_phi"]
        g_min, g_max = d["interference_limits"]
        blocks: list[Block] = [
            (
                "p",
                f"{self.runs} plants drawn from the distributions below (seed {self.seed}), the "
                "same for every controller; the controllers keep their nominal models. "
                "Payload uniform in [0, 0.5] kg, end-effector I_zz + [0, 3·10⁻⁴] kg m², "
                "Coulomb friction [0.5, 3] N m and viscous [0, 0.5] N m s/rad per joint (in "
                "place of eq (50)'s −2 sin θ̇), encoder 2²⁰–2²⁶ counts per joint revolution "
                "with the velocity differenced over one 10⁻⁴ s period, rotor inertia "
                "[0, 0.02] kg m² per joint, torque lag 0.05–1 ms. A run fails where its plant "
                "drifts, leaves the working assembly mode or breaks the interference limits "
                f"(the sub-platforms closer than {1e3 * g_min:g} mm or farther apart than "
                f"{1e3 * g_max:g} mm: the robot file's [interference], assumptions no source "
                "gives). Every figure counts every run: the failure rate with its 95 % Wilson "
                "interval, and the median [5 %–95 %] of the worst joint's metric over all runs "
                "with a failed run scored as worse than any other (+inf; 'failed' where a "
                "quantile falls among the failures). The paper's protocol raises every elbow "
                "by a 0.2 rad initial error (the physical convention: the end-effector starts "
                f"turned by {phi['paper']:+.2f} rad); the coordinates convention takes 0.2 rad "
                "off every joint coordinate, which, with the joints' alternating senses, is a "
                f"screw motion of {phi['paper-coordinates']:+.1f} rad "
                f"({phi['paper-coordinates'] / (2 * np.pi):+.1f} turns) that the transient must "
                "undo.",
            )
        ]
        for protocol, figure in zip(PROTOCOLS, figures):
            by = d["results"][protocol]
            offset, window, convention = PROTOCOLS[protocol]
            rows = [
                [
                    "controller",
                    f"RMS |e|, t ≥ {window:g} s [10⁻³ rad]: nominal",
                    "varied, all runs",
                    "max |e| [10⁻³ rad]: nominal",
                    "varied, all runs",
                    "peak |τ| in the window [N m], all runs",
                    "failed [95 % CI]",
                ]
            ]
            for label, r in by.items():
                f = r["failures"]
                rows.append(
                    [
                        label,
                        _v(1e3 * r["nominal_worst_rms"]),
                        _q(r["worst_rms_quantiles"], 1e3),
                        _v(1e3 * r["nominal_worst_max"]),
                        _q(r["worst_max_quantiles"], 1e3),
                        _q(r["peak_tau_quantiles"], 1.0, ".1f"),
                        f"{f['failed']}/{f['runs']} "
                        f"[{100 * f['ci95'][0]:.0f}–{100 * f['ci95'][1]:.0f} %]",
                    ]
                )
            better = d["ba_tffpd_better_than"][protocol]
            sens = {label: _strongest(r["sensitivity"]) for label, r in by.items()}
            versus = ", ".join(
                f"{k} {100 * v['better']:.0f} / {100 * v['tie']:.0f} / {100 * v['worse']:.0f} %"
                for k, v in better.items()
            )
            strongest = "; ".join(
                f"{k}: {n.replace('_', ' ')} ({rho:+.2f})" for k, (n, rho) in sens.items()
            )
            paired = (
                f" BA-TFFPD against the others, plant by plant over all {self.runs} plants "
                f"(better / tie within {100 * TIE:.0f} % or both failed / worse; a failure "
                f"loses to a run): {versus}."
                if better
                else ""
            )
            start = (
                "θ(0) = θ_d(0)"
                if offset == 0
                else f"initial error {offset:g} rad, {convention} convention"
            )
            blocks += [
                ("h3", f"{protocol.capitalize()} protocol ({start})"),
                ("table", rows),
                (
                    "p",
                    "Ranking by the median RMS over all runs (then the failure rate): "
                    + " < ".join(d["rankings"][protocol])
                    + "."
                    + paired
                    + " The perturbation most correlated with the worst joint's RMS "
                    f"(Spearman, all runs, failures ranked worst): {strongest}.",
                ),
                ("table", _izz_table(d, protocol)),
                ("table", _sweep_table(d, protocol)),
                ("figure", (figure, f"Distributions over the varied plants, {protocol} protocol.")),
            ]
        return blocks


def interference_failures(m: np.ndarray, min_gap: float, screw_travel: float) -> np.ndarray:
    """Which runs of the metrics ``m`` (P, :data:`N_METRICS`) fail under other interference
    limits [m]: a drift, a gap range not finite or outside (min_gap, screw_travel), (P,)."""
    m = np.asarray(m, dtype=float)
    lo, hi, drift_ok = m[:, 13], m[:, 14], m[:, 15] > 0.5
    with np.errstate(invalid="ignore"):
        inside = (lo > min_gap) & (hi < screw_travel)
    return ~(drift_ok & inside)


def _paired(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Plant by plant, a against b (+inf: failed): better / tie / worse shares over all
    plants; a failure loses to a run, two failures tie."""
    fa, fb = ~np.isfinite(a), ~np.isfinite(b)
    both = ~fa & ~fb
    with np.errstate(invalid="ignore"):
        close = np.abs(a - b) <= TIE * np.maximum(np.abs(a), np.abs(b))
    tie = (both & close) | (fa & fb)
    better = (both & (a < b) & ~tie) | (~fa & fb)
    worse = (both & (a > b) & ~tie) | (fa & ~fb)
    return {
        "better": _fraction(better),
        "tie": _fraction(tie),
        "worse": _fraction(worse),
        "plants": int(a.size),
        "both_ran": int(both.sum()),
    }


def _fraction(mask: np.ndarray) -> float:
    """The share of True in ``mask`` (NaN if it is empty)."""
    return float(np.mean(mask)) if mask.size else float("nan")


def _ranked(values: np.ndarray) -> np.ndarray:
    """Values for a rank correlation over every run: a failure (+inf) ranked worst."""
    v = np.asarray(values, dtype=float)
    return np.where(np.isfinite(v), v, np.finfo(float).max)


def _median_in(values: np.ndarray, mask: np.ndarray) -> float:
    """The median over the runs of ``mask``, failures (+inf) included (NaN if none)."""
    v = np.asarray(values, dtype=float)[mask]
    return quantiles_of_all(v, (0.5,))[0] if v.size else float("nan")


def _izz_table(d: dict[str, Any], protocol: str) -> list[list[str]]:
    """Median RMS of the worst joint by the payload's I_zz (the strongest perturbation)."""
    bins = d["payload_inertia_bins"]
    izz = np.asarray(d["sample"]["payload_inertia"])
    head = ["median RMS [10⁻³ rad] (failed/runs) with a payload I_zz of"]
    head += [f"{1e4 * a:g}–{1e4 * b:g}·10⁻⁴ kg m²" for a, b in zip(bins[:-1], bins[1:])]
    rows = [head]
    for label, v in d["median_rms_by_payload_inertia"][protocol].items():
        ok = np.asarray(d["results"][protocol][label]["ok"]) > 0.5
        cells = []
        for x, a, b in zip(v, bins[:-1], bins[1:]):
            inside = (izz >= a) & (izz < b)
            cells.append(f"{_v(1e3 * x)} ({int(np.sum(~ok & inside))}/{int(inside.sum())})")
        rows.append([label, *cells])
    return rows


def _sweep_table(d: dict[str, Any], protocol: str) -> list[list[str]]:
    """Failed runs under other interference limits (swept after the fact)."""
    by = d["results"][protocol]
    sweep = next(iter(by.values()))["interference_sweep"]
    gaps_, travels = list(sweep["min_gap"]), list(sweep["screw_travel"])
    g_min, g_max = d["interference_limits"]
    head = ["failed runs with the interference limits"]
    head += [f"min gap {1e3 * float(g):g} mm" for g in gaps_]
    head += [f"screw travel {1e3 * float(t):g} mm" for t in travels]
    rows = [head]
    for label, r in by.items():
        s = r["interference_sweep"]
        rows.append(
            [label]
            + [str(s["min_gap"][g]["failed"]) for g in gaps_]
            + [str(s["screw_travel"][t]["failed"]) for t in travels]
        )
    rows.append(
        [f"(the study's limits: {1e3 * g_min:g} mm, {1e3 * g_max:g} mm; the other held there)"]
        + [""] * (len(head) - 1)
    )
    return rows


def _strongest(sensitivity: dict[str, float]) -> tuple[str, float]:
    """The perturbation of the largest |rank correlation| (NaN ones last)."""
    return max(sensitivity.items(), key=lambda kv: abs(kv[1]) if np.isfinite(kv[1]) else -1.0)


def _v(x: float, spec: str = ".3f") -> str:
    """A score, or 'failed' for a failure (+inf)."""
    return "failed" if np.isposinf(x) else fmt(x, spec)


def _q(q, scale: float, spec: str = ".3f") -> str:
    return f"{_v(scale * q[1], spec)} [{_v(scale * q[0], spec)}–{_v(scale * q[2], spec)}]"


def _scalar(name: str, values: Any) -> np.ndarray:
    """One number per run of a drawn quantity (per-joint ones: their mean)."""
    v = np.asarray(values, dtype=float)
    return v.mean(axis=1) if v.ndim == 2 else v


def _ba_budget(quick: bool) -> tuple[int, int]:
    from ._common import BA_BUDGET

    return BA_BUDGET[bool(quick)]
