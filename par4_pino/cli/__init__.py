"""The ``par4`` command line: ``par4 [--robot FILE] COMMAND ...`` (also ``python -m par4_pino``).

Commands live in the modules of :data:`COMMAND_MODULES`, each registering its commands with
:func:`par4_pino.cli._core.command`. Every user error ends as one line on stderr,
``par4: error: ...``, and exit status 2 (usage) or 1 (anything else); ``--debug`` shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence

from par4_pino._progress import quiet
from par4_pino._version import __version__
from par4_pino.cli._core import (
    PROG,
    REGISTRY,
    Context,
    Parser,
    UsageError,
    command,
    payload_mass,
)
from par4_pino.errors import Par4Error

__all__ = ["COMMAND_MODULES", "Context", "UsageError", "build_parser", "command", "main"]

#: Modules that register commands, in the order of ``par4 --help``. Add yours here.
COMMAND_MODULES: tuple[str, ...] = (
    "par4_pino.cli.kinematics",
    "par4_pino.cli.dynamics",
    "par4_pino.cli.plan",
    "par4_pino.cli.export",
    "par4_pino.cli.evaluate",
    "par4_pino.cli.control",
    "par4_pino.cli.compare",
    "par4_pino.cli.identify",
    "par4_pino.cli.reproduce",
    "par4_pino.cli.study",
    "par4_pino.cli.view",
)

#: Longest error line printed; longer messages (a compiler's stderr) are cut.
MAX_ERROR_CHARS = 600


def _load_commands() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(name)


def _global_options(parser: argparse.ArgumentParser, default: object) -> None:
    parser.add_argument(
        "--robot",
        metavar="FILE",
        default=default,
        help="robot parameter file (TOML; default: the shipped default_robot.toml)",
    )
    parser.add_argument(
        "--payload",
        metavar="KG",
        type=payload_mass,
        default=default,
        help="payload mass [kg] carried by the end-effector, replacing the robot file's "
        "payload.mass (its payload.inertia_zz is kept)",
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        default=default if default is argparse.SUPPRESS else False,
        help="no progress and no commentary on stderr (errors and warnings still show)",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        default=default if default is argparse.SUPPRESS else False,
        help="show a traceback instead of a one-line error",
    )


def _command_of(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names (the first word that is not a global option), if any."""
    _load_commands()
    words = iter(argv)
    for word in words:
        if word.startswith("--") and "=" not in word:
            named = [o for o in _GLOBAL_OPTIONS if o.startswith(word)]  # argparse's prefixes
            if len(named) == 1 and named[0] in ("--robot", "--payload"):  # take a value
                next(words, None)
        elif not word.startswith("-"):
            return word if word in REGISTRY else None
    return None


#: The options before the command (``--help`` and ``--version`` too: prefixes are unique).
_GLOBAL_OPTIONS = ("--robot", "--payload", "--quiet", "--debug", "--version", "--help")


def build_parser(only: str | None = None) -> Parser:
    """The argument parser of every registered command; with ``only`` (a command's name),
    the other commands get their help line but not their arguments (``par4 info`` then
    imports nothing the other commands need)."""
    _load_commands()
    parser = Parser(
        prog=PROG,
        description="Four-limb Schönflies-motion parallel robot: kinematics, dynamics, codegen.",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    _global_options(parser, None)
    # The global options are accepted after the command too (par4 ik --robot F ...);
    # SUPPRESS keeps the subparser from overwriting a value given before the command.
    common = Parser(add_help=False)
    _global_options(common, argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parser.commands = {}  # name -> its parser (its errors point to its own --help)
    for cmd in REGISTRY.values():
        p = sub.add_parser(
            cmd.name,
            help=cmd.help,
            description=cmd.description or cmd.help,
            parents=[common],
        )
        if cmd.arguments is not None and (only is None or only == cmd.name):
            cmd.arguments(p)
        files = [a.dest for a in p._actions if a.dest in OUTPUTS and "DIR" not in str(a.metavar)]
        p.set_defaults(_run=cmd.run, _file_outputs=tuple(files))
        parser.commands[cmd.name] = p
    return parser


def _one_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    text = " | ".join(lines) or type(exc).__name__
    if len(text) > MAX_ERROR_CHARS:
        text = text[: MAX_ERROR_CHARS - 1] + "…"
    return text


def _error(message: str, status: int) -> int:
    try:  # stderr may be closed too (2>&-): the exit status still tells
        sys.stderr.write(f"{PROG}: error: {message}\n")
    except (AttributeError, OSError):
        pass
    return status


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ARG001
    sys.stderr.write(f"{PROG}: warning: {_one_line(Warning(message))}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``par4`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(only=_command_of(argv) or "")
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # said by the command's parser: the hint is its --help
            parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        _outputs_are_not_inputs(args)
    except UsageError as exc:
        return _error(f"{args.command}: {_one_line(exc)}", 2)
    ctx = Context(args.robot, payload=args.payload)
    ctx.quiet = args.quiet
    with warnings.catch_warnings(), _sigterm_as_interrupt():
        if not args.debug:
            warnings.showwarning = _warning_line
        try:
            with quiet(args.quiet):  # --quiet: no build progress either
                status = args._run(args, ctx)
            if not status:
                ctx.check_notes()  # exit 0 only if every number said is finite
            ctx.stdout.flush()
        except UsageError as exc:
            if args.debug:
                raise
            hint = f"see '{PROG} {args.command} --help'"
            return _error(f"{args.command}: {_one_line(exc)} ({hint})", 2)
        except (Par4Error, OSError, ValueError) as exc:
            # the library rejects bad input with Par4Error or ValueError (python-control's
            # convention); --debug shows the traceback of anything else too
            if isinstance(exc, BrokenPipeError):
                return _broken_pipe()
            if args.debug:
                raise
            return _error(_one_line(exc), 1)
        except Terminated:
            return _error("terminated", 143)
        except KeyboardInterrupt:
            return _error("interrupted", 130)
        except MemoryError:
            if args.debug:
                raise
            return _error(
                "out of memory: the run needs more than this machine has (ask for fewer "
                "samples, bats, harmonics or grid points)",
                1,
            )
    return 0 if status is None else int(status)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is, so that its outputs are cleaned up as after
    Ctrl-C (temporaries, locks, workers); the exit status is 143."""


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    def handler(signum, frame):  # noqa: ARG001
        raise Terminated

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (main() called from a thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


#: The arguments that name what a command writes (files, or directories: metavar DIR), as
#: shown in messages.
OUTPUTS = {"out": "--out", "html": "--html", "out_file": "FILE"}


def _outputs_are_not_inputs(args: argparse.Namespace) -> None:
    """UsageError if an output names a file that an input argument names too (it would be
    replaced by the output it is read for)."""
    inputs = {
        k: v
        for k, v in vars(args).items()
        if k not in OUTPUTS and isinstance(v, str) and os.path.isfile(v)
    }
    for key in getattr(args, "_file_outputs", ()):  # a directory output is refused if a file
        shown, out = OUTPUTS[key], getattr(args, key, None)
        if not isinstance(out, str) or not os.path.isfile(out):
            continue
        for name, path in inputs.items():
            if os.path.samefile(out, path):
                raise UsageError(
                    f"{shown} {out!r} is also the input --{name.replace('_', '-')}: writing "
                    "would replace it; write elsewhere"
                )


def _broken_pipe() -> int:
    """stdout's reader went away (``par4 trajectory | head``): stop quietly."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    return 1
