"""par4_pino._progress: lines, not carriage returns, when stderr is not a terminal."""

from __future__ import annotations

import io

from par4_pino._progress import LineProgress, progress_bar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_pipe_gets_one_line_per_tenth():
    out = io.StringIO()
    bar = progress_bar(50, desc="bat", unit="it", stream=out)
    assert isinstance(bar, LineProgress)
    for k in range(50):
        bar.set_postfix_str(f"best={1.0 / (k + 1):.3g}")
        bar.update(1)
    bar.close()
    text = out.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 10  # 5/50, 10/50, ..., 50/50
    assert lines[0].startswith("bat: 5/50 it (10%), best=0.2, ")
    assert lines[-1].startswith("bat: 50/50 it (100%), best=0.02, ")


def test_resumed_and_unfinished_runs_are_reported():
    out = io.StringIO()
    bar = progress_bar(10, 4, desc="random", unit="eval", stream=out)
    bar.update(1)
    bar.close()
    bar.close()  # idempotent
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("random: 4/10 eval (40%)") and lines[0].endswith("resumed")
    assert lines[1].startswith("random: 5/10 eval (50%)")
    assert len(lines) == 2


def test_a_terminal_gets_tqdm():
    term = _Terminal()
    bar = progress_bar(3, desc="bat", stream=term)
    bar.update(3)
    bar.close()
    assert type(bar).__name__ == "tqdm" and "\r" in term.getvalue() and "3/3" in term.getvalue()
