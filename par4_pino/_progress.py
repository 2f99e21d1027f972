"""Progress on stderr: a tqdm bar on a terminal, plain lines everywhere else.

tqdm redraws its bar with carriage returns; in a CI log, a file or a pipe every redraw stays,
so a long run leaves kilobytes of ``\\r``-joined text. :func:`progress_bar` gives the bar only
when the stream is a terminal; otherwise a :class:`LineProgress` writes one complete line
each time the run crosses a tenth of its total (at most eleven lines), e.g.::

    bat: 30/50 it (60%), best=0.0123, evals/s=41.2, 14.8 s

Both offer the part of tqdm's interface the package uses: ``update(n)``,
``set_postfix_str(text, refresh=False)`` and ``close()``. Every progress display of the
package goes through here (the bat algorithm, the baseline optimisers, ``par4 optimize``,
``par4 compare-optimizers``, ``par4 reproduce``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import IO, Any

__all__ = ["LineProgress", "is_terminal", "progress_bar", "quiet", "silenced"]

_QUIET: ContextVar[bool] = ContextVar("par4_quiet", default=False)


def silenced() -> bool:
    """Whether progress is silenced here (``par4 --quiet``, :func:`quiet`)."""
    return _QUIET.get()


@contextmanager
def quiet(enabled: bool = True) -> Iterator[None]:
    """Silence the package's progress displays (the build progress of the compiled model)
    in this context while the block runs (``par4 --quiet``)."""
    token = _QUIET.set(bool(enabled) or _QUIET.get())
    try:
        yield
    finally:
        _QUIET.reset(token)


def is_terminal(stream: IO[str]) -> bool:
    """Whether ``stream`` is an interactive terminal (False if it cannot tell)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class LineProgress:
    """Progress as whole lines: one per tenth of ``total`` crossed, and one at the end.

    Args:
        total: the amount of work, in ``unit``s.
        initial: work already done (a resumed run).
        desc: the label at the start of every line.
        unit: the unit of ``total`` (``"it"``, ``"eval"``).
        stream: where the lines go.
    """

    def __init__(self, total: int, initial: int, desc: str, unit: str, stream: IO[str]):
        self.total, self.n, self.desc, self.unit = int(total), int(initial), desc, unit
        self._stream = stream
        self._postfix = ""
        self._t0 = time.perf_counter()
        self._last_tenth = self._tenth()
        self._closed = False
        self._reported: int | None = None
        if self.n:
            self._line("resumed")
            self._reported = self.n

    def _tenth(self) -> int:
        return 10 * self.n // self.total if self.total > 0 else 10

    def _line(self, note: str = "") -> None:
        pct = f" ({100 * self.n // self.total}%)" if self.total > 0 else ""
        parts = [f"{self.desc}: {self.n}/{self.total} {self.unit}{pct}"]
        if self._postfix:
            parts.append(self._postfix)
        parts.append(f"{time.perf_counter() - self._t0:.1f} s")
        if note:
            parts.append(note)
        self._stream.write(", ".join(parts) + "\n")
        self._stream.flush()

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:  # noqa: ARG002
        """Text shown after the count on the next line (tqdm's signature)."""
        self._postfix = str(text)

    def update(self, n: int = 1) -> None:
        """Add ``n`` units of work; write a line if a new tenth was reached."""
        self.n += int(n)
        tenth = self._tenth()
        if tenth > self._last_tenth or self.n == self.total:
            self._last_tenth = tenth
            self._line()
            self._reported = self.n

    def close(self) -> None:
        """Write the last line if the final state was not written yet."""
        if self._closed:
            return
        self._closed = True
        if self._reported != self.n:
            self._line()


def progress_bar(
    total: int, initial: int = 0, *, desc: str, unit: str = "it", stream: IO[str] | None = None
) -> Any:
    """A tqdm bar on ``stream`` (default stderr) if it is a terminal, else a LineProgress."""
    out = sys.stderr if stream is None else stream
    if not is_terminal(out):
        return LineProgress(total, initial, desc, unit, out)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=out, leave=True)
