r"""The compiled engine: the whole closed loop of a :class:`~.spine.ClosedLoop` as one C function.

One control period — the controller (its tunable parameters, e.g. the fuzzy widths, a
symbolic input), saturation, the uncertainty of eq (50) and the plant's symbolic step — is a
CasADi step function of the state x = (θ, θ̇, χ) (:class:`~.spine.LoopLayout`; χ only
warm-starts forward kinematics). ``mapaccum`` repeats it over the N samples of the reference
as a C loop (not unrolled), and the result is compiled and cached by :mod:`par4_pino.codegen`.
It computes exactly what the reference engine computes (tested to ≤ 1e-9 rad).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..codegen import compile_functions, symbolic_library
from ..control import Reference, saturate, uncertainty
from .spine import ClosedLoop, register_engine

if TYPE_CHECKING:  # pragma: no cover
    from .result import SimulationResult


@dataclass(frozen=True)
class PopulationRuns:
    """Runs of one loop for a population of parameter vectors.

    Attributes:
        theta: θ(t) of every run, (P, N, n) [rad].
        drift: largest plant drift of every run, (P,) [m].
        ok: runs whose drift stayed within the plant's tolerance, (P,) bool.
    """

    theta: np.ndarray
    drift: np.ndarray
    ok: np.ndarray


@register_engine("compiled")
class CompiledLoop:
    """The compiled engine of one :class:`~.spine.ClosedLoop` (build with ``loop.compiled()``).

    Args:
        loop: the closed loop.
        compiled: compile to C (default) or evaluate in CasADi's virtual machine.

    Raises:
        ValueError: the plant has no symbolic step (use the reference engine).
    """

    def __init__(self, loop: ClosedLoop, *, compiled: bool = True) -> None:
        kind = loop.plant_kind
        if kind.symbolic_step is None:
            raise ValueError(
                f"the {kind.name!r} plant has no compiled step; use the reference engine"
            )
        self.loop = loop
        fn = self._build()
        robot, ctrl = loop.robot, loop.controller
        name = f"par4_loop_{ctrl.name}_{ctrl.model}_{kind.name}_{robot.params.fingerprint()}"
        funcs = {fn.name(): fn}
        self.library = (
            compile_functions(funcs, name=name) if compiled else symbolic_library(funcs, name=name)
        )
        self._run = self.library.evaluator(fn.name())
        self._populations: dict[tuple[int, int], Any] = {}

    @property
    def trajectory(self):
        """The loop's reference trajectory."""
        return self.loop.trajectory

    @property
    def n_samples(self) -> int:
        """N, the number of control samples."""
        return self.loop.n_samples

    def _build(self) -> ca.Function:
        loop = self.loop
        lay, s, robot, ctrl = loop.layout, loop.settings, loop.robot, loop.controller
        x = ca.SX.sym("x", lay.state.size)
        r = ca.SX.sym("r", lay.reference.size)
        w = ca.SX.sym("w", lay.n_parameters)
        xs, rs = lay.state.split(x), lay.reference.split(r)
        theta, dtheta, chi = xs["theta"], xs["dtheta"], xs["chi"]
        ref = Reference(rs["theta"], rs["dtheta"], rs["ddtheta"], rs["tau"])
        dynamics = None
        if ctrl.needs_model:
            model = robot.symbolic_model(ctrl.model)

            def dynamics(th, dth):  # the state's χ is FK(θ) already (to round-off)
                return model.terms(chi, th, dth)

        cmd = ctrl.control(theta, dtheta, ref, dynamics=dynamics, parameters=w)
        tau = saturate(cmd.tau, s.torque_limit)
        f = uncertainty(theta, dtheta, s.uncertainty)
        step = loop.plant_kind.symbolic_step(robot)
        th, dth, c, drift = step(chi, theta, dtheta, tau - f, loop.dt)
        y = ca.vertcat(tau, cmd.tau, f, cmd.kp, cmd.kd, drift)
        assert y.numel() == lay.outputs.size
        one = ca.Function("loop_step", [x, r, w], [ca.vertcat(th, dth, c), y], {"cse": True})
        n = loop.n_samples
        acc = one.mapaccum("loop_acc", n)
        x0 = ca.MX.sym("x0", lay.state.size)
        refs = ca.MX.sym("reference", lay.reference.size, n)
        wp = ca.MX.sym("parameters", lay.n_parameters)
        states, outputs = acc(x0, refs, ca.repmat(wp, 1, n))
        return ca.Function(
            "closed_loop",
            [x0, refs, wp],
            [states, outputs],
            ["x0", "reference", "parameters"],
            ["states", "outputs"],
        )

    def _states_to_theta(self, x0: np.ndarray, states: np.ndarray) -> np.ndarray:
        """θ_k for k = 0..N−1 from x_0 and the states x_1..x_N, (N, n)."""
        sl = self.loop.layout.state["theta"]
        return np.vstack([x0[None, sl], states[sl, :-1].T])

    def run_theta(self, parameters: Any = None) -> np.ndarray:
        """θ(t) of one run, (N, n) [rad]; the cheapest call.

        Raises:
            DriftError: if the plant's forward kinematics failed (as the reference engine).
        """
        loop = self.loop
        x0 = loop.initial_state.vector()
        states, ys = self._run(x0, loop.reference.T.copy(), loop.parameters(parameters))
        loop.check_drift(ys[loop.layout.outputs["drift"]][0])
        return self._states_to_theta(x0, states)

    def run(self, parameters: Any = None) -> SimulationResult:
        """One run, as a :class:`~par4_pino.simulation.SimulationResult`."""
        loop, lay = self.loop, self.loop.layout
        p = loop.parameters(parameters)
        x0 = loop.initial_state.vector()
        t0 = time.perf_counter()
        states, ys = self._run(x0, loop.reference.T.copy(), p)
        wall = time.perf_counter() - t0
        out = lay.outputs.split(ys)
        loop.check_drift(out.pop("drift")[0])
        full = np.vstack([x0[None, :], states[:, :-1].T])  # x_0..x_{N-1}, (N, state)
        signals = {k: v.T for k, v in out.items()}
        signals["theta"] = full[:, lay.state["theta"]]
        signals["dtheta"] = full[:, lay.state["dtheta"]]
        return loop.result(signals, parameters=p, engine="compiled", timing={"simulation_s": wall})

    def population(self, X: np.ndarray, *, threads: int = 1) -> PopulationRuns:
        """Runs for every row of ``X`` (P, n_parameters), in one call of the compiled loop
        mapped over the population (``threads`` > 1: CasADi's thread map).

        Rows are not checked (the caller screens them); a run that lost its plant's forward
        kinematics is flagged in ``ok``, not raised.
        """
        loop, lay = self.loop, self.loop.layout
        X = np.atleast_2d(np.asarray(X, dtype=float))
        p, n = X.shape[0], loop.n_samples
        fn = self._population_function(p, int(threads))
        x0 = loop.initial_state.vector()
        th, drift = (np.asarray(v) for v in fn(x0, loop.reference.T, X.T))
        theta = np.empty((p, n, th.shape[0]))
        theta[:, 0] = x0[lay.state["theta"]]
        theta[:, 1:] = th.reshape(th.shape[0], p, n).transpose(1, 2, 0)[:, :-1]
        worst = drift.reshape(p, n).max(axis=1)
        return PopulationRuns(theta, worst, worst <= loop.plant_kind.drift_tolerance)

    def _population_function(self, p: int, threads: int) -> ca.Function:
        fn = self._populations.get((p, threads))
        if fn is None:
            lay = self.loop.layout
            base = self.library.functions["closed_loop"]
            mapped = base.map(p, "thread", threads) if threads > 1 else base.map(p)
            x0 = ca.MX.sym("x0", lay.state.size)
            ref = ca.MX.sym("reference", *base.sparsity_in(1).shape)
            w = ca.MX.sym("parameters", lay.n_parameters, p)
            states, outputs = mapped(ca.repmat(x0, 1, p), ca.repmat(ref, 1, p), w)
            fn = self._populations[(p, threads)] = ca.Function(
                "population",
                [x0, ref, w],
                [states[lay.state["theta"], :], outputs[lay.outputs["drift"], :]],
            )
        return fn
