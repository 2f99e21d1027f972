"""A Meshcat viewer of the complete robot: every body of the closed chain, animated in the page.

The scene is the complete model's Pinocchio tree with its URDF's visual geometry, drawn by
``pinocchio.visualize.MeshcatVisualizer``; every configuration shown is a closed one
(:meth:`CompleteModel.assemble`). An animation is sent once as a meshcat ``Animation``, so it
plays without Python and survives in an exported page. The scene paths (``par4/robot``,
``par4/end_effector``, ``par4/path``, ``par4/tracking_error``): docs/cli.md, §``par4 view``
(Module notes: ``par4_pino.viewer.viewer``).
"""

from __future__ import annotations

import math
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from .._checks import positive_number, real_array
from .._io import atomic_write_text, check_path_type
from ..complete import AssemblyError, generate_urdf
from ..errors import (
    ForwardKinematicsError,
    InterferenceError,
    InvalidInputError,
    InvalidTypeError,
    OutputError,
)
from ..params import POSE_DOF
from ._scene import facing, polyline, text_label, translation, tube
from ._server import COMMAND_TIMEOUT, MeshcatServer, Window
from .errors import ViewerError

if TYPE_CHECKING:  # pragma: no cover
    from ..complete import Assembly
    from ..robot import Robot
    from ..simulation import SimulationResult
    from ..trajectory import Trajectory

__all__ = [
    "DEFAULT_FPS",
    "AnimationInfo",
    "RobotViewer",
    "ViewerError",
    "animate_reference",
    "animate_result",
    "frame_indices",
]

ROOT = "par4"
ROBOT_NODE = f"{ROOT}/robot"
VISUALS_NODE = f"{ROBOT_NODE}/visuals"
END_EFFECTOR_NODE = f"{ROOT}/end_effector"
PATH_NODE = f"{ROOT}/path"
ERROR_NODE = f"{ROOT}/tracking_error"
END_EFFECTOR_FRAME = "end_effector"

#: Animation frame rate [1/s]: samples are thinned to about this many per second shown.
DEFAULT_FPS = 30.0
#: Largest number of vertices of the end-effector path line.
PATH_POINTS = 400
PATH_COLOR = 0xD4006A
#: Colours of the joints' error bars (matplotlib's first four).
JOINT_COLORS = (0x1F77B4, 0xFF7F0E, 0x2CA02C, 0xD62728)
#: Camera position relative to the robot's centre, world axes (z up) [m].
CAMERA_OFFSET = (0.78, -0.92, 0.62)
#: Camera zoom (1: meshcat's 75° field of view).
CAMERA_ZOOM = 1.7
#: Radius of the tube drawn along the end-effector path [m].
PATH_RADIUS = 0.003
#: Error bars: full height, width, spacing [m]; their group's place on the base plane [m].
BAR_HEIGHT, BAR_WIDTH, BAR_STEP = 0.18, 0.03, 0.05
ERROR_PANEL_ORIGIN = (0.36, 0.26, -0.42)
#: Smallest bar height fraction (a zero scale makes a singular transform).
BAR_FLOOR = 1e-3


@dataclass(frozen=True)
class AnimationInfo:
    """What :meth:`RobotViewer.animate` sent.

    Attributes:
        frames: number of key frames.
        duration: playing time in the browser [s] (simulated time / speed).
        indices: the samples shown, indices into the given arrays, (frames,).
        max_error: max |e| over all samples and joints [rad], or None without an error.
    """

    frames: int
    duration: float
    indices: np.ndarray
    max_error: float | None


def frame_indices(times: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the samples nearest to a grid of step 1/``rate`` [s], first and last included.

    Args:
        times: increasing sample times (N,) [s].
        rate: wanted samples per second of ``times``.

    Returns:
        Increasing unique indices, (M,), M ≈ rate × (t_N − t_0) + 1.
    """
    t = np.asarray(times, dtype=float)
    if t.size == 1:
        return np.zeros(1, dtype=int)
    span = (t[-1] - t[0]) * rate
    if span + 1 >= t.size:  # a grid as fine as the samples or finer: every sample
        return np.arange(t.size)
    n = int(math.floor(span + 1e-9))
    grid = t[0] + np.arange(n + 1) / rate
    hi = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    lo = hi - 1
    idx = np.where(np.abs(t[lo] - grid) <= np.abs(t[hi] - grid), lo, hi)
    return np.unique(np.append(idx, t.size - 1))


def _times(times) -> np.ndarray:
    t = real_array("times", times, finite=False)
    if t.ndim != 1 or t.size == 0:
        raise InvalidInputError(f"times must have shape (N,) with N >= 1, got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InvalidInputError("times must be finite")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InvalidInputError("times must be strictly increasing")
    return t


def _series(x, name: str, n: int, width: int) -> np.ndarray:
    a = real_array(name, x, finite=False)
    if a.shape != (n, width):
        raise InvalidInputError(f"{name} must have shape ({n}, {width}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{name} must be finite")
    return a


def _angle_text(x: float) -> str:
    """An angle [rad] in rad, mrad or µrad, three significant digits."""
    if x >= 0.1 or x == 0.0:
        return f"{x:.3g} rad"
    if x >= 1e-4:
        return f"{x * 1e3:.3g} mrad"
    return f"{x * 1e6:.3g} µrad"


class RobotViewer:
    """Meshcat viewer of the complete robot, with its own meshcat server.

    Use it as a context manager; the server it started is stopped by :meth:`close`, on
    leaving the ``with`` block, when the object is garbage collected, at interpreter exit,
    and (Linux) when this process dies.

    Args:
        robot: the robot (default: :meth:`par4_pino.robot.Robot.default`).
        zmq_url: an already running meshcat server to use instead of starting one (it is
            left running on close).
        open: open the viewer's page in the default web browser.
        timeout: seconds to wait for the server to start and for each of its answers.

    Attributes:
        robot: the robot shown.
        complete: its complete model (Pinocchio tree and assembly).
        visual_model: the Pinocchio ``GeometryModel`` of the URDF's visuals.

    Raises:
        ViewerError: if the server cannot be started or does not answer.
    """

    def __init__(
        self,
        robot: Robot | None = None,
        *,
        zmq_url: str | None = None,
        open: bool = False,
        timeout: float = COMMAND_TIMEOUT,
    ):
        from ..robot import Robot

        if robot is None:
            robot = Robot.default()
        if not isinstance(robot, Robot):
            raise InvalidTypeError(f"robot must be a Robot or None, got {type(robot).__name__}")
        positive_number("timeout", timeout, "seconds")
        self.robot = robot
        self.complete = robot.complete_model()
        model = self.complete.model
        urdf = generate_urdf(robot.params, lumped=self.complete.lumped)
        self.visual_model = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
        self._data = model.createData()
        self._geom_data = pin.GeometryData(self.visual_model)
        self._ee_frame = model.getFrameId(END_EFFECTOR_FRAME)
        if self._ee_frame >= model.nframes:
            raise InvalidInputError(f"the model has no frame {END_EFFECTOR_FRAME!r}")
        self._nodes = [
            (f"{VISUALS_NODE}/{g.name}", k) for k, g in enumerate(self.visual_model.geometryObjects)
        ]
        self._chi: np.ndarray | None = None
        self._animated = False
        self._server: MeshcatServer | None = None
        self._server_pid: int | None = None
        self._window: Window | None = None
        try:
            if zmq_url is None:
                self._server = MeshcatServer(start_timeout=timeout)
                self._server_pid = self._server.pid
                self._window = Window(self._server.zmq_url, self._server.web_url, timeout=timeout)
            else:
                self._window = Window(zmq_url, timeout=timeout)
            self._meshcat = meshcat.Visualizer(window=self._window)
            self._pin = MeshcatVisualizer(model, None, self.visual_model)
            self._pin.initViewer(viewer=self._meshcat)
            self._pin.loadViewerModel(rootNodeName=ROBOT_NODE)
            self._setup_scene()
            if open:
                webbrowser.open(self.url(), new=2)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> RobotViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        if self._window is not None:
            self._window.close()
            self._window = None
        if self._server is not None:
            self._server.stop()
            self._server = None

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._window is None

    @property
    def server_pid(self) -> int | None:
        """Process id of the server this viewer started (None with ``zmq_url``)."""
        return self._server_pid

    @property
    def server_running(self) -> bool:
        """True while open and, if this viewer started its server, while that server lives."""
        if self._window is None:
            return False
        return self._server is None or self._server.running

    def url(self) -> str:
        """The viewer's page, e.g. ``http://127.0.0.1:7000/static/``."""
        self._check_open()
        return self._window.web_url

    def _check_open(self) -> None:
        if self._window is None:
            raise ViewerError("the viewer is closed")

    # ------------------------------------------------------------------ scene
    def _placements(self, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """World poses (4 × 4) of every visual geometry and of the end-effector frame at q."""
        m, d, gd = self.complete.model, self._data, self._geom_data
        pin.forwardKinematics(m, d, q)
        pin.updateGeometryPlacements(m, d, self.visual_model, gd)
        ee = pin.updateFramePlacement(m, d, self._ee_frame).homogeneous
        return [gd.oMg[k].homogeneous for _, k in self._nodes], ee

    def _assemble(self, theta, chi=None, t: float | None = None):
        try:
            asm = self.complete.assemble(theta, chi=chi, chi_guess=self._chi)
        except (AssemblyError, ForwardKinematicsError, InterferenceError) as exc:
            when = "" if t is None else f" at t = {t:.6g} s"
            raise ViewerError(f"cannot show the robot{when}: {exc}") from exc
        self._chi = asm.chi
        return asm

    def _setup_scene(self) -> None:
        vis = self._meshcat
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        x, y, z = CAMERA_OFFSET
        camera = vis["/Cameras/default/rotated/<object>"]
        camera.set_property("position", [x, z, -y])  # three.js axes: y up
        camera.set_property("zoom", CAMERA_ZOOM)
        vis[f"{END_EFFECTOR_NODE}/axes"].set_object(mg.triad(0.12))
        vis[f"{END_EFFECTOR_NODE}/centre"].set_object(
            mg.Sphere(0.012), mg.MeshLambertMaterial(color=PATH_COLOR)
        )
        try:
            q = self._assemble(np.zeros(4)).q
        except ViewerError:  # θ = 0 unreachable for this robot: show nothing yet
            self._centre([-self.robot.params.arms.rod_length, 0.0])
            return
        self._show_still(q)

    def _centre(self, heights) -> None:
        """Lift the robot so that the given heights [m] are centred on the camera's target."""
        z = np.asarray(heights, dtype=float)
        self._meshcat[ROOT].set_transform(translation(0.0, 0.0, -0.5 * (z.min() + z.max())))

    def _show_still(self, q: np.ndarray, *, centre: bool = True) -> None:
        poses, ee = self._placements(q)
        if centre:
            self._centre([T[2, 3] for T in poses])
        for (node, _), T in zip(self._nodes, poses):
            self._meshcat[node].set_transform(T)
        self._meshcat[END_EFFECTOR_NODE].set_transform(ee)

    def _stop_animation(self) -> None:
        if self._animated:
            self._meshcat.set_animation(Animation(), play=False)
            self._animated = False
        self._meshcat[PATH_NODE].delete()
        self._meshcat[ERROR_NODE].delete()

    def display(self, theta: ArrayLike, *, chi: ArrayLike | None = None) -> Assembly:
        """Show the closed configuration at joint angles θ (stops any animation).

        Args:
            theta: actuated angles [rad], (4,).
            chi: the pose (x, y, z, φ) if known (skips forward kinematics), (4,).

        Returns:
            The :class:`~par4_pino.complete.Assembly` shown.

        Raises:
            ViewerError: if the loops cannot be closed at θ, or the server does not answer.
        """
        self._check_open()
        asm = self._assemble(theta, chi)
        self._stop_animation()
        self._show_still(asm.q)
        return asm

    def animate(
        self,
        times: ArrayLike,
        theta: ArrayLike,
        *,
        chi: ArrayLike | None = None,
        path: ArrayLike | None = None,
        error: ArrayLike | None = None,
        fps: float = DEFAULT_FPS,
        speed: float = 1.0,
        loop: bool = True,
    ) -> AnimationInfo:
        """Send a motion to the browser as a meshcat animation (played there, in a loop).

        Samples are thinned to about ``fps`` key frames per second of playing time; the
        browser interpolates between them. Every key frame is a closed configuration.

        Args:
            times: sample times (N,) [s], strictly increasing.
            theta: joint angles (N, 4) [rad].
            chi: poses (N, 4) consistent with θ, if known (skips forward kinematics).
            path: points (M, 3) [m] to draw as the end-effector path; None draws the path
                of the end-effector frame along the motion itself.
            error: tracking error e = θ − θ_d (N, 4) [rad], shown as one bar per joint of
                height |e_i(t)| / max |e|; None shows no bars.
            fps: key frames per second of playing time.
            speed: playing speed (0.25: four times slower than real time).
            loop: repeat forever (else play once).

        Returns:
            What was sent (:class:`AnimationInfo`).

        Raises:
            ValueError: bad shapes, non-finite values, non-positive ``fps`` or ``speed``.
            ViewerError: a sample whose loops cannot be closed, or no answer from the server.
        """
        self._check_open()
        t = _times(times)
        n = t.size
        joints = self.robot.params.n_limbs
        th = _series(theta, "theta", n, joints)
        chis = None if chi is None else _series(chi, "chi", n, POSE_DOF)
        err = None if error is None else _series(error, "error", n, joints)
        pts = None
        if path is not None:
            pts = real_array("path", path, finite=False)
            if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
                raise InvalidInputError(f"path must have shape (M, 3) with M >= 2, got {pts.shape}")
            if not np.all(np.isfinite(pts)):
                raise InvalidInputError("path must be finite")
        positive_number("fps", fps), positive_number("speed", speed)
        if not isinstance(loop, bool):
            raise InvalidTypeError(f"loop must be True or False, got {loop!r}")

        idx = frame_indices(t, fps / speed)
        anim = Animation(default_framerate=fps)
        e_max = None if err is None else float(np.max(np.abs(err)))
        self._chi = None
        first_q = None
        heights = []
        for i in idx:
            c = None if chis is None else chis[i]
            asm = self._assemble(th[i], c, float(t[i]))
            first_q = asm.q if first_q is None else first_q
            poses, ee = self._placements(asm.q)
            heights += [T[2, 3] for T in poses]
            fv = anim.at_frame(self._meshcat, (t[i] - t[0]) / speed * fps)
            for (node, _), T in zip(self._nodes, poses):
                fv[node].set_transform(T)
            fv[END_EFFECTOR_NODE].set_transform(ee)
            if err is not None:
                h = np.abs(err[i]) / e_max if e_max > 0 else np.zeros_like(err[i])
                for j in range(len(h)):
                    fv[f"{ERROR_NODE}/theta{j + 1}"].set_property(
                        "scale", "vector3", [1.0, 1.0, max(float(h[j]), BAR_FLOOR)]
                    )
        if pts is None:
            pts = self._end_effector_path(t, th, chis)

        self._stop_animation()
        self._show_still(first_q, centre=False)
        self._centre(heights)
        self._meshcat[f"{PATH_NODE}/line"].set_object(polyline(pts, PATH_COLOR))
        self._meshcat[f"{PATH_NODE}/tube"].set_object(
            tube(pts, PATH_RADIUS), mg.MeshLambertMaterial(color=PATH_COLOR)
        )
        if err is not None:
            self._error_panel(e_max)
        self._meshcat.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
        self._animated = True
        duration = float((t[idx[-1]] - t[0]) / speed)
        return AnimationInfo(frames=int(idx.size), duration=duration, indices=idx, max_error=e_max)

    def _end_effector_path(self, t, th, chis) -> np.ndarray:
        idx = frame_indices(t, (PATH_POINTS - 1) / max(t[-1] - t[0], 1e-12))
        self._chi = None
        pts = np.empty((idx.size, 3))
        for k, i in enumerate(idx):
            asm = self._assemble(th[i], None if chis is None else chis[i], float(t[i]))
            _, ee = self._placements(asm.q)
            pts[k] = ee[:3, 3]
        return pts if idx.size > 1 else np.vstack([pts, pts])

    def _error_panel(self, e_max: float) -> None:
        """Four bars (one per joint), their full-height ghosts and labels."""
        vis = self._meshcat
        ox, oy, oz = ERROR_PANEL_ORIGIN
        cx, cy, _ = CAMERA_OFFSET
        yaw = math.atan2(cx, -cy)  # turn the panel's −y normal towards the camera
        vis[ERROR_NODE].set_transform(facing((ox, oy, oz), yaw))
        n = self.robot.params.n_limbs
        for j in range(n):
            x = (j - (n - 1) / 2) * BAR_STEP
            node = f"{ERROR_NODE}/theta{j + 1}"
            vis[node].set_transform(translation(x, 0.0, 0.0))
            vis[f"{node}/bar"].set_object(
                mg.Box([BAR_WIDTH, BAR_WIDTH, BAR_HEIGHT]),
                mg.MeshLambertMaterial(color=JOINT_COLORS[j]),
            )
            vis[f"{node}/bar"].set_transform(translation(0.0, 0.0, BAR_HEIGHT / 2))
            ghost = f"{ERROR_NODE}/full{j + 1}"
            vis[ghost].set_object(
                mg.Box([BAR_WIDTH * 1.3, BAR_WIDTH * 1.3, BAR_HEIGHT]),
                mg.MeshBasicMaterial(
                    color=JOINT_COLORS[j], opacity=0.18, transparent=True, depthWrite=False
                ),
            )
            vis[ghost].set_transform(translation(x, 0.0, BAR_HEIGHT / 2))
            label = f"{ERROR_NODE}/label{j + 1}"
            vis[label].set_object(text_label(f"θ{j + 1}", 0.09, 96))
            vis[label].set_transform(facing((x, -0.02, -0.012), 0.0, upright=True))
        for k, text in enumerate(("tracking error |e|", f"full bar = {_angle_text(e_max)}")):
            node = f"{ERROR_NODE}/title{k}"
            vis[node].set_object(text_label(text, 0.30, 40))
            vis[node].set_transform(
                facing((0.0, -0.02, BAR_HEIGHT + 0.075 - 0.035 * k), 0.0, upright=True)
            )

    # ------------------------------------------------------------------ export
    def static_html(self) -> str:
        """The current scene and animation as one self-contained HTML page (no network)."""
        self._check_open()
        html = self._window.get_scene()
        return html.replace("<title>MeshCat</title>", "<title>par4_pino viewer</title>", 1)

    def export_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path`` atomically (complete or not at all).

        Raises:
            ViewerError: if the file cannot be written (naming the path and the reason).
        """
        check_path_type(path, "export_html")
        target = Path(path)
        try:
            atomic_write_text(target, self.static_html())
        except OutputError as exc:
            raise ViewerError(str(exc)) from None
        return target


def animate_reference(
    robot: Robot | None = None,
    *,
    viewer: RobotViewer | None = None,
    trajectory: Trajectory | None = None,
    **kwargs: Any,
) -> RobotViewer:
    """Animate the reference pick-and-place cycle (``robot.trajectory()``).

    Args:
        robot: the robot (default: the viewer's, or the default robot).
        viewer: the viewer to use; a new :class:`RobotViewer` is started if None (the caller
            owns it: ``with animate_reference(robot) as v: ...``).
        trajectory: the motion (default: ``robot.trajectory()``, the paper's cycle).
        **kwargs: passed to :meth:`RobotViewer.animate` (``fps``, ``speed``, ``loop``).

    Returns:
        The viewer.
    """

    def play(v: RobotViewer) -> None:
        tr = trajectory if trajectory is not None else (robot or v.robot).trajectory()
        v.animate(tr.t, tr.theta, chi=tr.chi, **kwargs)

    return _with_viewer(viewer, robot, play)


def _with_viewer(viewer: RobotViewer | None, robot: Robot | None, play) -> RobotViewer:
    """``play(v)`` on ``viewer``, or on a new viewer closed again if ``play`` fails."""
    own = viewer is None
    v = RobotViewer(robot) if own else viewer
    try:
        play(v)
    except BaseException:
        if own:
            v.close()
        raise
    return v


def animate_result(
    result: SimulationResult,
    *,
    robot: Robot | None = None,
    viewer: RobotViewer | None = None,
    **kwargs: Any,
) -> RobotViewer:
    """Animate a closed-loop run: the measured motion θ, with its tracking error e = θ − θ_d.

    Args:
        result: a :class:`~par4_pino.simulation.SimulationResult`.
        robot: the robot that was simulated (default: the viewer's, or the default robot).
        viewer: the viewer to use; a new one is started if None (the caller owns it).
        **kwargs: passed to :meth:`RobotViewer.animate`.

    Returns:
        The viewer.
    """
    return _with_viewer(
        viewer, robot, lambda v: v.animate(result.t, result.theta, error=result.error, **kwargs)
    )
