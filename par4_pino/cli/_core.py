"""The CLI's machinery: the command registry, the argument parser, the per-run context.

A command module registers its commands with the :func:`command` decorator at import time
and is listed in :data:`par4_pino.cli.COMMAND_MODULES`. A command reports a user error by
raising :class:`UsageError` (exit 2), a :class:`par4_pino.errors.Par4Error` or an
``OSError`` (exit 1); :func:`par4_pino.cli.main` turns it into one line on stderr. Exit 0
means finite numbers: a missing figure is printed by :func:`fmt_num` / :func:`fmt_vec` as
its ``missing`` text and written as ``null`` (:func:`dump_json`); :class:`FiniteGate` refuses
a ``nan`` or ``inf`` token.

A worked example of a command: docs/contributing.md (Module notes: ``par4_pino.cli._core``).
"""

from __future__ import annotations

import argparse
import errno
import inspect
import io
import json
import math
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, NoReturn

import numpy as np

from par4_pino._checks import check_finite
from par4_pino._io import format_figure, to_plain
from par4_pino.errors import InvalidInputError, Par4Error, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from par4_pino.params import RobotParameters
    from par4_pino.robot import Robot

PROG = "par4"

Handler = Callable[[argparse.Namespace, "Context"], int | None]
Configure = Callable[[argparse.ArgumentParser], None]


class UsageError(Exception):
    """A bad command line that argparse cannot see (e.g. inconsistent values): exit 2."""


class RunConfigError(ParameterError):
    """A run file (``--config``) is invalid: ``field`` names the key (``gains.kp``)."""

    def __init__(self, field: str, reason: str, source: str | None = None):
        super().__init__(field, reason, source)
        where = f" in {source}" if source else ""
        self.args = (f"run file key '{field}'{where}: {reason}",)


class NonFiniteOutputError(Par4Error, ValueError):
    """A command was about to print a non-finite number (``nan``, ``inf``): exit 1.

    Attributes:
        token: the token found; line: the line that held it (cut to 120 characters).
    """

    def __init__(self, token: str, line: str):
        self.token, self.line = token, line[:120]
        super().__init__(
            f"the output would hold the non-finite number {token!r} ({self.line.strip()!r}); "
            "nothing was printed: a figure of this run does not exist or overflowed"
        )


@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one-line help, argument set-up and handler."""

    name: str
    help: str
    arguments: Configure | None
    run: Handler
    description: str | None = None


#: name -> Command, in registration order (the order of ``par4 --help``).
REGISTRY: dict[str, Command] = {}


def command(
    name: str,
    arguments: Configure | None = None,
    *,
    help: str | None = None,
    description: str | None = None,
) -> Callable[[Handler], Handler]:
    """Decorator registering ``run(args, ctx) -> exit status`` as subcommand ``name``.

    The handler's docstring is the command's documentation: its first paragraph is the
    one-line help of ``par4 --help``, the rest (or the whole) the text of ``par4 NAME --help``.

    Args:
        name: the subcommand (``par4 NAME``).
        arguments: called with the subcommand's parser to add its arguments.
        help: one line for ``par4 --help`` (default: from the docstring).
        description: longer text for ``par4 NAME --help`` (default: the docstring).
    """

    def register(run: Handler) -> Handler:
        if name in REGISTRY and REGISTRY[name].run is not run:
            raise InvalidInputError(f"CLI command {name!r} is registered twice")
        doc = inspect.getdoc(run) or ""
        first, _, rest = doc.partition("\n\n")
        summary = " ".join(first.split())
        if summary[1:2].islower():  # "The cycle." -> "the cycle" (argparse's style)
            summary = summary[0].lower() + summary[1:]
        line = help or summary.removesuffix(".")
        if not line:
            raise InvalidInputError(f"CLI command {name!r} needs a docstring or help=")
        text = description or rest.strip() or doc or line
        REGISTRY[name] = Command(name, line, arguments, run, text)
        return run

    return register


# argparse (3.11) takes "-1e-3" for an option; accept every float spelling as a number.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class HelpFormatter(argparse.HelpFormatter):
    """Help that shows every option's default (taken from the library), not just some."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" in text
            or not action.option_strings
            or default is None
            or isinstance(default, bool)
            or default is argparse.SUPPRESS
        ):
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``par4: error: ...``, exit status 2."""

    def __init__(self, *args: Any, **kwargs: Any):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        sub = self.prog[len(PROG) :].strip()
        where = f"{sub}: " if sub else ""
        hint = f"{PROG} {sub} --help" if sub else f"{PROG} --help"
        self.exit(2, f"{PROG}: error: {where}{message} (see '{hint}')\n")


def one_of(what: str, names: Iterable[str]) -> Callable[[str], str]:
    """argparse type: a name of a library registry (case-insensitive), or the library's
    one-line refusal (``unknown plant 'x'; choose one of ...``)."""
    names = tuple(names)

    def parse(text: str) -> str:
        key = text.lower()
        if key not in names:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {text!r}; choose one of {', '.join(names)}"
            )
        return key

    parse.__name__ = what  # argparse names the type in some messages
    return parse


def add_choice(p: argparse.ArgumentParser, flag: str, what: str, names, default: str, help: str):
    """An option taking one name of a registry, listed in its metavar."""
    names = tuple(names)
    p.add_argument(
        flag,
        type=one_of(what, names),
        default=default,
        metavar="{" + ",".join(names) + "}",
        help=help,
    )


@contextmanager
def usage_errors() -> Iterator[None]:
    """Report the library's rejection of a command-line value as a usage error (exit 2);
    an error in a file (a ParameterError naming its source: the robot or run file) stays a
    data error (exit 1)."""
    from par4_pino.errors import ParameterError

    try:
        yield
    except ParameterError as exc:
        if exc.source is not None:
            raise
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def add_json(p: argparse.ArgumentParser) -> None:
    """The ``--json`` switch of every command that prints a report."""
    p.add_argument("--json", action="store_true", help="machine-readable output (JSON)")


def add_backend(p: argparse.ArgumentParser, *, scheduler: bool = True) -> None:
    """``--backend``, ``--workers`` (and ``--scheduler``) of the optimisation backends."""
    from par4_pino.optimisation import BACKEND_NAMES

    add_choice(p, "--backend", "backend", BACKEND_NAMES, "batched", "where the bats are evaluated")
    p.add_argument("--workers", type=int, help="workers of the process or dask backend")
    if scheduler:
        p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler, tcp://HOST:PORT")


def add_objective(p: argparse.ArgumentParser) -> None:
    """``--objective``: the form of eq (48)."""
    from par4_pino.optimisation.objective import FORMS

    add_choice(p, "--objective", "objective", FORMS, FORMS[0], "form of eq (48)")


def add_model(p: argparse.ArgumentParser, help: str, *, identified: bool = False) -> None:
    """``--model``: one of the robot's dynamic models (:data:`par4_pino.robot.MODELS`), or
    with ``identified`` also an ``identification.json`` of ``par4 identify`` (a path ending
    in ``.json``; :func:`resolve_model` loads it)."""
    from par4_pino.robot import MODELS

    if not identified:
        add_choice(p, "--model", "model", MODELS, "simplified", help)
        return
    names = one_of("model", MODELS)

    def parse(text: str) -> str:
        if text.lower().endswith(".json"):
            return text
        try:
            return names(text)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(
                f"{exc}, or an identification.json of 'par4 identify'"
            ) from None

    parse.__name__ = "model"
    p.add_argument(
        "--model",
        type=parse,
        default="simplified",
        metavar="{" + ",".join(MODELS) + "}|FILE.json",
        help=f"{help}; or the identified model of FILE.json (par4 identify)",
    )


def resolve_model(ctx: Context, value: str) -> Any:
    """A ``--model`` value of :func:`add_model`: the name, or the identified model of the file
    (errors name the file)."""
    from par4_pino.robot import MODELS

    if value in MODELS:
        return value
    from par4_pino.identification import load_identified_model

    return load_identified_model(value, ctx.robot)


def check_backend(args: argparse.Namespace) -> None:
    """The backend options, checked by the library before any work (a usage error)."""
    from par4_pino.optimisation.backends import check_backend_options

    with usage_errors():
        check_backend_options(
            args.backend, workers=args.workers, scheduler=getattr(args, "scheduler", None)
        )


def emit(ctx: Context, as_json: bool, data: Any, text: Callable[[], Iterable[str]]) -> int:
    """Print ``data`` as JSON, or the lines of ``text()``; exit status 0."""
    if as_json:
        dump_json(data, ctx.stdout)
    else:
        ctx.stdout.writelines(f"{line}\n" for line in text())
    return 0


def finite_float(text: str) -> float:
    """argparse type: a finite float (rejects nan and inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


class ClosedOutput(io.TextIOBase):
    """Standard output of a process started without one (``par4 ik ... >&-``): a command that
    writes to it fails with one line (an OSError), one that writes only files works."""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        raise OSError(errno.EBADF, "standard output is closed")


def payload_mass(text: str) -> float:
    """argparse type of ``--payload KG``: a finite mass ≥ 0 [kg], else one line (exit 2)."""
    from par4_pino.params import PayloadParameters

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a mass in kg, got {text!r}") from None
    try:
        return PayloadParameters(mass=value).mass
    except ValueError as exc:
        reason = getattr(exc, "reason", str(exc))
        raise argparse.ArgumentTypeError(f"{reason} (a payload mass in kg)") from None


class Context:
    """What a command needs beyond its arguments: the robot (loaded on first use), streams.

    Args:
        robot_file: the ``--robot`` parameter file, or None for the shipped default robot.
        stdout, stderr: the output streams (default: ``sys.stdout`` and ``sys.stderr``).
        payload: the ``--payload`` mass [kg], replacing the robot's ``payload.mass`` (its
            ``payload.inertia_zz`` kept); None keeps the robot's payload.
    """

    def __init__(
        self,
        robot_file: str | Path | None = None,
        stdout: IO[str] | None = None,
        stderr: IO[str] | None = None,
        *,
        payload: float | None = None,
    ):
        self.payload = payload
        self.robot_file = None if robot_file is None else Path(robot_file)
        self.stdout = FiniteGate(stdout if stdout is not None else (sys.stdout or ClosedOutput()))
        self.stderr = stderr if stderr is not None else (sys.stderr or io.StringIO())
        #: ``--quiet``: :meth:`note` and progress are silent.
        self.quiet = False

    @cached_property
    def robot(self) -> Robot:
        """The robot of ``--robot`` (or the default robot); raises ParameterError if bad."""
        from par4_pino.robot import Robot

        robot = Robot.default() if self.robot_file is None else Robot.from_file(self.robot_file)
        if self.payload is None:
            return robot
        return Robot(self._with_payload(robot.params))

    def parameters(self) -> RobotParameters:
        """The parameters of ``--robot`` (or the default robot) with ``--payload`` applied,
        without building a :class:`Robot` (for commands that compile nothing)."""
        from par4_pino.params import load_robot

        return self._with_payload(load_robot(self.robot_file))

    def _with_payload(self, params: RobotParameters) -> RobotParameters:
        if self.payload is None:
            return params
        return params.with_payload(self.payload, params.payload.inertia_zz)

    def note(self, text: str) -> None:
        """One line of commentary on stderr (``par4: ...``), kept out of stdout's data;
        nothing with --quiet. A note holding a non-finite number is written, and the
        command then fails (:meth:`check_notes`) instead of exiting 0."""
        try:
            check_printable(text)
        except NonFiniteOutputError as exc:
            self._bad_note = getattr(self, "_bad_note", None) or exc
        if self.quiet:
            return
        self.stderr.write(f"{PROG}: {text}\n")

    def check_notes(self) -> None:
        """Raise the NonFiniteOutputError of the first note that held a non-finite number."""
        bad = getattr(self, "_bad_note", None)
        if bad is not None:
            raise bad

    def robot_info(self) -> dict[str, Any]:
        """The robot's identity, for results: name, source file, fingerprint."""
        p = self.robot.params
        return {"name": p.name, "source": p.source, "fingerprint": p.fingerprint()}


# ---------------------------------------------------------------------------------- output
@contextmanager
def output_directory(path: str | Path) -> Iterator[tuple[Path, Callable[[Path], Path]]]:
    """The ``--out DIR`` of a command: held by :func:`par4_pino._io.output_lock` (when its
    parent exists) and written through :func:`par4_pino._io.staged_output_dir`, so DIR
    appears, or its files change, only when the command succeeds.

    Yields ``(staging directory, final)``: write into the first; ``final(p)`` is where a path
    ``p`` written there ends up (for what the command reports).
    """
    from par4_pino._io import output_lock, staged_output_dir

    target = Path(path).expanduser()
    lock = output_lock(target) if target.parent.is_dir() else _no_lock()
    with lock, staged_output_dir(target) as tmp:
        yield tmp, lambda p: target / Path(p).relative_to(tmp)


@contextmanager
def _no_lock() -> Iterator[None]:
    yield None


def dump_json(obj: Any, stream: IO[str], *, compact: bool = False) -> None:
    """Write ``obj`` as JSON (strict: no NaN) and a newline."""
    text = json.dumps(
        to_plain(obj), indent=None if compact else 2, allow_nan=False, ensure_ascii=False
    )
    stream.write(text + "\n")


_CSV_ROWS = 4096


def write_csv(
    stream: IO[str],
    header: Sequence[str],
    columns: Iterable[np.ndarray],
    *,
    time_step: float | None = None,
) -> None:
    """Write a CSV: one header row, then one row per sample of the (N,) or (N, k) columns.

    Numbers are written with ``repr`` (shortest round-trip), so reading them back gives the
    same float64 values; ``-0.0`` is written as ``0.0``. With ``time_step``, the first column
    (time) is rounded to the decimals of the sample time (``0.0003``, not
    ``0.00030000000000000003``).

    Raises:
        NonFiniteError: a column holds NaN or inf (nothing is written).
    """
    data = np.column_stack([np.asarray(c, dtype=float) for c in columns]) + 0.0  # no -0.0
    if data.shape[1] != len(header):
        raise InvalidInputError(f"{len(header)} header names for {data.shape[1]} columns")
    if not np.isfinite(data).all():  # the finiteness gate, naming the column
        k, j = np.argwhere(~np.isfinite(data))[0]
        check_finite(f"column {header[j]!r}", data[:, j], inputs={header[0]: data[k : k + 1, 0]})
    stream.write(",".join(header) + "\n")
    fmt_t = repr
    if time_step is not None:
        digits = next((d for d in range(17) if round(time_step, d) == time_step), 16)
        fmt_t = lambda v: repr(round(v, digits) + 0.0)  # noqa: E731
    for lo in range(0, len(data), _CSV_ROWS):  # in blocks: no list of every row in memory
        stream.writelines(
            ",".join([fmt_t(row[0]), *map(repr, row[1:])]) + "\n"
            for row in data[lo : lo + _CSV_ROWS].tolist()
        )


#: A printed number that is not finite: ``nan``, ``inf``, ``-inf``, ``Infinity`` as a token of
#: its own (not part of a word, a path or a file name such as ``nan.csv``).
NON_FINITE_TOKEN = re.compile(r"(?<![\w./\\-])[-+]?(?:nan|inf(?:inity)?)(?![\w/\\-]|\.\w)", re.I)


def fmt_num(value: float | None, spec: str = ".6g", missing: str | None = None) -> str:
    """:func:`par4_pino._io.format_figure`: ``value`` by ``spec``, or ``missing`` for a
    figure that does not exist (never pass ``missing`` to hide a failed computation)."""
    return format_figure(value, spec, missing)


def fmt_vec(values: Iterable[float], spec: str = ".6g", missing: str | None = None) -> str:
    """``(a, b, c)`` with each value formatted by :func:`fmt_num` (``missing``: its text for
    an entry that does not exist)."""
    return "(" + ", ".join(fmt_num(v, spec, missing) for v in values) + ")"


class FiniteGate(io.TextIOBase):
    """The last gate of exit 0: standard output that refuses a non-finite number.

    Text is held until :meth:`flush` (the CLI flushes when the command returns, and a command
    that waits, like ``par4 view``, after what it prints first), then scanned for
    :data:`NON_FINITE_TOKEN`; one found raises :class:`NonFiniteOutputError` and nothing of
    the held text is written. Beyond :data:`HOLD_CHARS` held characters the text is scanned
    and written in pieces (a long CSV on stdout, whose numbers :func:`write_csv` has checked).
    """

    HOLD_CHARS = 1 << 20

    def __init__(self, stream: IO[str]):
        self._stream = stream
        self._held: list[str] = []
        self._size = 0

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        try:
            return bool(self._stream.isatty())
        except (AttributeError, ValueError, OSError):
            return False

    def write(self, text: str) -> int:
        self._held.append(text)
        self._size += len(text)
        if self._size > self.HOLD_CHARS:
            self._release()
        return len(text)

    def _release(self) -> None:
        text = "".join(self._held)
        self._held, self._size = [], 0
        if text:
            check_printable(text)
            self._stream.write(text)

    def flush(self) -> None:
        self._release()
        self._stream.flush()

    def discard(self) -> None:
        """Drop the held text (the command failed: its partial report is not printed)."""
        self._held, self._size = [], 0


def check_printable(text: str) -> str:
    """``text``, or :class:`NonFiniteOutputError` if it holds a non-finite number."""
    found = NON_FINITE_TOKEN.search(text)
    if found is not None:
        start = text.rfind("\n", 0, found.start()) + 1
        end = text.find("\n", found.end())
        raise NonFiniteOutputError(found.group(0), text[start : None if end < 0 else end])
    return text
