"""What the paper's results depend on: five studies, each checkpointed and resumable.

See docs/results-depend-on.md, §How the studies are built
(Module notes: `par4_pino.analysis.studies`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..._registry import Registry
from ...errors import InvalidInputError
from .attribution import AttributionStudy
from .base import CHECKPOINT, Block, Study, StudyCheckpointError, StudyRun, run_study
from .generalisation import GeneralisationStudy
from .inertia import InertiaStudy
from .optimisers import OptimisersStudy
from .robustness import RobustnessStudy

if TYPE_CHECKING:  # pragma: no cover
    from ...robot import Robot

#: The studies by name, in the report's order.
STUDIES: Registry[type[Study]] = Registry("study")
for _study in (
    AttributionStudy,
    InertiaStudy,
    RobustnessStudy,
    GeneralisationStudy,
    OptimisersStudy,
):
    STUDIES.register(_study.name, _study)


def make_study(
    name: str, robot: Robot | None = None, *, quick: bool = False, **options: Any
) -> Study:
    """A study of :data:`STUDIES` by name.

    Raises:
        ValueError: an unknown study, or an option it does not take.
    """
    from ...robot import Robot

    key = STUDIES.key(name)
    robot = robot if robot is not None else Robot.default()
    try:
        return STUDIES[key](robot, quick=quick, **options)
    except TypeError as exc:
        raise InvalidInputError(f"study {key!r}: {exc}") from None


#: Options every study that needs BA widths takes (the others ignore them in run_studies).
_BA_STUDIES = ("robustness", "generalisation", "optimisers")
#: Where :func:`run_studies` keeps the bat-algorithm run the studies share.
SHARED_BA = "ba"


def run_studies(
    names: Sequence[str],
    out: str | Path,
    robot: Robot | None = None,
    *,
    quick: bool = False,
    widths: Any = None,
    on_study: Callable[[str], Any] | None = None,
    **run_options: Any,
) -> list[StudyRun]:
    """Run several studies into ``out/<name>``; those that need BA widths share one
    bat-algorithm run (checkpointed in ``out/ba``) unless ``widths`` are given.

    Args:
        names: studies of :data:`STUDIES`, run in this order.
        out: the parent directory.
        robot: the robot (default: the default robot).
        quick: the studies' reduced configurations.
        widths: BA-TFFPD widths for the robustness and generalisation studies.
        on_study: called with each name before it runs (progress).
        **run_options: for :func:`run_study` (backend, workers, scheduler, restart, on_task).
    """
    from ...robot import Robot

    robot = robot if robot is not None else Robot.default()
    root = Path(out)
    runs = []
    for name in names:
        options: dict[str, Any] = {}
        if name in _BA_STUDIES:
            options["ba_dir"] = root / SHARED_BA
            if widths is not None and name != "optimisers":
                options["widths"] = widths
        if on_study is not None:
            on_study(name)
        study = make_study(name, robot, quick=quick, **options)
        if name in _BA_STUDIES:
            (root / SHARED_BA).mkdir(parents=True, exist_ok=True)
        runs.append(run_study(study, root / name, **run_options))
    return runs


__all__ = [
    "CHECKPOINT",
    "SHARED_BA",
    "STUDIES",
    "AttributionStudy",
    "GeneralisationStudy",
    "InertiaStudy",
    "OptimisersStudy",
    "RobustnessStudy",
    "Block",
    "Study",
    "StudyCheckpointError",
    "StudyRun",
    "make_study",
    "run_studies",
    "run_study",
]
