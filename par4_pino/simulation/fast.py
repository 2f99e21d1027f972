r"""The compiled fast path: the whole closed loop on the simplified plant as one C function.

One control period — controller (TFPD, TFFPD with the fuzzy tuner symbolic in the 21 widths,
or CTC), saturation, the uncertainty of eq (50) and one RK4 step of the simplified plant — is
a CasADi step function of the state x = (θ, θ̇, χ) (χ only warm-starts forward kinematics).
``mapaccum`` repeats it over the N samples of the reference as a C loop (not unrolled), and
the result is compiled and cached by :mod:`par4_pino.codegen`. It computes exactly what the
reference loop of :mod:`par4_pino.simulation.loop` computes (tested to ≤ 1e-9 rad).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..codegen import compile_functions, symbolic_library
from ..control import Reference, make_controller, saturate, uncertainty
from ..control.fuzzy import N_WIDTHS, _np_check_widths
from ..errors import ConvergenceError
from ..trajectory import PickAndPlaceSpec, Trajectory
from .loop import FK_DRIFT_TOLERANCE, SimulationSettings
from .result import SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot


class FastClosedLoop:
    """The closed loop of one controller on the simplified plant, compiled.

    Args:
        controller: ``"tfpd"``, ``"tffpd"`` or ``"ctc"``.
        robot: the robot (default: the default robot).
        trajectory: the reference (default: the paper's cycle).
        settings: the §V setting.
        compiled: compile to C (default) or evaluate in CasADi's virtual machine.
        **controller_options: gains and fuzzy tuner options (the widths are an input).
    """

    def __init__(
        self,
        controller: str = "tffpd",
        *,
        robot: Robot | None = None,
        trajectory: Trajectory | PickAndPlaceSpec | None = None,
        settings: SimulationSettings | None = None,
        compiled: bool = True,
        **controller_options: Any,
    ) -> None:
        from ..robot import Robot

        self.robot = robot if robot is not None else Robot.default()
        self.settings = settings if settings is not None else SimulationSettings()
        self.trajectory = (
            trajectory if isinstance(trajectory, Trajectory) else self.robot.trajectory(trajectory)
        )
        self.controller = make_controller(controller, **controller_options)
        tr = self.trajectory
        self.tau_d = (
            self.robot.feedforward(tr)
            if not self.controller.needs_model
            else np.zeros_like(tr.theta)
        )
        self.reference = np.ascontiguousarray(
            np.hstack([tr.theta, tr.dtheta, tr.ddtheta, self.tau_d])
        )
        fn = self._build()
        name = f"par4_loop_{self.controller.name}_{self.robot.params.fingerprint()}"
        self.library = (
            compile_functions({fn.name(): fn}, name=name)
            if compiled
            else symbolic_library({fn.name(): fn}, name=name)
        )
        self._run = self.library.evaluator(fn.name())

    @property
    def n_samples(self) -> int:
        """N, the number of control samples."""
        return len(self.trajectory)

    def _build(self) -> ca.Function:
        sm = self.robot.simplified_model
        s = self.settings
        dt = float(self.trajectory.spec.dt)
        x = ca.SX.sym("x", 12)
        r = ca.SX.sym("r", 16)
        w = ca.SX.sym("w", self.n_widths)
        theta, dtheta, chi = x[0:4], x[4:8], x[8:12]
        ref = Reference(r[0:4], r[4:8], r[8:12], r[12:16])

        def dynamics(th, dth):  # the state's χ is FK(θ) already (to round-off)
            return sm.mass_matrix(chi, th), sm.coriolis_dtheta(chi, th, dth), sm.gravity(chi, th)

        cmd = self.controller.control(theta, dtheta, ref, dynamics=dynamics, widths=w)
        tau = saturate(cmd.tau, s.torque_limit)
        f = uncertainty(theta, dtheta, s.uncertainty)
        th, dth, c, err = sm.plant_step(chi, theta, dtheta, tau - f, dt)
        y = ca.vertcat(tau, cmd.tau, f, cmd.kp, cmd.kd, err)
        step = ca.Function("loop_step", [x, r, w], [ca.vertcat(th, dth, c), y], {"cse": True})
        n = self.n_samples
        acc = step.mapaccum("loop_acc", n)
        x0, refs, wp = (
            ca.MX.sym("x0", 12),
            ca.MX.sym("reference", 16, n),
            ca.MX.sym("widths", self.n_widths),
        )
        xs, ys = acc(x0, refs, ca.repmat(wp, 1, n))
        return ca.Function(
            "closed_loop",
            [x0, refs, wp],
            [xs, ys],
            ["x0", "reference", "widths"],
            ["states", "outputs"],
        )

    def initial_state(self) -> np.ndarray:
        """x(0) = (θ_d(0) − offset, 0, χ(θ(0)))."""
        tr = self.trajectory
        theta0 = tr.theta[0] - self.settings.initial_offset
        chi0 = self.robot.forward_kinematics(theta0, guess=tr.chi[0])
        return np.concatenate([theta0, np.zeros(4), chi0])

    @property
    def n_widths(self) -> int:
        """Widths the loop takes: the tuner's (21, or 21 per fuzzy controller); 21 otherwise."""
        tuner = getattr(self.controller, "tuner", None)
        return N_WIDTHS if tuner is None else len(tuner.widths)

    def _widths(self, widths) -> np.ndarray:
        tuner = getattr(self.controller, "tuner", None)
        if widths is None:
            return np.asarray(tuner.widths if tuner is not None else np.full(N_WIDTHS, 0.1))
        return np.array(_np_check_widths(widths, self.n_widths))

    def _check_drift(self, err: np.ndarray) -> None:
        worst = float(np.max(err))
        if not worst <= FK_DRIFT_TOLERANCE:
            k = int(np.argmax(~(err <= FK_DRIFT_TOLERANCE)))
            raise ConvergenceError(
                "simplified plant forward kinematics",
                worst,
                2,
                detail=f"first at t = {self.trajectory.t[k]:.6g} s (the reference loop raises too)",
            )

    def run_theta(self, widths=None) -> np.ndarray:
        """θ(t) of one run, (N, 4) [rad]; cheapest call, for optimisation.

        Raises:
            ConvergenceError: if the plant's forward kinematics failed (as the reference loop).
        """
        states, ys = self._run(self.initial_state(), self.reference.T.copy(), self._widths(widths))
        self._check_drift(ys[20])
        return self._theta(states)

    def _theta(self, states: np.ndarray) -> np.ndarray:
        # states (12, N): x_1..x_N; θ_k for k = 0..N-1 is [x_0, x_1..x_{N-1}]
        theta = np.empty((self.n_samples, 4))
        theta[0] = self.initial_state()[:4]
        theta[1:] = states[0:4, :-1].T
        return theta

    def run(self, widths=None) -> SimulationResult:
        """One closed-loop run, as a :class:`SimulationResult` (plant ``simplified``)."""
        w = self._widths(widths)
        x0 = self.initial_state()
        t0 = time.perf_counter()
        states, ys = self._run(x0, self.reference.T.copy(), w)
        wall = time.perf_counter() - t0
        self._check_drift(ys[20])
        tr = self.trajectory
        th = np.vstack([x0[None, 0:8], states[0:8, :-1].T])
        ys = ys.T
        ctrl = self.controller.settings()
        if "widths" in ctrl:
            ctrl["widths"] = w.tolist()
        return SimulationResult(
            t=tr.t,
            theta=th[:, 0:4],
            dtheta=th[:, 4:8],
            theta_d=tr.theta,
            dtheta_d=tr.dtheta,
            tau=ys[:, 0:4],
            tau_command=ys[:, 4:8],
            tau_d=self.tau_d,
            disturbance=ys[:, 8:12],
            kp=ys[:, 12:16],
            kd=ys[:, 16:20],
            controller=ctrl,
            plant="simplified",
            settings={
                **asdict(self.settings),
                "dt": float(tr.spec.dt),
                "trajectory": asdict(tr.spec),
                "robot": self.robot.params.name,
                "robot_fingerprint": self.robot.params.fingerprint(),
                "robot_parameters": self.robot.params.to_dict(),
                "fast_path": True,
            },
            timing={"simulation_s": wall},
        )
