r"""What every study shares: the :class:`Study` protocol, the checkpointed runner, the section.

See docs/results-depend-on.md, §How the studies are built
(Module notes: `par4_pino.analysis.studies.base`).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from ..._checks import real_array, whole_number
from ..._io import atomic_write_text, output_dir, output_lock, to_plain
from ..._versions import versions
from ...errors import InvalidInputError, InvalidTypeError, Par4Error

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...robot import Robot

__all__ = [
    "CHECKPOINT",
    "BatWidthsStudy",
    "Block",
    "Study",
    "StudyCheckpointError",
    "StudyRun",
    "plain",
    "run_study",
    "section_markdown",
]

#: The checkpoint file of a study, in its output directory.
CHECKPOINT = "checkpoint.json"
_FORMAT = "par4_pino study checkpoint 1"
#: What makes a closed-loop run fail (in the checkpoint's identity: a checkpoint of runs
#: judged otherwise, before the plants checked their assembly mode and interference, is
#: refused; the interference limits themselves are in the identity too).
RUN_CHECKS = "drift, assembly mode, interference"

#: One block of a study's Markdown section: ``("h3", text)``, ``("p", text)``,
#: ``("table", [header, *rows])`` (lists of cells) or ``("figure", (file name, caption))``.
Block = tuple[str, Any]


class StudyCheckpointError(Par4Error, ValueError):
    """A study's checkpoint cannot be resumed: unreadable, another study's, or another
    configuration's.

    Attributes:
        path: the checkpoint file.
        reason: why (the first differing setting, for another configuration).
    """

    def __init__(self, path: Path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(
            f"study checkpoint {self.path}: {reason} (use another output directory, or restart: "
            "--restart)"
        )


#: Plain strict-JSON data of results (numpy to lists, non-finite floats to None).
plain = to_plain


def _dumps(obj: Any) -> str:
    return json.dumps(plain(obj), indent=1, allow_nan=False, ensure_ascii=False) + "\n"


class Study(ABC):
    """One study: its configuration, its tasks, and how their results become outputs.

    Subclasses give :attr:`name` and :attr:`title` as class keywords
    (``class MyStudy(Study, name="mine", title="...")``) and implement :meth:`config`,
    :meth:`tasks`, :meth:`run_task` and :meth:`finish`. A study is built with the robot and
    ``quick`` (a reduced configuration, ≤ 2 min) and its own keyword options.

    Args:
        robot: the robot.
        quick: the reduced configuration.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    #: Does a task evaluate populations on an optimisation backend?
    uses_backend: ClassVar[bool] = False

    def __init_subclass__(
        cls, *, name: str = "", title: str = "", uses_backend: bool | None = None, **kwargs: Any
    ) -> None:
        super().__init_subclass__(**kwargs)
        if name:
            cls.name, cls.title = name, title
        if uses_backend is not None:
            cls.uses_backend = uses_backend

    def __init__(self, robot: Robot, *, quick: bool = False) -> None:
        from ...robot import Robot

        if not isinstance(robot, Robot):
            raise InvalidTypeError(f"a study's robot must be a Robot, got {type(robot).__name__}")
        if not isinstance(quick, bool):
            raise InvalidTypeError(f"quick must be True or False, got {quick!r}")
        self.robot = robot
        self.quick = quick
        #: The output directory, set by :func:`run_study` (tasks may checkpoint there too).
        self.out: Path | None = None

    @abstractmethod
    def config(self) -> dict[str, Any]:
        """Plain data naming everything that changes the results (hashed for the checkpoint)."""

    @abstractmethod
    def tasks(self) -> list[str]:
        """The task keys, in the order they run."""

    @abstractmethod
    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        """The result (plain data) of task ``key``; ``done`` holds the earlier tasks'."""

    @abstractmethod
    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        """The study's data (for ``<name>.json``) and its section, figures written to ``out``."""

    def identity(self) -> dict[str, Any]:
        """What the checkpoint must match: the study, the robot, :data:`RUN_CHECKS` and
        :meth:`config`."""
        p = self.robot.params
        return plain(
            {
                "study": self.name,
                "robot": p.name,
                "fingerprint": p.fingerprint(),
                "run_checks": RUN_CHECKS,
                "interference_limits": list(p.gap_limits),
                **self.config(),
            }
        )


class BatWidthsStudy(Study):
    """A study of BA-TFFPD: its widths are given, or optimised once by the study (their bat
    run checkpointed in ``ba_dir``, which studies can share).

    Args:
        robot: the robot.
        quick: the reduced configuration (and a short bat run).
        seed: of the study's sample and of the bat algorithm.
        widths: the BA-TFFPD widths (21 numbers); None: optimised by the study.
        ba_dir: where the bat algorithm's checkpoint lives (default: the study's output
            directory); studies given the same directory share one run.
    """

    uses_backend: ClassVar[bool] = True

    def __init__(
        self,
        robot: Robot,
        *,
        quick: bool = False,
        seed: int = 0,
        widths: Any = None,
        ba_dir: str | Path | None = None,
    ) -> None:
        super().__init__(robot, quick=quick)
        self.seed = whole_number("seed", seed, 0)
        self.widths = None if widths is None else _checked_widths(robot, widths)
        self.ba_dir = None if ba_dir is None else Path(ba_dir)


def _checked_widths(robot: Robot, widths: Any) -> list[float]:
    """The BA-TFFPD widths as numbers, refused now (not at the study's second task) if the
    fuzzy tuner would refuse them: the controller is built once to check."""
    from ...control import make_controller

    w = real_array("widths", widths)
    groups = robot.params.platform_groups
    make_controller("tffpd", widths=w, n_joints=robot.params.n_limbs, joint_controller=groups)
    return [float(x) for x in w.ravel()]


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes:
        name: the study.
        out: its output directory.
        paths: the files written (JSON, Markdown, figures).
        tasks: the number of tasks; ``ran``: how many ran now (0: finished before).
        data: the study's data (as in ``<name>.json``).
        section: its Markdown section as blocks.
        wall_time: seconds spent now.
    """

    name: str
    out: Path
    paths: list[Path]
    tasks: int
    ran: int
    data: dict[str, Any] = field(repr=False)
    section: list[Block] = field(repr=False)
    wall_time: float = 0.0

    @property
    def resumed(self) -> bool:
        """True if some tasks were done by an earlier run."""
        return 0 < self.ran < self.tasks or (self.ran == 0 and self.tasks > 0)


def _first_difference(a: Any, b: Any, where: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{where}.{k}" if where else k)
            if d:
                return d
        return None
    return None if a == b else f"{where or 'configuration'}: {a!r} in the checkpoint, {b!r} now"


def _load_checkpoint(path: Path, identity: dict[str, Any], restart: bool) -> dict[str, Any]:
    if restart or not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyCheckpointError(path, f"unreadable ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise StudyCheckpointError(path, "not a par4_pino study checkpoint")
    diff = _first_difference(doc.get("identity"), identity)
    if diff:
        raise StudyCheckpointError(path, f"another configuration ({diff})")
    done = doc.get("done")
    if not isinstance(done, dict):
        raise StudyCheckpointError(path, "no task results")
    return done


def _save_checkpoint(path: Path, identity: dict, done: dict, finished: bool) -> None:
    doc = {
        "format": _FORMAT,
        "identity": identity,
        "hash": hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest(),
        "finished": finished,
        "versions": versions(),
        "done": done,
    }
    atomic_write_text(path, _dumps(doc))


def run_study(
    study: Study,
    out: str | Path,
    *,
    backend: str | Backend = "batched",
    workers: int | None = None,
    scheduler: str | None = None,
    restart: bool = False,
    on_task: Callable[[str, int, int], Any] | None = None,
) -> StudyRun:
    """Run ``study`` into ``out``, resuming its checkpoint (see the module docstring).

    Args:
        study: the study.
        out: its output directory (created if missing).
        backend: a :class:`~par4_pino.optimisation.Backend` (left open) or a backend name for
            :func:`~par4_pino.optimisation.make_backend` (made when a task first needs it,
            closed at the end).
        workers: the backend's workers (``process``, ``dask``).
        scheduler: a Dask scheduler's address (``dask``).
        restart: discard a checkpoint of another (or the same) configuration.
        on_task: called as ``on_task(key, k, n)`` after task k of n has finished and been
            checkpointed (progress; a test raises in it to interrupt the study).

    Raises:
        StudyCheckpointError: a checkpoint of another configuration, without ``restart``.
        OutputLockedError: another run holds the output directory.
    """
    from ...optimisation import Backend, make_backend

    t0 = time.perf_counter()
    out = output_dir(out)
    identity = study.identity()
    path = out / CHECKPOINT
    study.out = out
    with output_lock(out):
        done = _load_checkpoint(path, identity, restart)
        keys = study.tasks()
        todo = [k for k in keys if k not in done]
        made: Backend | None = None
        be = backend if isinstance(backend, Backend) else None
        try:
            for key in todo:
                if be is None and study.uses_backend:
                    be = made = make_backend(str(backend), workers=workers, scheduler=scheduler)
                done[key] = plain(study.run_task(key, done, be))
                _save_checkpoint(path, identity, done, finished=False)
                if on_task is not None:
                    on_task(key, keys.index(key) + 1, len(keys))
        finally:
            if made is not None:
                made.close()
        data, section = study.finish(done, out)
        data = plain(
            {
                "study": study.name,
                "title": study.title,
                "identity": identity,
                **data,
                "versions": versions(),
            }
        )
        paths = [
            atomic_write_text(out / f"{study.name}.json", _dumps(data)),
            atomic_write_text(out / f"{study.name}.md", section_markdown(section, study.title)),
        ]
        paths += [out / b[1][0] for b in section if b[0] == "figure"]
        _save_checkpoint(path, identity, done, finished=True)
    return StudyRun(
        name=study.name,
        out=out,
        paths=paths,
        tasks=len(keys),
        ran=len(todo),
        data=data,
        section=section,
        wall_time=time.perf_counter() - t0,
    )


# ---------------------------------------------------------------------------------- section
def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def table_markdown(rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table of ``rows`` (the first is the header)."""
    head, *body = rows
    lines = ["| " + " | ".join(_cell(c) for c in head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in body]
    return "\n".join(lines) + "\n"


def block_markdown(kind: str, value: Any, prefix: str = "") -> str:
    """One block as Markdown: ``h1``–``h4``, ``p``, ``table`` or ``figure`` (its file linked
    as ``prefix + name``).

    Raises:
        ValueError: another kind of block.
    """
    if kind in ("h1", "h2", "h3", "h4"):
        return f"{'#' * int(kind[1])} {value}\n"
    if kind == "p":
        return f"{value}\n"
    if kind == "table":
        return table_markdown(value)
    if kind == "figure":
        name, caption = value
        return f"![{caption}]({prefix}{Path(name).as_posix()})\n\n*{caption}*\n"
    raise InvalidInputError(f"unknown block kind {kind!r}")


def section_markdown(blocks: Iterable[Block], title: str | None = None, prefix: str = "") -> str:
    """A study's section as Markdown; figures are linked as ``prefix + file name``."""
    out = [f"## {title}\n"] if title else []
    out += [block_markdown(kind, value, prefix) for kind, value in blocks]
    return "\n".join(out)


def fmt(v: Any, spec: str = ".3g") -> str:
    """A number for a table (``—`` for None or NaN)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return format(v, spec)


def joints(values: Iterable[Any], spec: str = ".2f") -> str:
    """Per-joint numbers as ``a / b / c / d``."""
    return " / ".join(fmt(v, spec) for v in values)
