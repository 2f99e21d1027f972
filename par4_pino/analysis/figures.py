"""Shared plotting helpers: one matplotlib style, Agg rendering, atomic PNG files.

Every figure is drawn on a :class:`matplotlib.figure.Figure` with its own Agg canvas (pyplot
is never imported) and written with :func:`par4_pino._io.atomic_write_bytes`, so a reader
sees the old file or the new one and a failed drawing leaves nothing behind. A new figure
function uses :func:`png_figure`: docs/contributing.md (Module notes:
``par4_pino.analysis.figures``).
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._io import atomic_write_bytes
from ..errors import InvalidInputError

__all__ = [
    "DEFAULT_DPI",
    "JOINT_COLORS",
    "PNG_SIGNATURE",
    "RC_PARAMS",
    "annotate_max",
    "joint_color",
    "merged_legend",
    "new_figure",
    "png_figure",
    "save_png",
    "style",
]

#: Resolution of the written PNG files [dots per inch].
DEFAULT_DPI = 130
#: The first 8 bytes of every PNG file.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: One colour per joint / limb 1..4 (matplotlib's tab10), the same in every figure.
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
#: The package's matplotlib style (applied by :func:`style`).
RC_PARAMS: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.4,
    "axes.prop_cycle": matplotlib.cycler(color=list(JOINT_COLORS) + ["#9467bd", "#8c564b"]),
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "axes.formatter.useoffset": False,
}


def joint_color(joint: int) -> str:
    """The colour of joint / limb ``joint`` (1-based)."""
    if not 1 <= joint <= len(JOINT_COLORS):
        raise InvalidInputError(f"joint must be in 1..{len(JOINT_COLORS)}, got {joint}")
    return JOINT_COLORS[joint - 1]


@contextmanager
def style(**overrides: Any) -> Iterator[None]:
    """Apply :data:`RC_PARAMS` (updated by ``overrides``) while drawing; restores on exit.

    rcParams are read when artists are created, so everything from :func:`new_figure` to
    :func:`save_png` belongs inside the block (:func:`png_figure` does this).
    """
    with matplotlib.rc_context({**RC_PARAMS, **overrides}):
        yield


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    size: tuple[float, float] = (7.0, 4.5),
    subplot_kw: dict[str, Any] | None = None,
    **subplots_kw: Any,
) -> tuple[Figure, Any]:
    """A Figure on its own Agg canvas (no pyplot) with constrained layout, and its axes.

    Args:
        nrows: rows of the axes grid.
        ncols: columns of the axes grid.
        size: figure size (width, height) [inch].
        subplot_kw: passed to each axes (e.g. ``{"projection": "3d"}``).
        **subplots_kw: passed to :meth:`Figure.subplots` (``sharex``, ``squeeze``, ...).

    Returns:
        (figure, axes) with axes as :meth:`Figure.subplots` returns them.
    """
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, subplot_kw=subplot_kw, **subplots_kw)
    return fig, axes


def save_png(fig: Figure, path: str | os.PathLike, *, dpi: float = DEFAULT_DPI) -> Path:
    """Render ``fig`` to PNG in memory, then write it to ``path`` atomically.

    Raises:
        OutputError: see :func:`par4_pino._io.atomic_open`.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return atomic_write_bytes(path, buf.getvalue())


@contextmanager
def png_figure(
    path: str | os.PathLike,
    nrows: int = 1,
    ncols: int = 1,
    *,
    dpi: float = DEFAULT_DPI,
    **kwargs: Any,
) -> Iterator[tuple[Figure, Any]]:
    """Draw a figure in the package's style and write it to ``path`` (PNG) on a clean exit.

    Yields (figure, axes) from :func:`new_figure` (``kwargs`` go there); if the block raises,
    nothing is written.

    Raises:
        OutputError: see :func:`par4_pino._io.atomic_open`.
    """
    with style():
        fig, axes = new_figure(nrows, ncols, **kwargs)
        yield fig, axes
        save_png(fig, path, dpi=dpi)


def merged_legend(ax: Any, *others: Any, **kwargs: Any) -> Any:
    """One legend on ``ax`` for the lines of ``ax`` and of ``others`` (e.g. its twinx)."""
    lines = [
        ln for a in (ax, *others) for ln in a.get_lines() if not ln.get_label().startswith("_")
    ]
    return ax.legend(lines, [ln.get_label() for ln in lines], **kwargs)


def annotate_max(
    ax: Any,
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    *,
    text: str | None = None,
    color: str = "black",
    x_unit: str = "s",
    y_unit: str = "",
) -> int:
    """Mark the largest value of ``y`` on ``ax`` and label it just above; returns its index.

    Leave head-room above the maximum (e.g. ``ax.set_ylim(0, 1.5 * max)``) for the label.

    Args:
        x: abscissae of the curve, (N,).
        y: ordinates of the curve, (N,).
        text: the label (default ``"max {y:.3g} {y_unit} at {x:.4g} {x_unit}"``).
        color: marker colour.
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xa.shape != ya.shape or xa.ndim != 1 or xa.size == 0:
        raise InvalidInputError(
            f"x and y must be equal non-empty 1-D arrays, got {xa.shape}, {ya.shape}"
        )
    k = int(np.nanargmax(ya))
    if text is None:
        text = f"max {ya[k]:.3g} {y_unit} at {xa[k]:.4g} {x_unit}".replace("  ", " ")
    ax.plot([xa[k]], [ya[k]], "o", color=color, markersize=5, zorder=5, label="_max")
    frac = (xa[k] - xa.min()) / (np.ptp(xa) or 1.0)
    ha = "left" if frac < 0.3 else ("right" if frac > 0.7 else "center")
    ax.annotate(
        text,
        xy=(xa[k], ya[k]),
        xytext=(0, 10),
        textcoords="offset points",
        ha=ha,
        va="bottom",
        fontsize=8,
        arrowprops={"arrowstyle": "-", "color": "0.5", "lw": 0.8},
        bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.7", "alpha": 0.9},
    )
    return k
