r"""The compiled engine: the whole closed loop of a :class:`~.spine.ClosedLoop` as one C function.

One control period — the controller (its tunable parameters, e.g. the fuzzy widths, a
symbolic input), saturation, the uncertainty of eq (50) and the plant's symbolic step — is a
CasADi step function of the state x = (θ, θ̇, χ) (:class:`~.spine.LoopLayout`; χ only
warm-starts forward kinematics). ``mapaccum`` repeats it over the N samples of the reference
as a C loop (not unrolled), and the result is compiled and cached by :mod:`par4_pino.codegen`.
It computes exactly what the reference engine computes (tested to ≤ 1e-9 rad).
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..codegen import cached_library, compile_functions, symbolic_library
from ..control import Reference
from ..control.controllers import model_label
from ..errors import AssemblyModeError, DriftError, InterferenceError, InvalidInputError
from ..kinematics.modes import gaps, mode_codes
from .period import control_period
from .spine import ClosedLoop, register_engine
from .variations import varied_step

if TYPE_CHECKING:  # pragma: no cover
    from .result import SimulationResult


@dataclass(frozen=True)
class PopulationRuns:
    """Runs of one loop for a population of parameter vectors.

    Attributes:
        theta: θ(t) of every run, (P, N, n) [rad].
        drift: largest plant drift of every run, (P,) [m].
        ok: runs whose drift stayed within the plant's tolerance and whose pose stayed in the
            working assembly mode (:meth:`~.spine.ClosedLoop.check_modes`), (P,) bool.
        tau: the torque applied (after saturation and any actuator lag) of every run,
            (P, N, n) [N m], if asked for (``torque=True``), else None.
        gap: the smallest and largest gap g = Δz0 + pφ between the sub-platforms of every
            run over x_0..x_{N−1} (:func:`~par4_pino.kinematics.modes.gaps`), (P, 2) [m]
            (NaN where a run's poses are not finite): what another choice of interference
            limits would have refused.
    """

    theta: np.ndarray
    drift: np.ndarray
    ok: np.ndarray
    tau: np.ndarray | None = None
    gap: np.ndarray | None = None


#: Compiled closed loops of this process by structure (:func:`_structure`): loops that differ
#: only in their reference and initial state (another cycle, another initial offset) share one.
_LIBRARIES: dict[tuple[str, bool], Any] = {}


def _structure(loop: ClosedLoop) -> str:
    """Everything the compiled loop's function depends on, as a string: the controller (its
    type, fields and settings), the plant, the robot, the setting but the initial offset, the
    period, the number of samples and the variation's structure. The reference, the initial
    state and the parameters are inputs."""
    ctrl = loop.controller
    start = ("initial_offset", "initial_error_convention")  # the initial state: an input
    s = {k: v for k, v in asdict(loop.settings).items() if k not in start}
    what = {
        "controller": [type(ctrl).__module__, type(ctrl).__qualname__, repr(ctrl)],
        "settings": ctrl.settings(),
        "plant": loop.plant,
        "robot": loop.robot.params.fingerprint(),
        "simulation": s,
        "limits": repr(loop.torque_limits),
        "dt": loop.dt,
        "n": loop.n_samples,
        "differenced": None if loop.variation is None else loop.variation.differenced_velocity,
    }
    return json.dumps(what, sort_keys=True, default=str)


def _library_name(loop: ClosedLoop) -> str:
    ctrl, kind = loop.controller, loop.plant_kind
    varied = "" if loop.variation is None else "_varied"
    model = re.sub(r"\W", "_", model_label(ctrl.model))  # a name, or a model object's
    return f"par4_loop_{ctrl.name}_{model}_{kind.name}{varied}_{loop.robot.params.fingerprint()}"


def _is_warm(loop: ClosedLoop) -> bool:
    """Is the compiled loop of ``loop`` ready without compiling: built in this process, or
    in the cache under its source key (then loaded now)? ``"auto"`` runs it if so."""
    key = (_structure(loop), True)
    if key not in _LIBRARIES:
        name = _library_name(loop)

        def functions() -> dict[str, ca.Function]:
            fn = _loop_function(loop)
            return {fn.name(): fn}

        lib = cached_library(name, loop.robot.source_key(name, key[0]), functions=functions)
        if lib is None:
            return False
        _LIBRARIES[key] = lib
    return True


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
            raise InvalidInputError(
                f"the {kind.name!r} plant has no compiled step; use the reference engine"
            )
        self.loop = loop
        key = (_structure(loop), bool(compiled))
        if key not in _LIBRARIES:  # built once per process for loops of the same structure
            name = _library_name(loop)

            def functions() -> dict[str, ca.Function]:
                fn = _loop_function(loop)
                return {fn.name(): fn}

            if compiled:  # a warm cache loads it by its source key, building nothing
                _LIBRARIES[key] = compile_functions(
                    functions, name=name, source_key=loop.robot.source_key(name, key[0])
                )
            else:
                _LIBRARIES[key] = symbolic_library(functions(), name=name)
        self.library = _LIBRARIES[key]
        self._run = self.library.evaluator("closed_loop")
        self._populations: dict[tuple[int, int, bool], Any] = {}

    #: Is this loop's compiled library ready without compiling (``engine="auto"``)?
    is_warm = staticmethod(_is_warm)

    @property
    def trajectory(self):
        """The loop's reference trajectory."""
        return self.loop.trajectory

    @property
    def n_samples(self) -> int:
        """N, the number of control samples."""
        return self.loop.n_samples

    def _inputs(self, parameters: Any, variation: Any) -> tuple[list[np.ndarray], np.ndarray]:
        """The compiled loop's inputs of one run, and the controller parameters used."""
        loop = self.loop
        p = loop.parameters(parameters)
        v = loop.variation_vector(variation)
        args = [loop.initial_vector(v), loop.reference.T.copy(), p]
        if loop.variation is not None:
            args.append(v)
        return args, p

    def _states_to_theta(self, x0: np.ndarray, states: np.ndarray) -> np.ndarray:
        """θ_k for k = 0..N−1 from x_0 and the states x_1..x_N, (N, n)."""
        sl = self.loop.layout.state["theta"]
        return np.vstack([x0[None, sl], states[sl, :-1].T])

    def run_theta(self, parameters: Any = None, variation: Any = None) -> np.ndarray:
        """θ(t) of one run, (N, n) [rad]; the cheapest call.

        Raises:
            DriftError: if the plant's forward kinematics failed (as the reference engine).
        """
        loop = self.loop
        args, _ = self._inputs(parameters, variation)
        states, ys = self._run(*args)
        self._check(states, ys[loop.layout.outputs["drift"]][0])
        return self._states_to_theta(args[0], states)

    def _check(self, states: np.ndarray, drift: np.ndarray) -> None:
        """The reference engine's checks on the states x_1..x_{N-1}, in its order: the
        divergence, the drift and the assembly mode of each sample, the first failing sample
        raising (:meth:`~.spine.ClosedLoop.check_sample`)."""
        loop, lay = self.loop, self.loop.layout.state
        chi, theta = states[lay["chi"], :-1].T, states[lay["theta"], :-1].T
        drift = np.asarray(drift)[:-1]  # the step from the last sample is not taken
        bad = ~(drift <= loop.plant_kind.drift_tolerance)
        outside = mode_codes(loop.robot.params, chi) != 0
        failed = bad | outside
        k = loop.first_divergence(theta, failed, 1)
        failure = None
        try:
            if outside.any() and not (bad.any() and np.argmax(bad) <= np.argmax(outside)):
                loop.check_modes(chi, theta, 1)
            loop.check_drift(drift)
        except (DriftError, AssemblyModeError, InterferenceError) as exc:
            failure = exc
        first = int(np.argmax(failed)) if failed.any() else None  # x_{first+1} failed first
        if k is not None and (first is None or k <= first):  # diverged before (or as) it failed
            loop.raise_unstable(k + 1, theta[k], failure if failed[k] else None)
        if failure is not None:  # the plant failed before the loop diverged
            raise failure

    def run(self, parameters: Any = None, variation: Any = None) -> SimulationResult:
        """One run, as a :class:`~par4_pino.simulation.SimulationResult` (``variation``: the
        plant variation's numbers, default the loop's own)."""
        loop, lay = self.loop, self.loop.layout
        args, p = self._inputs(parameters, variation)
        x0 = args[0]
        t0 = time.perf_counter()
        states, ys = self._run(*args)
        wall = time.perf_counter() - t0
        out = lay.outputs.split(ys)
        self._check(states, out.pop("drift")[0])
        full = np.vstack([x0[None, :], states[:, :-1].T])  # x_0..x_{N-1}, (N, state)
        signals = {k: v.T for k, v in out.items()}
        signals["theta"] = full[:, lay.state["theta"]]
        signals["dtheta"] = full[:, lay.state["dtheta"]]
        signals["chi"] = full[:, lay.state["chi"]]
        return loop.result(
            signals,
            parameters=p,
            engine="compiled",
            timing={"simulation_s": wall},
            variation=args[3] if len(args) > 3 else None,
        )

    def population(
        self,
        X: np.ndarray | None = None,
        *,
        variations: np.ndarray | None = None,
        threads: int = 1,
        torque: bool = False,
    ) -> PopulationRuns:
        """Runs for every row of ``X`` (P, n_parameters) and of ``variations``
        (P, n_variation; :meth:`PlantVariation.vector` rows), in one call of the compiled loop
        mapped over the population (``threads`` > 1: CasADi's thread map). Either may be
        None: the controller's own parameters, or the loop's own variation, for every run.

        Rows are not checked (the caller screens them); a run that lost its plant's forward
        kinematics or left the working assembly mode is flagged in ``ok``, not raised.
        ``torque``: also return the applied torques.

        Raises:
            ValueError: neither is given, their numbers of rows differ, or ``variations`` for
                a loop without a plant variation.
        """
        loop, lay = self.loop, self.loop.layout
        if variations is not None and loop.variation is None:
            raise InvalidInputError("this loop has no plant variation; build it with variation=")
        rows = [np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, variations) if a is not None]
        if not rows:
            raise InvalidInputError("give the parameter rows X, the variation rows, or both")
        p = rows[0].shape[0]
        if any(r.shape[0] != p for r in rows):
            raise InvalidInputError(
                f"X and variations must have as many rows, got {[len(r) for r in rows]}"
            )
        W = np.tile(loop.parameters(), (p, 1)) if X is None else rows[0]
        args = [None, loop.reference.T, W.reshape(p, lay.n_parameters).T]
        if loop.variation is None:
            X0 = np.tile(loop.initial_vector()[:, None], (1, p))
        else:
            V = np.tile(loop.variation_vector(), (p, 1)) if variations is None else rows[-1]
            V = V.reshape(p, lay.n_variation)
            X0 = np.column_stack([loop.initial_vector(v) for v in V])
            args.append(V.T)
        args[0] = X0
        n = loop.n_samples
        fn = self._population_function(p, int(threads), bool(torque))
        outs = [np.asarray(v) for v in fn(*args)]
        th, chi, drift = outs[0], outs[1], outs[2]
        theta = np.empty((p, n, th.shape[0]))
        theta[:, 0] = X0[lay.state["theta"]].T
        theta[:, 1:] = th.reshape(th.shape[0], p, n).transpose(1, 2, 0)[:, :-1]
        poses = chi.reshape(chi.shape[0], p, n)[:, :, :-1].transpose(1, 2, 0)  # x_1..x_{N-1}
        working = ~mode_codes(loop.robot.params, poses).any(axis=1)
        with np.errstate(invalid="ignore"):
            g = np.concatenate(
                [
                    gaps(loop.robot.params, X0[lay.state["chi"]].T)[:, None],
                    gaps(loop.robot.params, poses),
                ],
                axis=1,
            )
            finite = np.all(np.isfinite(g), axis=1)
            gap = np.where(finite[:, None], np.column_stack([g.min(1), g.max(1)]), np.nan)
        worst = drift.reshape(p, n).max(axis=1)
        tau = None
        if torque:
            tau = outs[3].reshape(outs[3].shape[0], p, n).transpose(1, 2, 0)
        ok = (worst <= loop.plant_kind.drift_tolerance) & working
        return PopulationRuns(theta, worst, ok, tau, gap)

    def _population_function(self, p: int, threads: int, torque: bool = False) -> ca.Function:
        fn = self._populations.get((p, threads, torque))
        if fn is None:
            lay = self.loop.layout
            base = self.library.functions["closed_loop"]
            mapped = base.map(p, "thread", threads) if threads > 1 else base.map(p)
            x0 = ca.MX.sym("x0", lay.state.size, p)
            ref = ca.MX.sym("reference", *base.sparsity_in(1).shape)
            w = ca.MX.sym("parameters", lay.n_parameters, p)
            ins = [x0, ref, w]
            if self.loop.variation is not None:
                ins.append(ca.MX.sym("variation", lay.n_variation, p))
            states, outputs = mapped(ins[0], ca.repmat(ref, 1, p), *ins[2:])
            outs = [
                states[lay.state["theta"], :],
                states[lay.state["chi"], :],
                outputs[lay.outputs["drift"], :],
            ]
            if torque:
                outs.append(outputs[lay.outputs["tau"], :])
            fn = self._populations[(p, threads, torque)] = ca.Function("population", ins, outs)
        return fn


def _loop_function(loop: ClosedLoop) -> ca.Function:
    """The closed loop of ``loop`` as one CasADi Function (``mapaccum`` of one period)."""
    lay, robot, ctrl = loop.layout, loop.robot, loop.controller
    varied = loop.variation is not None
    x = ca.SX.sym("x", lay.state.size)
    r = ca.SX.sym("r", lay.reference.size)
    w = ca.SX.sym("w", lay.n_parameters)
    v = ca.SX.sym("v", lay.n_variation)
    xs = lay.state.split(x)
    ref = Reference(*lay.reference.split(r).values())
    model = robot.symbolic_model(ctrl.model) if ctrl.needs_model else None

    def control(seen, rate, ref):
        seen_chi = xs["chi"]
        if varied:  # the pose of the measured θ: one Newton step from FK(θ) (a quantum away)
            seen_chi = robot.kinematic_model.fk_newton(xs["chi"], seen, 1)[0]
        dynamics = None
        if model is not None:

            def dynamics(th, dth):  # the state's χ is FK(θ) already (to round-off)
                return model.terms(th, dth, chi=seen_chi)

        return ctrl.control(seen, rate, ref, dynamics=dynamics, parameters=w)

    if varied:
        plant = varied_step(robot, loop.plant)

        def step(chi, theta, dtheta, tau):
            return plant(chi, theta, dtheta, tau, loop.dt, v)
    else:
        plant = loop.plant_kind.symbolic_step(robot)

        def step(chi, theta, dtheta, tau):
            return plant(chi, theta, dtheta, tau, loop.dt)

    x_next, out = control_period(loop, xs, ref, control=control, step=step, variation=v)
    x_next = ca.vertcat(*(x_next[k] for k in lay.state))
    y = ca.vertcat(*(out[k] for k in lay.outputs))
    assert y.numel() == lay.outputs.size
    ins, names = [x, r, w], ["x0", "reference", "parameters"]
    if varied:
        ins, names = [*ins, v], [*names, "variation"]
    one = ca.Function("loop_step", ins, [x_next, y], {"cse": True})
    n = loop.n_samples
    acc = one.mapaccum("loop_acc", n)
    x0 = ca.MX.sym("x0", lay.state.size)
    refs = ca.MX.sym("reference", lay.reference.size, n)
    wp = ca.MX.sym("parameters", lay.n_parameters)
    outer = [x0, refs, wp]
    args = [x0, refs, ca.repmat(wp, 1, n)]
    if varied:
        vp = ca.MX.sym("variation", lay.n_variation)
        outer.append(vp)
        args.append(ca.repmat(vp, 1, n))
    states, outputs = acc(*args)
    return ca.Function("closed_loop", outer, [states, outputs], names, ["states", "outputs"])
