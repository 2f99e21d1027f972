r"""The model evaluation (§III-C, Fig. 7) against what the paper does not give
(``par4 study inertia``): the end-effector's I_zz, the rods' inertia model, the rods' radius.

The torque differences of Fig. 7 (eq 22 against the complete model), linear in I_zz, the
rods' mass distribution and radius.
See docs/results-depend-on.md, §Inertia
(Module notes: `par4_pino.analysis.studies.inertia`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..evaluation import PAPER_MAX_ERRORS
from ..figures import joint_color, png_figure
from .base import Block, Study, fmt, joints

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend

__all__ = ["InertiaStudy", "REVIEW_IZZ"]

#: The review's table: peak |Δτ| per joint [N m] at three values of I_zz [kg m²].
REVIEW_IZZ = {
    5e-6: (0.60, 0.43, 0.62, 0.60),
    1e-4: (0.15, 0.35, 1.22, 1.14),
    3e-4: (1.40, 1.54, 2.50, 2.36),
}
I_UNIT = 1e-4  # I_1 [kg m²]
R_UNIT = 0.01  # r_1 [m]


def _tau(params, trajectory, lumped: bool = False) -> np.ndarray:
    from ...complete import CompleteModel

    tr = trajectory
    return CompleteModel(params, lumped=lumped).inverse_dynamics(
        tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi
    )


def _with(params, *, izz=None, rod_radius=None, inner_radius=None):
    a, p = params.arms, params.platform
    return replace(
        params,
        arms=replace(
            a,
            rod_radius=a.rod_radius if rod_radius is None else rod_radius,
            inner_radius=a.inner_radius if inner_radius is None else inner_radius,
        ),
        platform=replace(p, shaft_inertia=p.shaft_inertia if izz is None else izz),
    )


class InertiaStudy(
    Study,
    name="inertia",
    title="Inertia: the model evaluation against what the paper does not give",
):
    """Peak torque difference against I_zz, the rods' end-mass fraction and radius.

    Args:
        robot: the robot.
        quick: coarser grids and fewer direct checks.
    """

    def grids(self) -> dict[str, list[float]]:
        """The swept values: I_zz [kg m²], end-mass fraction f [1], rod radius r [m]."""
        n = 17 if self.quick else 41
        izz = [0.0, *np.geomspace(1e-7, 1e-3, n).tolist(), *REVIEW_IZZ]
        return {
            "izz": sorted(set(izz)),
            "end_fraction": np.linspace(0.0, 1.0, 11 if self.quick else 21).tolist(),
            "rod_radius": np.linspace(0.0, 0.02, 9 if self.quick else 21).tolist(),
        }

    def config(self) -> dict[str, Any]:
        return {"grids": self.grids(), "checks": 2 if self.quick else 6, "trajectory": "paper"}

    def tasks(self) -> list[str]:
        return ["sweep"]

    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        p = self.robot.params
        tr = self.robot.trajectory()
        tau_s = self.robot.feedforward(tr)
        base = _with(p, izz=0.0, rod_radius=0.0, inner_radius=0.0)
        t0 = _tau(base, tr)
        parts = {
            "rods": _tau(p, tr, lumped=True) - t0,
            "izz": _tau(_with(base, izz=I_UNIT), tr) - t0,
            "radius": _tau(_with(base, rod_radius=R_UNIT), tr) - t0,
            "arms": _tau(_with(base, inner_radius=p.arms.inner_radius), tr) - t0,
        }

        def model(izz, f, r):
            return (
                t0
                + f * parts["rods"]
                + (izz / I_UNIT) * parts["izz"]
                + (r / R_UNIT) ** 2 * parts["radius"]
                + parts["arms"]
            )

        def peaks(tau):
            return np.max(np.abs(tau - tau_s), axis=0)

        # direct checks of the linear formula: the default robot and seeded random variants
        rng = np.random.default_rng(0)
        checks = [(p.platform.shaft_inertia, p.arms.rod_radius)]
        for _ in range(self.config()["checks"] - 1):
            checks.append((float(10 ** rng.uniform(-7, -3)), float(rng.uniform(0, 0.02))))
        residual = 0.0
        for izz, r in checks:
            direct = _tau(_with(p, izz=izz, rod_radius=r), tr)
            residual = max(residual, float(np.max(np.abs(direct - model(izz, 0.0, r)))))
        g = self.grids()
        I0, r0 = p.platform.shaft_inertia, p.arms.rod_radius
        izz_peaks = [peaks(model(i, 0.0, r0)) for i in g["izz"]]
        f_peaks = [peaks(model(I0, f, r0)) for f in g["end_fraction"]]
        r_peaks = [peaks(model(I0, 0.0, r)) for r in g["rod_radius"]]
        # the paper's pattern: the best fit over the three parameters
        fit_izz = np.concatenate([[0.0], np.geomspace(1e-6, 1e-3, 49 if not self.quick else 25)])
        fit_f = np.linspace(0.0, 1.0, 11)
        fit_r = np.linspace(0.0, 0.02, 5)
        paper = np.asarray(PAPER_MAX_ERRORS)
        best = None
        grid_err = np.zeros((fit_izz.size, fit_f.size))
        ratio_max = 0.0
        for a, izz in enumerate(fit_izz):
            for b, f in enumerate(fit_f):
                errs = []
                for r in fit_r:
                    pk = peaks(model(izz, f, r))
                    err = float(np.sqrt(np.mean(np.log(pk / paper) ** 2)))
                    errs.append(err)
                    ratio = float((pk[1] + pk[3]) / (pk[0] + pk[2]))
                    ratio_max = max(ratio_max, ratio)
                    if best is None or err < best["log_rms"]:
                        best = {
                            "izz": izz,
                            "end_fraction": f,
                            "rod_radius": r,
                            "log_rms": err,
                            "peaks": pk,
                            "even_odd_ratio": ratio,
                        }
                grid_err[a, b] = min(errs)
        # where the peaks of the default robot occur, and the apparent mass of I_zz
        h = p.platform.screw_lead
        return {
            "grids": g,
            "izz_peaks": izz_peaks,
            "end_fraction_peaks": f_peaks,
            "rod_radius_peaks": r_peaks,
            "default": {"izz": I0, "rod_radius": r0, "peaks": peaks(model(I0, 0.0, r0))},
            "linear_residual": residual,
            "checks": checks,
            "fit": {
                "izz": fit_izz,
                "end_fraction": fit_f,
                "rod_radius": fit_r,
                "log_rms": grid_err,
                "best": best,
                "even_odd_ratio_max": ratio_max,
            },
            "apparent_mass_per_izz": (2 * np.pi / h) ** 2,
            "screw_lead": h,
            "peak_tau_simplified": np.max(np.abs(tau_s), axis=0),
        }

    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        d = done["sweep"]
        figures = [self._fig_sweeps(d, out), self._fig_fit(d, out)]
        g = d["grids"]
        review = []
        for izz, theirs in REVIEW_IZZ.items():
            k = g["izz"].index(izz)
            review.append({"izz": izz, "ours": d["izz_peaks"][k], "review": list(theirs)})
        data = {**d, "review": review, "paper_max_errors": list(PAPER_MAX_ERRORS)}
        return data, self._section(data, figures)

    def _fig_sweeps(self, d, out: Path) -> str:
        name = "inertia_sweeps.png"
        g = d["grids"]
        panels = (
            ("izz", "izz_peaks", "end-effector I_zz [kg m²]", "log"),
            ("end_fraction", "end_fraction_peaks", "rod mass fraction at the ends f", "linear"),
            ("rod_radius", "rod_radius_peaks", "rod radius [mm]", "linear"),
        )
        with png_figure(out / name, 1, 3, size=(13.0, 4.2), sharey=True) as (fig, axes):
            for ax, (key, peaks_key, label, scale) in zip(axes, panels):
                x = np.asarray(g[key], dtype=float)
                y = np.asarray(d[peaks_key])
                if key == "rod_radius":
                    x = 1e3 * x
                keep = x > 0 if scale == "log" else np.ones_like(x, bool)
                for j in range(4):
                    ax.plot(x[keep], y[keep, j], color=joint_color(j + 1), label=f"joint {j + 1}")
                    ax.axhline(PAPER_MAX_ERRORS[j], color=joint_color(j + 1), ls=":", lw=1)
                ax.set(xscale=scale, xlabel=label)
            axes[0].axvline(d["default"]["izz"], color="0.4", ls="--", lw=1, label="our default")
            axes[0].set(
                ylabel="peak |τ_complete − τ_simplified| [N m]",
                title="Fig. 7's peaks (dotted: the paper's)",
            )
            axes[1].set(title="rods: 0 uniform … 1 lumped (Fig. 3)")
            axes[2].set(title="rods' radius (uniform rods)")
            axes[0].legend(loc="upper left", fontsize=8)
        return name

    def _fig_fit(self, d, out: Path) -> str:
        name = "inertia_fit.png"
        fit = d["fit"]
        izz = np.asarray(fit["izz"], dtype=float)
        f = np.asarray(fit["end_fraction"], dtype=float)
        err = np.asarray(fit["log_rms"], dtype=float)
        with png_figure(out / name, size=(7.0, 4.4)) as (fig, ax):
            x = np.where(izz > 0, izz, izz[1] / 2)
            mesh = ax.pcolormesh(x, f, err.T, shading="nearest", cmap="viridis_r")
            fig.colorbar(mesh, ax=ax, label="RMS of log(ours/paper) over the joints")
            b = fit["best"]
            ax.plot(max(b["izz"], x[0]), b["end_fraction"], "r*", ms=12, label="best fit")
            ax.set(
                xscale="log",
                xlabel="end-effector I_zz [kg m²]",
                ylabel="rod mass fraction at the ends f",
                title="How close can Fig. 7's peaks come to the paper's?",
            )
            ax.legend(loc="upper left")
        return name

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        g = d["grids"]
        mass = d["apparent_mass_per_izz"]
        rows = [
            [
                "I_zz [kg m²]",
                "apparent mass I_zz(2π/h)² [kg]",
                "ours: peak |Δτ| joints 1–4 [N m]",
                "the review's",
            ]
        ]
        for r in d["review"]:
            rows.append(
                [
                    f"{r['izz']:.0e}",
                    fmt(r["izz"] * mass, ".2f"),
                    joints(r["ours"]),
                    joints(r["review"]),
                ]
            )
        rows.append(["paper (its unknown robot)", "—", joints(d["paper_max_errors"], ".1f"), "—"])
        f_peaks = np.asarray(d["end_fraction_peaks"])
        r_peaks = np.asarray(d["rod_radius_peaks"])
        b = d["fit"]["best"]
        izz_peaks = np.asarray(d["izz_peaks"])
        izz = np.asarray(g["izz"])
        k_min = np.argmin(izz_peaks, axis=0)  # per joint: the I_zz of its smallest peak
        falls = [j for j in range(4) if izz_peaks[k_min[j], j] < 0.8 * izz_peaks[0, j]]
        dips = ", ".join(
            f"joint {j + 1} to {izz_peaks[k_min[j], j]:.2f} N m at {izz[k_min[j]]:.0e}"
            for j in falls
        )
        k3 = list(izz).index(3e-4)
        odd, even = izz_peaks[k3, [0, 1]].sum(), izz_peaks[k3, [2, 3]].sum()
        return [
            (
                "p",
                "Peak torque difference between the complete and the simplified model along "
                "the paper's cycle (Fig. 7), as the three inertial quantities the paper does "
                "not give are varied. The complete model's inverse dynamics are linear in "
                "them, so one evaluation per source gives every combination; direct "
                f"evaluations of the complete model at {len(d['checks'])} points agree to "
                f"{d['linear_residual']:.1e} N m.",
            ),
            ("table", rows),
            (
                "p",
                "The end-effector's I_zz dominates: the screw of lead "
                f"h = {1e3 * d['screw_lead']:.0f} mm turns it into an apparent mass "
                f"I_zz(2π/h)² = {mass:.0f} m⁻²·I_zz on the relative vertical motion of the "
                "sub-platforms. That term opposes the rods' on some joints and adds to it on "
                f"the others: the peaks first fall ({dips or 'on no joint'}) and then grow on "
                'every joint, from 1.4 to 2.5 N m at 3·10⁻⁴ kg m². "The difference is the rod '
                'inertia" holds only for a small I_zz such as our default 5·10⁻⁶ kg m² (a bare '
                "shaft); with a gripper the end-effector's rotation takes over.",
            ),
            (
                "p",
                "The rods' inertia model: with a fraction f of each rod's mass at its ends "
                "(ball-joint cups), the peaks fall almost in proportion to 1 − f, from "
                f"{joints(f_peaks[0])} N m (uniform rods) to {joints(f_peaks[-1])} N m at "
                "f = 1, where only the end-effector's I_zz is left (the paper's Fig. 3 "
                "model). The rods' radius (0 to 20 mm) moves the peaks by at most "
                f"{np.max(np.abs(r_peaks - r_peaks[0])):.3f} N m.",
            ),
            (
                "figure",
                (
                    figures[0],
                    "Peak |Δτ| per joint against I_zz, the rods' end-mass "
                    "fraction and radius; dotted: the paper's 0.8, 1.7, 0.9, 2.3 N m.",
                ),
            ),
            (
                "p",
                "Which values reproduce the paper's pattern (joints 2 and 4 two to three times "
                "joints 1 and 3)? None: over I_zz ∈ [0, 10⁻³] kg m², f ∈ [0, 1] and r ∈ [0, 20] mm "
                "the ratio (peak₂ + peak₄)/(peak₁ + peak₃) never exceeds "
                f"{d['fit']['even_odd_ratio_max']:.2f} (paper: 2.35). The closest peaks "
                f"(RMS of log ratios {b['log_rms']:.2f}) are {joints(b['peaks'])} N m at "
                f"I_zz = {b['izz']:.1e} kg m², f = {b['end_fraction']:.1f}, "
                f"r = {1e3 * b['rod_radius']:.0f} mm: the paper's magnitude, not its pattern. "
                "The asymmetry our robot does show at a large I_zz is between the limbs on the "
                f"y < 0 side (3, 4) and those on the y > 0 side (1, 2): {even:.2f} against "
                f"{odd:.2f} N m summed at 3·10⁻⁴ kg m², not between the sub-platforms (1, 3 "
                "upper; 2, 4 lower). The paper's pattern belongs to its geometry and Simscape "
                "model, which it does not give.",
            ),
            (
                "figure",
                (
                    figures[1],
                    "Distance of our peaks from the paper's over I_zz and the "
                    "rods' end-mass fraction (best rod radius at each point).",
                ),
            ),
        ]
