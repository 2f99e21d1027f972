"""``par4 view``: the complete robot in a Meshcat viewer, or exported as one HTML page."""

from __future__ import annotations

import argparse
import math
import time

from par4_pino.cli._core import Context, UsageError, command, finite_float


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--result",
        metavar="FILE",
        help="a saved simulation result (.npz or .csv, 'par4 simulate --out'): animate the "
        "measured "
        "motion and show its tracking error (default: the reference pick-and-place cycle)",
    )
    p.add_argument(
        "--html",
        metavar="FILE",
        help="write a self-contained animated page to FILE (opens offline) and exit",
    )
    p.add_argument(
        "--seconds",
        type=finite_float,
        metavar="S",
        help="stop the viewer after S seconds (default: run until Ctrl-C)",
    )
    p.add_argument("--no-open", action="store_true", help="do not open a web browser")
    p.add_argument(
        "--fps",
        type=finite_float,
        default=30.0,
        help="animation key frames per second of playing time (default 30)",
    )
    p.add_argument(
        "--speed",
        type=finite_float,
        default=1.0,
        help="playing speed, 0.25 = four times slower than real time (default 1)",
    )


def _check(args: argparse.Namespace) -> None:
    if args.seconds is not None and args.html is not None:
        raise UsageError("--seconds applies to the live viewer, not to --html")
    if args.seconds is not None and not args.seconds > 0:
        raise UsageError(f"argument --seconds: must be positive, got {args.seconds:g}")
    for name in ("fps", "speed"):
        if not getattr(args, name) > 0:
            raise UsageError(f"argument --{name}: must be positive, got {getattr(args, name):g}")


@command("view", _arguments)
def view(args: argparse.Namespace, ctx: Context) -> int:
    """Show the complete robot animated in a Meshcat viewer (or export it as HTML).

    Start a Meshcat viewer of the complete robot (every arm, rod, sub-platform and the shaft),
    print its URL and play the reference pick-and-place cycle, or the motion of a saved
    simulation result with its tracking error, in the browser until Ctrl-C or --seconds; the
    server is then stopped. With --html FILE, write the animated scene as one self- contained
    page instead (it opens offline) and exit.
    """
    _check(args)
    result = None
    if args.result is not None:
        result = load_result(args.result)  # not a result: exit 1, naming what is read
    from par4_pino.viewer import RobotViewer, animate_reference, animate_result

    live = args.html is None
    try:
        with RobotViewer(ctx.robot, open=False) as viewer:
            kwargs = {"fps": args.fps, "speed": args.speed}
            if result is None:
                animate_reference(viewer=viewer, **kwargs)
                what = "the reference pick-and-place cycle"
            else:
                animate_result(result, viewer=viewer, **kwargs)
                what = f"{result.name} from {args.result}"
            if not live:
                path = viewer.export_html(args.html)
                ctx.note(f"wrote {path} (animated {what}; self-contained, opens offline)")
                return 0
            url = viewer.url()
            ctx.stdout.write(f"{url}\n")
            ctx.stdout.flush()
            until = f"for {args.seconds:g} s" if args.seconds else "until Ctrl-C"
            ctx.note(f"viewer at {url} playing {what}; running {until}")
            if not args.no_open:
                import webbrowser

                webbrowser.open(url, new=2)
            _wait(viewer, args.seconds)
    except KeyboardInterrupt:
        pass
    ctx.note("viewer stopped")
    return 0


def _wait(viewer, seconds: float | None) -> None:
    """Sleep until ``seconds`` have passed (forever if None) or the server dies."""
    from par4_pino.viewer import ViewerError

    deadline = math.inf if seconds is None else time.monotonic() + seconds
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.25))
        if not viewer.server_running:
            raise ViewerError("the meshcat server stopped unexpectedly")


# ---------------------------------------------------------------------------------- plot
def _plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "result", metavar="RESULT", help="a saved run of 'par4 simulate --out' (.npz or .csv)"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output directory of the figures (created, or its figures replaced, on success)",
    )


def load_result(path: str):
    """A saved :class:`~par4_pino.simulation.SimulationResult`; a file that is not one is a
    data error (exit 1) naming what is accepted."""
    from par4_pino.simulation import SimulationResult

    return SimulationResult.load(path)


@command("plot", _plot_arguments)
def plot(args: argparse.Namespace, ctx: Context) -> int:
    """Draw the figures of a saved run: joint errors, torques, end-effector path.

    Read RESULT (.npz or .csv of 'par4 simulate --out') and write joint_errors.png (e = theta
    - theta_d per joint), torques.png (tau applied and the feedforward tau_d) and
    end_effector_path.png (the path and phi(t) by forward kinematics of theta and theta_d,
    against the reference) into DIR. The robot is --robot (default: the shipped one).
    """
    from par4_pino.analysis.run_figures import write_run_figures
    from par4_pino.cli._core import output_directory

    result = load_result(args.result)
    robot = ctx.robot
    with output_directory(args.out) as (stage, final):
        files = [final(p) for p in write_run_figures(result, robot, stage)]
    for f in files:
        ctx.stdout.write(f"{f}\n")
    ctx.note(f"wrote {len(files)} figures of {result.name} from {args.result} to {args.out}")
    return 0
