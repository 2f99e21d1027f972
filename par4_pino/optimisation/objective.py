r"""The objective of the bat-algorithm search (eq 48), on the compiled closed loop.

Eq (48), g = ‖max(e)‖₂, read with |e| is flat in the paper's setting (every candidate starts
at |e_i(0)| = 0.2 rad). Forms (``form``): ``"max_after"`` (default, the max-norm after
``settle_time``), ``"signed_max"``, ``"iae"`` and ``"abs_max"`` (the degenerate reading). A
run whose simulation fails or is non-finite scores +inf.

The forms and why: docs/theory.md, §Eqs (41)–(48) (Module notes:
``par4_pino.optimisation.objective``), docs/paper-notes.md (v).
"""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import whole_number
from ..control.fuzzy import N_WIDTHS
from ..errors import InvalidInputError, InvalidTypeError

if TYPE_CHECKING:  # pragma: no cover
    from ..params import RobotParameters
    from ..simulation import CompiledLoop
    from ..trajectory import Trajectory

FORMS = ("max_after", "signed_max", "iae", "abs_max")
#: Compiled closed loops of this process, by objective fingerprint: a worker that receives
#: the (pickled, loop-less) objective again reuses the loop it built for the first task.
_LOOPS: dict[str, Any] = {}
#: Search box of the widths: each gap in [0.01, 0.3]. The default gap is 0.1; the upper
#: bound lets a 7-term set span up to 3× the default universe (outer vertex 0.9), the lower
#: keeps every triangle at least a tenth of the default wide (no near-zero divisions).
WIDTH_BOUNDS = (0.01, 0.3)


def score(
    theta: np.ndarray, theta_d: np.ndarray, t: np.ndarray, form: str, settle_time: float
) -> np.ndarray:
    """g of eq (48) in the chosen form for runs θ (P, N, 4) against θ_d (N, 4); (P,)."""
    e = theta - theta_d[None]
    if form == "max_after":
        per_joint = np.max(np.abs(e[:, t >= settle_time]), axis=1)
    elif form == "signed_max":
        per_joint = np.max(e, axis=1)
    elif form == "iae":
        dt = float(t[1] - t[0])
        per_joint = np.sum(np.abs(e), axis=1) * dt
    elif form == "abs_max":
        per_joint = np.max(np.abs(e), axis=1)
    else:
        raise InvalidInputError(
            f"unknown objective form {form!r}; choose one of {', '.join(FORMS)}"
        )
    g = np.linalg.norm(per_joint, axis=1)
    return np.where(np.isfinite(g), g, np.inf)


class WidthsObjective:
    """g(L) of eq (48) for the 21 fuzzy widths L: one TFFPD closed-loop run per candidate.

    Picklable: workers rebuild (or load from the disk cache) the compiled closed loop on
    first use. A population is evaluated with the compiled loop mapped over it in one call.

    Args:
        form: see the module docstring.
        settle_time: t_s of ``"max_after"`` [s].
        robot: the robot's parameters (default: ``robot_file``'s, or the default robot).
        robot_file: parameter file of the robot, read once here.
        trajectory: options of :class:`~par4_pino.trajectory.PickAndPlaceSpec`, or any
            sampled :class:`~par4_pino.trajectory.Trajectory` (a planned cycle, a file's):
            the reference every candidate tracks, at its own sample time.
        settings: options of :class:`~par4_pino.simulation.SimulationSettings`.
        plant: the plant the candidates run on (``"simplified"``, or ``"complete"``: the
            exact closed chain, compiled — the plant Table III scores).
        model: the model of TFFPD's offline feedforward (the paper's: ``"simplified"``).
        threads: threads of the population map (CasADi ``thread`` map).
        controller: the controller whose fuzzy widths are optimised (a registered one with
            widths; the paper's ``"tffpd"``).
    """

    def __init__(
        self,
        form: str = "max_after",
        settle_time: float = 0.1,
        *,
        robot: RobotParameters | None = None,
        robot_file: str | None = None,
        trajectory: dict | Trajectory | None = None,
        settings: dict | None = None,
        plant: str = "simplified",
        model: str = "simplified",
        threads: int = 1,
        controller: str = "tffpd",
    ):
        from ..params import RobotParameters, load_robot
        from ..trajectory import PickAndPlaceSpec, Trajectory

        if robot is not None and robot_file is not None:
            raise InvalidInputError("give the robot or its robot_file, not both")
        if form not in FORMS:
            raise InvalidInputError(
                f"unknown objective form {form!r}; choose one of {', '.join(FORMS)}"
            )
        if isinstance(trajectory, Trajectory):
            #: the sampled reference, or None for a PickAndPlaceSpec's options
            self.reference: Trajectory | None = trajectory
            duration = float(trajectory.t[-1] - trajectory.t[0])
            trajectory = None
        elif trajectory is None or isinstance(trajectory, dict):
            self.reference = None
            duration = PickAndPlaceSpec(**dict(trajectory or {})).duration
        else:
            raise InvalidInputError(
                f"trajectory must be PickAndPlaceSpec options (a dict) or a Trajectory, "
                f"got {type(trajectory).__name__}"
            )
        if form == "max_after" and not 0 <= settle_time < duration:
            raise InvalidInputError(
                f"settle_time must be in [0, {duration}) s (the trajectory's duration), "
                f"got {settle_time!r}"
            )
        self.form = form
        self.settle_time = float(settle_time)
        if robot is not None and not isinstance(robot, RobotParameters):
            raise InvalidTypeError(
                f"robot must be RobotParameters (load_robot(FILE)), got {type(robot).__name__}"
            )
        #: The robot, by value: what is optimised is what is compared, whatever its source.
        self.robot = robot if robot is not None else load_robot(robot_file)
        self.trajectory = dict(trajectory or {})
        self.settings = dict(settings or {})
        from ..simulation import SimulationSettings

        try:  # the options of SimulationSettings, checked now (not at the first run)
            SimulationSettings(**self.settings)
        except TypeError as exc:
            raise InvalidInputError(f"settings: {exc}") from None
        from ..robot import check_model
        from ..simulation import PLANTS, check_plant

        self.plant = check_plant(plant)
        if PLANTS[self.plant].symbolic_step is None:
            raise InvalidInputError(f"the {self.plant!r} plant cannot run in the compiled loop")
        self.model = check_model(model)
        from ..control import CONTROLLERS

        self.controller = CONTROLLERS.key(controller)
        if not getattr(CONTROLLERS[self.controller], "has_widths", False):
            raise InvalidInputError(
                f"controller {self.controller!r} has no fuzzy widths to optimise"
            )
        self.threads = whole_number("threads", threads, 1)
        self._loop = None

    def describe(self) -> dict[str, Any]:
        """Plain-data identity of the objective (saved with results, hashed for checkpoints)."""
        return {
            "form": self.form,
            "settle_time": self.settle_time,
            "robot": self.robot.name,
            "robot_fingerprint": self.robot.fingerprint(),
            "trajectory": self.trajectory if self.reference is None else _identity(self.reference),
            "settings": self.settings,
            # the default changed (issue 18): a checkpoint of the other start is refused
            "initial_error_convention": self._convention(),
            "controller": self.controller,
            "plant": self.plant,
            "model": self.model,
        }

    def _convention(self) -> str:
        from ..simulation import SimulationSettings

        return SimulationSettings(**self.settings).initial_error_convention

    def fingerprint(self) -> str:
        """Hash of :meth:`describe`, so a checkpoint of another objective is refused."""
        return hashlib.sha256(json.dumps(self.describe(), sort_keys=True).encode()).hexdigest()

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_loop"] = None
        return state

    @property
    def loop(self) -> CompiledLoop:
        """The compiled closed loop of TFFPD (built on first use, once per process)."""
        if self._loop is None:
            self._loop = _LOOPS.get(self.fingerprint())
        if self._loop is None:
            from ..robot import Robot
            from ..simulation import ClosedLoop, SimulationSettings
            from ..trajectory import PickAndPlaceSpec

            self._loop = ClosedLoop(
                self.controller,
                self.plant,
                robot=Robot(self.robot),
                trajectory=(
                    PickAndPlaceSpec(**self.trajectory)
                    if self.reference is None
                    else self.reference
                ),
                settings=SimulationSettings(**self.settings),
                model=self.model,
            ).compiled()
            _LOOPS[self.fingerprint()] = self._loop
        return self._loop

    @property
    def dimension(self) -> int:
        """d, the number of widths a candidate holds (the loop's controller parameters)."""
        return self.loop.loop.layout.n_parameters

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """g for every row of X (P, d); (P,)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        d = self.dimension
        if X.ndim != 2 or X.shape[1] != d:
            raise InvalidInputError(f"expected candidates of {d} widths, got shape {X.shape}")
        ok = np.all(np.isfinite(X), axis=1) & np.all(X > 0, axis=1)
        out = np.full(X.shape[0], np.inf)
        if not ok.any():
            return out
        runs = self.loop.population(X[ok], threads=self.threads)
        tr = self.loop.trajectory
        g = score(runs.theta, tr.theta, tr.t, self.form, self.settle_time)
        # a run whose plant lost its forward kinematics is a failed simulation: +inf
        out[ok] = np.where(runs.ok, g, np.inf)
        return out


def _identity(tr: Trajectory) -> dict[str, Any]:
    """Plain-data identity of a sampled reference: its size, span and a hash of its samples."""
    h = hashlib.sha256()
    for name in ("t", "theta", "dtheta", "ddtheta"):
        h.update(np.ascontiguousarray(getattr(tr, name), dtype=float).tobytes())
    return {
        "sampled": True,
        "n_samples": int(len(tr.t)),
        "duration": float(tr.t[-1] - tr.t[0]),
        "sha256": h.hexdigest(),
    }


def default_bounds() -> tuple[np.ndarray, np.ndarray]:
    """The search box of the 21 widths, see :data:`WIDTH_BOUNDS`."""
    return np.full(N_WIDTHS, WIDTH_BOUNDS[0]), np.full(N_WIDTHS, WIDTH_BOUNDS[1])


__all__ = ["FORMS", "WIDTH_BOUNDS", "WidthsObjective", "default_bounds", "score"]
