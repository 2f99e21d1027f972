r"""Cycle time side by side (issue 20, item 6): the paper's 4-5-6-7 law scaled in time, TOPP
on the same path (two solvers) and, where ``planning/ocp.py`` exists, the free-path optimum;
on the paper's path and the Adept cycle, for several payloads; beside published figures.

Figures: the (s, ṡ) phase plane with its limit curve (the classic time-optimal picture),
the torques against the actuators' envelope, cycle time against payload.

Caveat of every comparison with the published figures: their actuators, gears, arms and
payload tooling are not ours (ours: the paper's 100 N m direct-drive saturation, 30 rad/s,
:class:`~par4_pino.planning.Limits`), and vendors' Adept cycles differ in detail (ABB's adds
a tool turn). They place the toolkit's answer, they do not validate it.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..planning import Limits, PlanResult, path_coefficients, plan
from ..planning.paths import path_grid

__all__ = [
    "PUBLISHED",
    "CycleTimeTable",
    "cycle_time_table",
    "limit_curve",
    "payload_figure",
    "phase_plane_figure",
    "torque_envelope_figure",
]

#: Published Adept-cycle figures (``/work/shared/notes/planning.md``): (robot, payload kg,
#: cycle s, note). Their actuators are not ours.
PUBLISHED = (
    ("Omron/Adept Quattro s650", 0.1, 0.26, "Adept cycle"),
    ("ABB IRB 360-1/1130", 0.1, 0.300, "ABB's variant adds a tool turn"),
    ("ABB IRB 360-1/1130", 1.0, 0.353, "ABB's variant adds a tool turn"),
    ("ABB IRB 360-3/1130", 1.0, 0.40, "ABB's variant adds a tool turn"),
    ("ABB IRB 360-3/1130", 3.0, 0.52, "ABB's variant adds a tool turn"),
    ("Par4 prototype (Nabat, Pierrot et al. 2005)", None, 0.28, "at 13 G"),
)


def _methods() -> tuple[str, ...]:
    base = ("scaled", "topp", "topp-ipopt")
    has_ocp = importlib.util.find_spec("par4_pino.planning.ocp") is not None
    return base + (("ocp",) if has_ocp else ())


@dataclass
class CycleTimeTable:
    """Cycle times [s] by payload, cycle and method.

    Attributes:
        rows: dicts of payload [kg], cycle, method, cycle_time [s], picks_per_minute,
            solve_time [s], binding (count), limits.
        results: the PlanResult of each row, same order (not serialised).
    """

    rows: list[dict[str, Any]]
    results: list[PlanResult] = field(default_factory=list, repr=False)

    def time(self, payload: float, cycle: str, method: str) -> float:
        """The cycle time of one row [s]."""
        for r in self.rows:
            if r["payload"] == payload and r["cycle"] == cycle and r["method"] == method:
                return r["cycle_time"]
        raise KeyError((payload, cycle, method))

    def markdown(self) -> str:
        """The table as Markdown: one row per payload and cycle, one column per method,
        cycle time [s] (picks/min), TOPP's gain over the scaled law."""
        methods = sorted({r["method"] for r in self.rows}, key=list(_methods()).index)
        head = ["payload [kg]", "cycle", *methods, "TOPP vs scaled"]
        lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        keys = sorted({(r["payload"], r["cycle"]) for r in self.rows})
        for m, c in keys:
            cells = [f"{m:g}", c]
            for meth in methods:
                try:
                    t = self.time(m, c, meth)
                    cells.append(f"{t:.4f} s ({60 / t:.0f}/min)")
                except KeyError:
                    cells.append("—")
            try:
                gain = 1 - self.time(m, c, "topp") / self.time(m, c, "scaled")
                cells.append(f"{100 * gain:.1f} % shorter")
            except KeyError:
                cells.append("—")
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def cycle_time_table(
    params: Any = None,
    *,
    payloads: Sequence[float] = (0.0, 0.1, 1.0, 2.0),
    cycles: Sequence[str] = ("paper", "adept"),
    methods: Sequence[str] | None = None,
    grid: int = 500,
    margin: float = 1.0,
    robot_factory: Callable[[Any], Any] | None = None,
    progress: Callable[[str], None] | None = None,
) -> CycleTimeTable:
    """Plan every (payload, cycle, method) and tabulate the cycle times.

    Args:
        params: the robot's parameters (default: the shipped robot); each payload is
            ``params.with_payload(mass)`` (a new robot: its exact model compiles once).
        payloads: masses [kg].
        cycles: names of :func:`~par4_pino.planning.make_path`.
        methods: planners (default: scaled, topp, topp-ipopt, and ocp if installed).
        grid: TOPP grid intervals.
        margin: fraction of the limits used.
        robot_factory: params → Robot (default ``Robot(params)``); the analysis layer
            sits above the robot, so this only lets callers share a cache directory.
        progress: called with one line per planned row.
    """
    from ..params import load_robot
    from ..robot import Robot

    base = load_robot() if params is None else params
    make = robot_factory or Robot
    methods = tuple(methods) if methods is not None else _methods()
    rows, results = [], []
    for mass in payloads:
        robot = make(base.with_payload(float(mass)))
        for cyc in cycles:
            for meth in methods:
                res = plan(robot, cyc, meth, grid=grid, margin=margin)
                rows.append(
                    {
                        "payload": float(mass),
                        "cycle": cyc,
                        "method": meth,
                        "cycle_time": res.cycle_time,
                        "picks_per_minute": res.picks_per_minute,
                        "solve_time": res.solve_time,
                        "binding": len(res.binding),
                        "limits": res.limits.describe(),
                    }
                )
                results.append(res)
                if progress is not None:
                    progress(f"{mass:g} kg, {cyc}, {meth}: {res.cycle_time:.4f} s")
    return CycleTimeTable(rows, results)


# ------------------------------------------------------------------------------ figures
def limit_curve(
    robot: Any, path: Any, limits: Limits, s: np.ndarray, model: Any = "complete"
) -> np.ndarray:
    """The maximum-velocity curve ṡ_max(s): the largest ṡ at which some s̈ keeps every
    torque within its limit (and the speeds within theirs), (N,) [1/s]; one 2-variable LP
    per point (scipy's HiGHS) on the batched coefficients. Zero where only rest is
    possible; the speed bound where the torques allow more."""
    from scipy.optimize import linprog

    cf = path_coefficients(robot, model, path, s)
    xs = cf.speed_bound(limits)
    out = np.empty(s.size)
    tq = limits.torque
    for k in range(s.size):
        A = np.vstack([np.column_stack([cf.a[k], cf.b[k]]), -np.column_stack([cf.a[k], cf.b[k]])])
        ub = np.concatenate([tq - cf.c[k], tq + cf.c[k]])
        cap = min(float(xs[k]), 1e9)
        r = linprog([0.0, -1.0], A_ub=A, b_ub=ub, bounds=[(None, None), (0, cap)])
        out[k] = np.sqrt(max(r.x[1], 0.0)) if r.status == 0 else 0.0
    return out


def phase_plane_figure(result: PlanResult, *, n: int = 400, ax=None):
    """The (s, ṡ) phase plane: the plan's ṡ(s) under its limit curve (the classic
    time-optimal picture: the TOPP law rides the curve or a bang-bang arc below it)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.6))
    s = path_grid(result.path, n)
    curve = limit_curve(result.robot, result.path, result.limits, s, model=result.model)
    ax.fill_between(s, curve, np.nanmax(curve) * 1.05, color="0.9", label="beyond the limits")
    ax.plot(s, curve, "k-", lw=1, label="limit curve ṡ_max(s)")
    ax.plot(
        result.s, result.sdot, "C0-", lw=1.5, label=f"{result.method} ({result.cycle_time:.4f} s)"
    )
    ax.set_xlabel("path parameter s")
    ax.set_ylabel("ṡ [1/s]")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, np.nanmax(curve) * 1.05)
    ax.legend(loc="upper right", fontsize=8)
    return ax.figure


def torque_envelope_figure(result: PlanResult, *, dt: float | None = None):
    """The joint torques against the envelope: each joint's (|θ̇|, τ) along the plan,
    resampled (default 10x the plan's knots), inside the usable ±τ(|θ̇|)."""
    import matplotlib.pyplot as plt

    tr = result.sample(dt or result.cycle_time / (10 * max(result.s.size, 100)))
    tau = result.robot.model(result.model).inverse_dynamics(
        tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi
    )
    fig, axes = plt.subplots(1, 4, figsize=(11, 3), sharey=True)
    lim = result.limits
    for j, ax in enumerate(axes):
        w = np.linspace(0, lim.speed[j], 200)
        env = lim.torque_limit(np.tile(w[:, None], (1, lim.n)))[:, j]
        ax.plot(w, env, "k-", lw=1)
        ax.plot(w, -env, "k-", lw=1)
        ax.plot(np.abs(tr.dtheta[:, j]), tau[:, j], "C1.", ms=1)
        ax.set_title(f"joint {j + 1}")
        ax.set_xlabel("|θ̇| [rad/s]")
    axes[0].set_ylabel("τ [N m]")
    fig.suptitle(f"{result.method} on {result.path.name}: torques against the envelope")
    fig.tight_layout()
    return fig


def payload_figure(table: CycleTimeTable):
    """Cycle time against payload, per cycle and method, with the published Adept-cycle
    figures (their actuators are not ours)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    styles = {"scaled": "--", "topp": "-", "topp-ipopt": ":", "ocp": "-."}
    for cyc, marker in (("paper", "o"), ("adept", "s")):
        for meth in sorted({r["method"] for r in table.rows}):
            rows = [r for r in table.rows if r["cycle"] == cyc and r["method"] == meth]
            if rows:
                m = [r["payload"] for r in rows]
                t = [r["cycle_time"] for r in rows]
                ax.plot(m, t, styles.get(meth, "-"), marker=marker, label=f"{cyc}, {meth}")
    for name, m, t, _ in PUBLISHED:
        if m is not None:
            ax.plot([m], [t], "k*", ms=9)
            ax.annotate(
                name.split(" (")[0], (m, t), fontsize=7, xytext=(4, 2), textcoords="offset points"
            )
    ax.set_xlabel("payload [kg]")
    ax.set_ylabel("cycle time [s]")
    ax.set_title("cycle time against payload (stars: published, other actuators)")
    ax.legend(fontsize=7, ncol=2)
    return fig
