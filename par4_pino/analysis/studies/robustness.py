r"""Robustness: a seeded Monte-Carlo over what a real robot adds (``par4 study robustness``).

Every controller — BA-TFFPD (widths by the bat algorithm on the nominal complete plant),
TFFPD, TFPD, CTC, and TFPD and CTC on the exact model — runs on the same sample of plants
(common random numbers: run k of every controller sees the same robot). The controllers keep
their nominal models; the plant (the exact closed chain, compiled) departs from them through a
:class:`~par4_pino.simulation.PlantVariation`:

=========================== ===================================================================
payload mass                U[0, 0.5] kg on the end-effector's axis
end-effector I_zz           + U[0, 3·10⁻⁴] kg m² (payload and tool; the default is 5·10⁻⁶)
Coulomb friction            U[0.5, 3] N m per joint, smooth (tanh, 0.01 rad/s)
viscous friction            U[0, 0.5] N m s/rad per joint
encoder                     2^b counts per joint revolution, b ~ U[20, 26]; velocity by
                            differencing the counts over one 10⁻⁴ s period
motor rotor inertia         U[0, 0.02] kg m² per joint, reflected (I_m N²)
torque bandwidth            first-order lag, T_a log-uniform in [5·10⁻⁵, 10⁻³] s
=========================== ===================================================================

The friction takes the place of eq (50)'s −2 sin θ̇ term; its 2 sin θ term stays. Two
protocols: the paper's (θ(0) = θ_d(0) − 0.2 rad; metrics for t ≥ 0.2 s, after the transient)
and a smooth start (θ(0) = θ_d(0); metrics over the whole cycle). Per run: RMS and maximum of
|e| and the peak |τ| applied in the window, per joint (the paper's protocol saturates every
actuator at the start, whatever the plant). The runs go through the optimisation
backends (``map_rows``: a chunk of plants per worker, each worker's compiled loop built once).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..comparison import CONTROLLER_SET
from ..figures import png_figure
from ._common import ba_widths, cached_loop, loop_key, quantiles, spearman
from .base import BatWidthsStudy, Block, fmt

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...params import RobotParameters
    from ...robot import Robot

__all__ = ["DISTRIBUTIONS", "PROTOCOLS", "RobustnessBatch", "RobustnessStudy", "sample_variations"]

#: The protocols: name → (initial offset [rad], start of the metrics window [s]).
PROTOCOLS = {"paper": (0.2, 0.2), "smooth": (0.0, 0.0)}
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
#: Metrics of one run: RMS |e| (4), max |e| (4), peak |τ| (4) in the window, plant ok (1).
N_METRICS = 13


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
            offset, _ = PROTOCOLS[self.protocol]
            return ClosedLoop(
                name,
                "complete",
                robot=Robot(self.robot),
                settings=SimulationSettings(initial_offset=offset, velocity_uncertainty=False),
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
        out = np.column_stack(
            [
                np.sqrt(np.mean(e**2, axis=1)),
                np.max(e, axis=1),
                np.max(np.abs(runs.tau[:, window]), axis=1),
                runs.ok.astype(float),
            ]
        )
        out[~runs.ok, :-1] = np.nan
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
            raise ValueError(f"runs must be at least 2, got {runs!r}")
        self.chunk = 20 if quick else 50
        self.controllers = list(CONTROLLER_SET) if controllers is None else list(controllers)
        bad = [c for c in self.controllers if c not in CONTROLLER_SET]
        if bad or not self.controllers:
            raise ValueError(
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
                rms, mx, tau = m[:, :4], m[:, 4:8], m[:, 8:12]
                worst_rms = np.max(rms, axis=1)
                results[protocol][label] = {
                    "rms": rms,
                    "max": mx,
                    "peak_tau": tau,
                    "ok": m[:, 12],
                    "worst_rms_quantiles": quantiles(worst_rms),
                    "worst_max_quantiles": quantiles(np.max(mx, axis=1)),
                    "peak_tau_quantiles": quantiles(np.max(tau, axis=1)),
                    "nominal_worst_rms": float(np.max(nominal[:4])),
                    "nominal_worst_max": float(np.max(nominal[4:8])),
                    "nominal_peak_tau": float(np.max(nominal[8:12])),
                    "failed": int(np.sum(m[:, 12] < 0.5)),
                    "sensitivity": {
                        name: spearman(_scalar(name, drawn[name]), worst_rms)
                        for name in DISTRIBUTIONS
                    },
                }
        pairs = {}
        for protocol, by in results.items():
            pairs[protocol] = {}
            if "BA-TFFPD" not in by:
                continue
            a = np.max(by["BA-TFFPD"]["rms"], axis=1)
            for other in self.controllers:
                if other == "BA-TFFPD":
                    continue
                b = np.max(by[other]["rms"], axis=1)
                both = np.isfinite(a) & np.isfinite(b)  # plants where neither run failed
                a2, b2 = a[both], b[both]
                tie = np.abs(a2 - b2) <= TIE * np.maximum(np.abs(a2), np.abs(b2))
                pairs[protocol][other] = {
                    "better": _fraction((a2 < b2) & ~tie),
                    "tie": _fraction(tie),
                    "worse": _fraction((a2 > b2) & ~tie),
                    "plants": int(both.sum()),
                }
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
        tr = self.robot.trajectory()
        chi0 = self.robot.forward_kinematics(tr.theta[0] - PROTOCOLS["paper"][0], guess=tr.chi[0])
        data = {
            "widths": done["widths"],
            "paper_start_phi": float(chi0[3] - tr.chi[0][3]),
            "results": results,
            "ba_tffpd_better_than": pairs,
            "payload_inertia_bins": bins,
            "median_rms_by_payload_inertia": by_izz,
            "sample": drawn,
        }
        return data, self._section(data, figures)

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
                data = [d[np.isfinite(d)] for d in data]
                ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
                ax.set_xticks(
                    range(1, len(labels) + 1),
                    [lab.replace(" (exact model)", "\n(exact)") for lab in labels],
                    fontsize=8,
                )
                log = key != "peak_tau" and any(d.size for d in data)  # all failed: linear
                ax.set(title=title, yscale="log" if log else "linear")
            window = PROTOCOLS[protocol][1]
            fig.suptitle(
                f"{self.runs} varied plants per controller, {protocol} protocol "
                f"(metrics for t ≥ {window:g} s; whiskers 5–95 %)"
            )
        return name

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        blocks: list[Block] = [
            (
                "p",
                f"{self.runs} plants drawn from the distributions below (seed {self.seed}), the "
                "same for every controller; the controllers keep their nominal models. "
                "Payload uniform in [0, 0.5] kg, end-effector I_zz + [0, 3·10⁻⁴] kg m², "
                "Coulomb friction [0.5, 3] N m and viscous [0, 0.5] N m s/rad per joint (in "
                "place of eq (50)'s −2 sin θ̇), encoder 2²⁰–2²⁶ counts per joint revolution "
                "with the velocity differenced over one 10⁻⁴ s period, rotor inertia "
                "[0, 0.02] kg m² per joint, torque lag 0.05–1 ms. Median [5 %–95 %] of the "
                "worst joint's metric over the runs that did not fail; a run fails when its "
                "plant leaves the working assembly mode (the sub-platforms meet on the screw: "
                "the robot as built would collide). The paper's protocol starts 0.2 rad below "
                "the reference on every joint: that is the end-effector turned by "
                f"{d['paper_start_phi']:.1f} rad ({d['paper_start_phi'] / (2 * np.pi):.1f} "
                "turns), which the transient "
                "must undo — cheap with a bare shaft, slow with a gripper's I_zz.",
            )
        ]
        for protocol, figure in zip(PROTOCOLS, figures):
            by = d["results"][protocol]
            window = PROTOCOLS[protocol][1]
            rows = [
                [
                    "controller",
                    f"RMS |e|, t ≥ {window:g} s [10⁻³ rad]: nominal",
                    "varied",
                    "max |e| [10⁻³ rad]: nominal",
                    "varied",
                    "peak |τ| in the window [N m]: varied",
                    "failed",
                ]
            ]
            for label, r in by.items():
                q, qm, qt = (
                    r["worst_rms_quantiles"],
                    r["worst_max_quantiles"],
                    r["peak_tau_quantiles"],
                )
                rows.append(
                    [
                        label,
                        fmt(1e3 * r["nominal_worst_rms"], ".3f"),
                        _q(q, 1e3),
                        fmt(1e3 * r["nominal_worst_max"], ".3f"),
                        _q(qm, 1e3),
                        _q(qt, 1.0, ".1f"),
                        str(r["failed"]),
                    ]
                )
            order = sorted(by, key=lambda k: by[k]["worst_rms_quantiles"][1])
            better = d["ba_tffpd_better_than"][protocol]
            sens = {label: _strongest(r["sensitivity"]) for label, r in by.items()}
            versus = ", ".join(
                f"{k} {100 * v['better']:.0f} / {100 * v['tie']:.0f} / {100 * v['worse']:.0f} % "
                f"(of {v['plants']})"
                for k, v in better.items()
            )
            strongest = "; ".join(
                f"{k}: {n.replace('_', ' ')} ({rho:+.2f})" for k, (n, rho) in sens.items()
            )
            paired = (
                f" BA-TFFPD against the others, plant by plant, on the plants where neither "
                f"failed (better / tie within {100 * TIE:.0f} % / worse): {versus}."
                if better
                else ""
            )
            blocks += [
                ("h3", f"{protocol.capitalize()} protocol"),
                ("table", rows),
                (
                    "p",
                    "Ranking by the median RMS: " + " < ".join(order) + "." + paired + " The "
                    "perturbation most correlated with the worst joint's RMS (Spearman): "
                    f"{strongest}.",
                ),
                ("table", _izz_table(d, protocol)),
                ("figure", (figure, f"Distributions over the varied plants, {protocol} protocol.")),
            ]
        return blocks


def _fraction(mask: np.ndarray) -> float:
    """The share of True in ``mask`` (NaN if it is empty: every plant failed)."""
    return float(np.mean(mask)) if mask.size else float("nan")


def _median_in(values: np.ndarray, mask: np.ndarray) -> float:
    v = np.asarray(values, dtype=float)[mask]
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else float("nan")


def _izz_table(d: dict[str, Any], protocol: str) -> list[list[str]]:
    """Median RMS of the worst joint by the payload's I_zz (the strongest perturbation)."""
    bins = d["payload_inertia_bins"]
    head = ["median RMS [10⁻³ rad] with a payload I_zz of"]
    head += [f"{1e4 * a:g}–{1e4 * b:g}·10⁻⁴ kg m²" for a, b in zip(bins[:-1], bins[1:])]
    rows = [head]
    for label, v in d["median_rms_by_payload_inertia"][protocol].items():
        rows.append([label, *(fmt(1e3 * x, ".3f") if x is not None else "—" for x in v)])
    return rows


def _strongest(sensitivity: dict[str, float]) -> tuple[str, float]:
    """The perturbation of the largest |rank correlation| (NaN ones last)."""
    return max(sensitivity.items(), key=lambda kv: abs(kv[1]) if np.isfinite(kv[1]) else -1.0)


def _q(q, scale: float, spec: str = ".3f") -> str:
    return f"{fmt(scale * q[1], spec)} [{fmt(scale * q[0], spec)}–{fmt(scale * q[2], spec)}]"


def _scalar(name: str, values: Any) -> np.ndarray:
    """One number per run of a drawn quantity (per-joint ones: their mean)."""
    v = np.asarray(values, dtype=float)
    return v.mean(axis=1) if v.ndim == 2 else v


def _ba_budget(quick: bool) -> tuple[int, int]:
    from ._common import BA_BUDGET

    return BA_BUDGET[bool(quick)]
