r"""What sets Table III's mean errors and the convergence times (``par4 study attribution``).

The identity ∫e dt = (K_d/K_p)e₀ of TFPD (eq 31) and CTC (eq 49), what saturation
adds, the least-convergence-time estimates, the signed mean beside the mean |e|.
See docs/results-depend-on.md, §Attribution
(Module notes: `par4_pino.analysis.studies.attribution`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..comparison import PAPER_CONVERGENCE_JOINT2, PAPER_TABLE_III
from ..figures import joint_color, png_figure
from .base import Block, Study, fmt, joints

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend

__all__ = ["AttributionStudy", "ctc_error_fraction", "min_time_bounds"]

#: (label, controller, model) of the runs.
RUNS = (
    ("TFPD", "tfpd", "simplified"),
    ("TFFPD", "tffpd", "simplified"),
    ("CTC", "ctc", "simplified"),
    ("TFPD (exact model)", "tfpd", "complete"),
    ("CTC (exact model)", "ctc", "complete"),
)
#: (key, torque limit [N m], eq 50 amplitude [N m]) of the settings.
SETTINGS = (
    ("linear", 1e9, 0.0),
    ("saturated", 100.0, 0.0),
    ("paper", 100.0, 2.0),
    ("unsaturated+eq50", 1e9, 2.0),
)
#: Window of the convergence bound: the states of the first this many seconds [s].
BOUND_WINDOW = 0.06


def ctc_error_fraction(t: float, kp: float = 2e4, kd: float = 4e2) -> float:
    """e(t)/e₀ of ë + K_cd ė + K_cp e = 0 from rest (CTC's designed error dynamics)."""
    s1, s2 = np.roots([1.0, kd, kp]).real
    return float((s2 * math.exp(s1 * t) - s1 * math.exp(s2 * t)) / (s2 - s1))


def _band_time(fraction_fn, band_fraction: float, t_max: float = 1.0) -> float:
    """The last time |fraction_fn(t)| > band_fraction, by bisection on a monotone tail."""
    lo, hi = 0.0, t_max
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if abs(fraction_fn(mid)) > band_fraction:
            lo = mid
        else:
            hi = mid
    return hi


def min_time_bounds(
    robot,
    trajectory,
    *,
    offset: float,
    torque_limit: float,
    band: float,
    convention: str = "physical",
    model: str = "complete",
):
    """Estimates of the least time the error of each joint needs to go from its initial
    error (``offset`` [rad] in ``convention``) to the band, per joint, (n,) [s], at the limit
    torque. None of them is a bound: each leaves out the Coriolis terms and eq (50), and the
    coupled ones sample M along a straight joint segment only.

    * ``single_joint``: rest to rest along joint j alone with the other joints free,
      t = 2√(Δ m_j/τ_max) with the effective inertia m_j = 1/(M⁻¹)_jj at θ(0) (on the default
      robot 5–8 % below M_jj at the physical start, 10–25 % at the coordinates one);
    * ``coupled``: |θ̈_j| ≤ a_j = Σ_k |M⁻¹_jk|(τ_max + |G_k|) + max |θ̈_d,j| (every joint at
      the limit with the worst signs, gravity helping), maximised along the segment from θ(0)
      to θ_d(t) for t ≤ :data:`BOUND_WINDOW`; rest to rest t = 2√(Δ/a_j);
    * ``reach``: the same acceleration, without stopping: t = √(2Δ/a_j).

    Δ = |offset| − band; M and G of ``model`` (default the complete model, the plant's: the
    simplified M is about 7 % heavier). Returns a dict of the three (n,) arrays, ``a``
    [rad/s²], the diagonal M_jj and the effective inertias m_j [kg m²].
    """
    from ...kinematics import initial_offsets

    dyn = robot.model(model)
    tr = trajectory
    th0 = tr.theta[0] - initial_offsets(robot.params, tr.theta[0], offset, convention)
    chi0 = robot.forward_kinematics(th0, guess=tr.chi[0])
    delta = abs(offset) - band
    M0 = np.asarray(dyn.mass_matrix(th0, chi=chi0))
    effective = 1.0 / np.diag(np.linalg.inv(M0))
    k_end = int(round(BOUND_WINDOW / tr.dt))
    acc_d = np.max(np.abs(tr.ddtheta[: k_end + 1]), axis=0)
    a = np.zeros(len(th0))
    chi = chi0
    for s in np.linspace(0.0, 1.0, 25):
        th = th0 + s * (tr.theta[k_end] - th0)
        chi = robot.forward_kinematics(th, guess=chi)
        Minv = np.linalg.inv(np.asarray(dyn.mass_matrix(th, chi=chi)))
        G = np.asarray(dyn.gravity(th, chi=chi)).reshape(-1)
        a = np.maximum(a, np.abs(Minv) @ (torque_limit + np.abs(G)))
    a = a + acc_d
    return {
        "single_joint": 2.0 * np.sqrt(delta * effective / torque_limit),
        "coupled": 2.0 * np.sqrt(delta / a),
        "reach": np.sqrt(2.0 * delta / a),
        "a": a,
        "mass_diagonal": np.diag(M0),
        "effective_inertia": effective,
    }


def _integral(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    return np.trapezoid(e, t, axis=0)


class AttributionStudy(
    Study,
    name="attribution",
    title="Attribution: what sets the mean errors and the convergence times",
):
    """Table III's mean errors and the convergence times, attributed (module docstring).

    Args:
        robot: the robot.
        quick: the complete plant only (full: the simplified plant too).
    """

    def plants(self) -> tuple[str, ...]:
        """The plants of the runs."""
        return ("complete",) if self.quick else ("complete", "simplified")

    def config(self) -> dict[str, Any]:
        from ...simulation import SimulationSettings

        s = SimulationSettings()
        return {
            "plants": list(self.plants()),
            "controllers": [list(c) for c in RUNS],
            "settings": [list(c) for c in SETTINGS],
            "initial_offset": s.initial_offset,
            "initial_error_convention": s.initial_error_convention,
            "bounds": "estimates: effective inertia 1/(M^-1)_jj of the complete model",
            "trajectory": "paper",
        }

    def tasks(self) -> list[str]:
        runs = [
            f"run/{plant}/{label}/{key}"
            for plant in self.plants()
            for label, _, model in RUNS
            for key, _, _ in SETTINGS
            if not (plant == "simplified" and model != "simplified")
        ]
        return [*runs, "bounds"]

    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        from ...simulation import SimulationSettings, simulate

        tr = self.robot.trajectory()
        if key == "bounds":
            s = SimulationSettings()
            b = min_time_bounds(
                self.robot,
                tr,
                offset=s.initial_offset,
                torque_limit=min(self.robot.params.actuators.peak_torque),
                band=2e-3,
                convention=s.initial_error_convention,
            )
            return {k: v.tolist() for k, v in b.items()}
        _, plant, label, setting = key.split("/")
        name, model = next((c[1], c[2]) for c in RUNS if c[0] == label)
        limit, amp = next((c[1], c[2]) for c in SETTINGS if c[0] == setting)
        r = simulate(
            name,
            plant,
            robot=self.robot,
            trajectory=tr,
            settings=SimulationSettings(torque_limit=limit, uncertainty=amp),
            engine="compiled",
            model=model,
        )
        m = r.metrics()
        e0 = r.error[0]
        out = {
            "mean_error": m.mean_error,
            "mean_abs_error": m.mean_abs_error,
            "integral_over_e0": _integral(r.t, r.error) / e0,
            "convergence_time": m.convergence_time,
            "saturation_time": m.saturation_time,
            "max_abs_error_after": m.max_abs_error_after,
            "e0": e0,
            "duration": float(r.t[-1] - r.t[0]),
            "kp": r.controller["kp"],
            "kd": r.controller["kd"],
        }
        if label == "TFPD" and setting in ("paper", "linear") and plant == "complete":
            k = int(round(0.12 / tr.dt))
            out["error_j2"] = r.error[: k + 1, 1]
        return out

    # ------------------------------------------------------------------ outputs
    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        runs = {k[4:]: v for k, v in done.items() if k.startswith("run/")}
        bounds = done["bounds"]
        T = 0.5
        e0 = 0.2  # |e₀|; its sign per joint is that of the start (the physical convention)
        tfpd_ratio = 2e2 / 2e4
        ctc_ratio = 4e2 / 2e4
        identity = {"TFPD": tfpd_ratio * e0 / T, "CTC": ctc_ratio * e0 / T}
        plant = "complete"

        def run(label, setting, p=plant):
            return runs[f"{p}/{label}/{setting}"]

        # the identity, numerically
        checks = []
        for label, ratio in (
            ("TFPD", tfpd_ratio),
            ("TFPD (exact model)", tfpd_ratio),
            ("CTC", ctc_ratio),
            ("CTC (exact model)", ctc_ratio),
        ):
            v = np.array(run(label, "linear")["integral_over_e0"])
            checks.append(
                {"controller": label, "ratio": ratio, "measured": v, "rel_dev": v / ratio - 1}
            )
        # saturation and eq 50 on top
        share = {}
        for label in ("TFPD", "CTC", "TFFPD", "TFPD (exact model)", "CTC (exact model)"):
            lin = np.abs(run(label, "linear")["mean_error"])
            sat = np.abs(run(label, "saturated")["mean_error"])
            pap = np.abs(run(label, "paper")["mean_error"])
            unsat_f = np.abs(run(label, "unsaturated+eq50")["mean_error"])
            share[label] = {
                "linear": lin,
                "saturated": sat,
                "paper": pap,
                "unsaturated_eq50": unsat_f,
                "saturation_adds": pap / unsat_f - 1,
                "saturation_share": 1 - unsat_f / pap,
            }
        paper_abs = {k: np.abs(np.array(v)) * 1e-3 for k, v in PAPER_TABLE_III.items()}
        implied_e0 = {
            "TFPD": paper_abs["TFPD"] * T / tfpd_ratio,
            "CTC": paper_abs["CTC"] * T / ctc_ratio,
        }
        # convergence times
        conv = {
            label: run(label, "paper")["convergence_time"]
            for label in ("TFPD", "TFFPD", "CTC", "CTC (exact model)")
        }
        conv_linear = {label: run(label, "linear")["convergence_time"] for label in ("TFPD", "CTC")}
        ctc_frac = ctc_error_fraction(PAPER_CONVERGENCE_JOINT2["CTC"])
        ctc_band = _band_time(ctc_error_fraction, 0.01)
        # signed mean vs mean |e| (the review's example: TFFPD vs TFPD, paper setting)
        signed = {
            p: {
                label: {
                    "mean": run(label, "paper", p)["mean_error"],
                    "mean_abs": run(label, "paper", p)["mean_abs_error"],
                }
                for label in ("TFPD", "TFFPD")
            }
            for p in self.plants()
        }
        figures = [self._fig_decomposition(share, out), self._fig_transient(runs, bounds, out)]
        data = {
            "identity_mean_error": identity,
            "identity_checks": checks,
            "mean_error_decomposition": share,
            "paper_table_iii": PAPER_TABLE_III,
            "paper_implied_e0": implied_e0,
            "convergence_times": conv,
            "convergence_times_unsaturated": conv_linear,
            "paper_convergence_joint2": PAPER_CONVERGENCE_JOINT2,
            "min_time_bounds": bounds,
            "ctc_linear": {
                "fraction_left_at_paper_time": ctc_frac,
                "paper_time": PAPER_CONVERGENCE_JOINT2["CTC"],
                "time_to_1pct_band": ctc_band,
            },
            "signed_vs_abs": signed,
            "runs": runs,
        }
        return data, self._section(data, figures)

    def _fig_decomposition(self, share, out: Path) -> str:
        name = "attribution_mean_errors.png"
        with png_figure(out / name, 1, 2, size=(11.0, 4.2), sharey=True) as (fig, axes):
            for ax, label in zip(axes, ("TFPD", "CTC")):
                s = share[label]
                x = np.arange(4)
                bars = (
                    ("paper (Table III)", np.abs(PAPER_TABLE_III[label]), "0.25"),
                    ("identity (K_d/K_p) e₀/T", None, None),
                    ("linear run", 1e3 * np.asarray(s["linear"]), "#9ecae1"),
                    ("+ saturation", 1e3 * np.asarray(s["saturated"]), "#3182bd"),
                    ("+ saturation + eq (50)", 1e3 * np.asarray(s["paper"]), "#08519c"),
                )
                w = 0.2
                k = 0
                for lab, v, color in bars:
                    if v is None:
                        ratio = 2e2 / 2e4 if label == "TFPD" else 4e2 / 2e4
                        ax.axhline(1e3 * ratio * 0.2 / 0.5, color="k", ls="--", lw=1, label=lab)
                        continue
                    ax.bar(x + (k - 1.5) * w, v, w, color=color, label=lab)
                    k += 1
                ax.set_xticks(x, [f"joint {j + 1}" for j in range(4)])
                ax.set(title=f"{label}: |mean e| over the cycle", ylabel="|mean e| [10⁻³ rad]")
            axes[0].legend(loc="upper left", fontsize=8)
        return name

    def _fig_transient(self, runs, bounds, out: Path) -> str:
        name = "attribution_transient_joint2.png"
        with png_figure(out / name, size=(8.0, 4.4)) as (fig, ax):
            for setting, ls in (("linear", "--"), ("paper", "-")):
                run = runs[f"complete/TFPD/{setting}"]
                sign = -np.sign(run["e0"][1])  # drawn as from e₀ = −0.2 rad
                e = sign * np.asarray(run["error_j2"])
                t = np.arange(len(e)) * 1e-4
                ax.plot(1e3 * t, 1e3 * e, ls, color=joint_color(2), label=f"TFPD, {setting} run")
            for lab, tc in PAPER_CONVERGENCE_JOINT2.items():
                ax.axvline(1e3 * tc, color="0.4", ls=":", lw=1)
                ax.text(1e3 * tc, -195, f" paper {lab}", rotation=90, fontsize=7, va="bottom")
            for key, color in (("reach", "#d62728"), ("coupled", "#9467bd")):
                ax.axvline(1e3 * bounds[key][1], color=color, lw=1.2, label=f"estimate ({key})")
            ax.axhspan(-2, 2, color="0.85", label="band ±2·10⁻³ rad")
            ax.set(
                xlabel="t [ms]",
                ylabel="−sign(e₀) e₂ [10⁻³ rad]",
                title="Joint 2 from |e₀| = 0.2 rad: the paper's times against the estimates",
                ylim=(-205, 20),
            )
            ax.legend(loc="lower right", fontsize=8)
        return name

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        s = d["mean_error_decomposition"]
        checks = d["identity_checks"]
        b = d["min_time_bounds"]
        conv = d["convergence_times"]
        ms = lambda v: fmt(1e3 * v, ".1f") if v is not None else "—"  # noqa: E731
        rows = [["controller", "K_d/K_p", "∫e dt / e₀, joints 1–4 [s]", "largest deviation"]]
        for c in checks:
            dev = max(abs(x) for x in c["rel_dev"])
            rows.append(
                [
                    c["controller"],
                    fmt(c["ratio"], ".4f"),
                    joints(c["measured"], ".5f"),
                    f"{dev:.2%}",
                ]
            )
        mean_rows = [
            [
                "controller",
                "paper, Table III",
                "identity",
                "linear run",
                "+ saturation",
                "+ sat. + eq (50) (our Table III)",
                "saturation adds",
            ]
        ]
        for label, key in (("TFPD", "TFPD"), ("CTC", "CTC"), ("TFFPD", None)):
            v = s[label]
            paper = joints(np.abs(PAPER_TABLE_III[key]), ".2f") if key else "—"
            ident = fmt(1e3 * d["identity_mean_error"][key], ".1f") if key else "—"
            mean_rows.append(
                [
                    label,
                    paper,
                    ident,
                    joints(1e3 * np.asarray(v["linear"])),
                    joints(1e3 * np.asarray(v["saturated"])),
                    joints(1e3 * np.asarray(v["paper"])),
                    joints(100 * np.asarray(v["saturation_adds"]), ".0f") + " %",
                ]
            )
        adds_tfpd = 100 * np.asarray(s["TFPD"]["saturation_adds"])
        adds_ctc = 100 * np.asarray(s["CTC"]["saturation_adds"])
        ours = float(np.mean(np.asarray(s["TFPD"]["paper"]))) * 1e3
        paper = float(np.mean(np.abs(PAPER_TABLE_III["TFPD"])))
        lin = float(np.mean(np.asarray(s["TFPD"]["linear"]))) * 1e3
        e0i = d["paper_implied_e0"]
        conv_rows = [
            [
                "joint",
                "estimate: one joint, others free, rest to rest [ms]",
                "coupled estimate, rest to rest",
                "coupled estimate, reach only",
                "ours TFPD / TFFPD / CTC (paper setting)",
                "paper (joint 2 only): BA-TFFPD / CTC / TFPD",
            ]
        ]
        for j in range(4):
            paper_cell = (
                " / ".join(ms(PAPER_CONVERGENCE_JOINT2[k]) for k in ("BA-TFFPD", "CTC", "TFPD"))
                if j == 1
                else "—"
            )
            conv_rows.append(
                [
                    str(j + 1),
                    ms(b["single_joint"][j]),
                    ms(b["coupled"][j]),
                    ms(b["reach"][j]),
                    " / ".join(ms(conv[k][j]) for k in ("TFPD", "TFFPD", "CTC")),
                    paper_cell,
                ]
            )
        sv_rows = [["plant", "controller", "signed mean e [10⁻³ rad]", "mean |e| [10⁻³ rad]"]]
        for p, by in d["signed_vs_abs"].items():
            for label, v in by.items():
                sv_rows.append(
                    [
                        p,
                        label,
                        joints(1e3 * np.asarray(v["mean"])),
                        joints(1e3 * np.asarray(v["mean_abs"])),
                    ]
                )
        sv = d["signed_vs_abs"]["complete"]
        ctc = d["ctc_linear"]
        worst_dev = max(max(abs(x) for x in c["rel_dev"]) for c in checks)
        return [
            (
                "p",
                "Two contradictions of the paper hold whatever the unknowns (plant, cycle time "
                "T, initial error). CTC's own error dynamics, ë + K_cd ė + K_cp e = 0 with "
                "§V's gains (roots −58.6 and −341.4 s⁻¹), reach the 1 % band only after "
                f"{1e3 * ctc['time_to_1pct_band']:.1f} ms and leave "
                f"{100 * ctc['fraction_left_at_paper_time']:.0f} % of e₀ at the paper's "
                f"{1e3 * ctc['paper_time']:.1f} ms. And the mean-error identity below puts "
                "CTC's mean error at (K_cd/K_cp)/(K_d/K_p) = 2 times TFPD's, for any T and any "
                "e₀, where Table III puts CTC below TFPD.",
            ),
            (
                "p",
                "The identity: TFPD with exact feedforward on the exact plant, unsaturated, "
                "without eq (50), started at rest with the error e₀, integrated over the cycle "
                "gives K_p ∫e dt = K_d e₀ + R. The boundary terms [M(θ)θ̇ − M(θ_d)θ̇_d] vanish "
                "(rest at both ends) and the remainder R, ∫(½θ̇ᵀ(∂M/∂θ)θ̇ − ½θ̇_dᵀ(∂M/∂θ)θ̇_d − "
                "G(θ) + G(θ_d)) dt, is while the error lasts ≈ −½ėᵀ(∂M/∂θ)ė plus G(θ) − "
                "G(θ_d) with the signs of the left-hand side: small, the table's deviations "
                f"(at most {worst_dev:.2%} here). So |ē| = (K_d/K_p)|e₀|/T, and for CTC on its "
                "exact model (K_cd/K_cp)|e₀|/T exactly. The identity covers CTC and TFPD, not "
                "TFFPD (its gains vary in time). It scales with T: only the CTC/TFPD ratio of 2 is "
                "independent of T. With |e₀| = 0.2 rad (the physical convention: every elbow "
                "raised, the signs of e₀ are those of the joints' senses) and T = 0.5 s: "
                f"{1e3 * d['identity_mean_error']['TFPD']:.1f}·10⁻³ rad (TFPD) and "
                f"{1e3 * d['identity_mean_error']['CTC']:.1f}·10⁻³ rad (CTC). Unsaturated runs "
                "without eq (50) on the complete plant check it:",
            ),
            ("table", rows),
            (
                "p",
                "Mean errors |ē| (the magnitude of the signed mean) per joint [10⁻³ rad], "
                "complete plant, paper's cycle. "
                f"Our TFPD mean over the joints, {ours:.2f}·10⁻³ rad, is {ours / paper:.1f}× "
                f"the paper's {paper:.2f}·10⁻³: the gains and e₀ alone give {lin:.2f}·10⁻³ "
                f"({lin / paper:.1f}× the paper's), saturation at ±100 N m adds "
                f"{adds_tfpd.min():.0f}–{adds_tfpd.max():.0f} % (TFPD) and "
                f"{adds_ctc.min():.0f}–{adds_ctc.max():.0f} % (CTC) on top. Saturation is not "
                "the cause of the factor; the identity is. For the paper's Table III to hold "
                "with these gains, e₀ would have to be "
                + joints(1e3 * np.asarray(e0i["TFPD"]), ".0f")
                + "·10⁻³ rad (TFPD) and "
                + joints(1e3 * np.asarray(e0i["CTC"]), ".0f")
                + "·10⁻³ rad (CTC), not 200·10⁻³, at T = 0.5 s (an e₀ that scales with T: "
                "this is the figure that hinges on the unknown cycle time).",
            ),
            ("table", mean_rows),
            (
                "figure",
                (
                    figures[0],
                    "Mean errors per joint: the paper's, the identity's, and ours "
                    "without and with saturation and eq (50) (complete plant).",
                ),
            ),
            (
                "p",
                "Convergence times [ms]: estimates of the least time the saturated actuators "
                "(±100 N m) need to move an error of 0.2 rad into the 2·10⁻³ rad band, per "
                "joint, beside our runs and the paper's joint-2 times. Estimates, not bounds: "
                "they leave out the Coriolis terms and eq (50), and the coupled ones sample M "
                "along a straight joint segment only. The single-joint estimate uses the "
                "complete model's effective inertia 1/(M⁻¹)_jj at θ(0) (the other joints free; "
                "5–8 % below M_jj at this start); the coupled ones let every actuator push at "
                "the limit with the worst signs (a_j = Σ_k |M⁻¹_jk|(τ_max + |G_k|) + "
                "max |θ̈_d,j|); the reach-only one does not require the error to stop. No run "
                "of ours enters the band before the reach estimate.",
            ),
            ("table", conv_rows),
            (
                "p",
                f"CTC's own error dynamics (ë + K_cd ė + K_cp e = 0, roots −58.6 and −341.4 s⁻¹) "
                f"leave {100 * ctc['fraction_left_at_paper_time']:.0f} % of e₀ at the paper's "
                f"{1e3 * ctc['paper_time']:.1f} ms and reach the 1 % band after "
                f"{1e3 * ctc['time_to_1pct_band']:.1f} ms, saturation or not (our unsaturated "
                f"run: {ms(d['convergence_times_unsaturated']['CTC'][1])} ms on joint 2).",
            ),
            (
                "figure",
                (
                    figures[1],
                    "Joint 2's error under TFPD (complete plant) with and "
                    "without saturation, the paper's convergence times and the least-time "
                    "estimates.",
                ),
            ),
            (
                "p",
                "Table III reports signed means; the table below gives them beside the mean "
                "of |e|. The signed mean lets an overshoot after the transient cancel part of "
                "the transient's area, the mean of |e| does not (joint 1 on the complete "
                f"plant: TFFPD signed {1e3 * sv['TFFPD']['mean'][0]:+.2f}, mean |e| "
                f"{1e3 * sv['TFFPD']['mean_abs'][0]:.2f}; TFPD signed "
                f"{1e3 * sv['TFPD']['mean'][0]:+.2f}, mean |e| "
                f"{1e3 * sv['TFPD']['mean_abs'][0]:.2f}·10⁻³ rad).",
            ),
            ("table", sv_rows),
        ]
