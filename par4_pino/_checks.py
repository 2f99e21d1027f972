"""The finiteness gate: every public output passes here, so no result is silently NaN or inf;
and the checks of an argument: a positive number (:func:`positive_number`), an array of real
numbers (:func:`real_array`).

Finite inputs can still give non-finite results: float64 overflows past 1.8e308 (a huge
velocity squared, a huge mass times an acceleration), and 0/0 gives NaN. The public entry
points (the :class:`~par4_pino.Robot`'s methods, the compiled models, the complete model's
inverse dynamics, the trajectory and the feedforward, the CLI's data outputs) call
:func:`check_finite` on what they return; it raises :class:`~par4_pino.errors.NonFiniteError`
naming the quantity, the first bad entry and the inputs of that sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import InvalidInputError, NonFiniteError

__all__ = ["check_finite", "positive_number", "real_array", "whole_number"]


def check_finite(
    quantity: str, value: Any, *, inputs: Mapping[str, Any] | None = None, hint: str = ""
) -> Any:
    """Return ``value`` unchanged if every entry is finite; else raise NonFiniteError.

    Args:
        quantity: what ``value`` is, for the message (``"forward_dynamics"``).
        value: an array (one sample or a batch, time first) or a tuple of arrays.
        inputs: name -> the input arrays that produced it; the error shows those of the
            offending sample (the row of a batch input whose length matches the batch).
        hint: the reason to give instead of the default (float64 overflow).

    Raises:
        NonFiniteError: naming the quantity, the index and value of the first non-finite
            entry, and the inputs of that sample.
    """
    if isinstance(value, tuple):
        for k, part in enumerate(value):
            check_finite(f"{quantity}[{k}]", part, inputs=inputs, hint=hint)
        return value
    a = np.asarray(value)
    if a.dtype.kind not in "fc" or np.isfinite(a).all():
        return value
    index = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
    shown = {}
    for name, x in (inputs or {}).items():
        arr = np.asarray(x, dtype=float)
        if a.ndim >= 2 and arr.ndim >= 2 and arr.shape[0] == a.shape[0]:
            arr = arr[index[0]]  # the offending sample of a batch
        shown[name] = tuple(arr.ravel().tolist()) if arr.ndim else float(arr)
    raise NonFiniteError(quantity, index, a[index], shown, hint)


def positive_number(
    name: str, value: Any, unit: str = "", *, error: type[Exception] = InvalidInputError
) -> float:
    """``value`` as a float if it is a finite number > 0; else ``error`` naming ``name``.

    Args:
        name: the argument, for the message (``"cycle_time"``).
        value: anything ``float()`` accepts (a bool is refused).
        unit: how the message says the unit (``"seconds"``: "a positive number of seconds").
        error: the exception class, called with the message (a subclass of ValueError).
    """
    try:
        x = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and x > 0):
        of = f" of {unit}" if unit else ""
        raise error(f"{name} must be a positive number{of}, got {value!r}")
    return x


def whole_number(
    name: str, value: Any, minimum: int = 0, *, error: type[Exception] = InvalidInputError
) -> int:
    """``value`` as an int if it is an integer (Python's or numpy's, not a bool) ≥ ``minimum``;
    else ``error`` naming ``name`` (called with the message, like :func:`positive_number`'s)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def real_array(
    name: str,
    value: Any,
    trailing: tuple[int, ...] | None = None,
    *,
    finite: bool = True,
    error: type[Exception] = InvalidInputError,
) -> np.ndarray:
    """``value`` as a float64 array, checked; else ``error`` naming ``name``.

    Args:
        name: the argument, for the message (``"chi"``).
        value: real numbers (bool and integer arrays are numbers; strings and complex are
            not).
        trailing: the shape of one sample, ``(4,)``: the array must be that or
            ``(N, *trailing)`` with N ≥ 1; None: any shape.
        finite: refuse NaN and inf entries.
        error: the exception class, called with the message (a subclass of ValueError).
    """
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists and the like
        raise error(f"{name} must be an array of numbers: {exc}") from None
    if a.dtype.kind not in "biuf":
        raise error(f"{name} must be real numbers, got {value!r:.80}")
    a = a.astype(np.float64, copy=False)
    if trailing is not None and a.shape != trailing and a.shape[1:] != trailing:
        want = ", ".join(map(str, trailing))
        raise error(f"{name} must have shape ({want},) or (N, {want}), got {a.shape}")
    if trailing is not None and a.shape != trailing and a.shape[0] == 0:
        raise error(
            f"{name} is an empty batch, shape {a.shape}: give one sample {trailing} or a batch "
            f"(N, {', '.join(map(str, trailing))}) with N >= 1"
        )
    if finite and not np.isfinite(a).all():
        if a.ndim == 0:
            raise error(f"{name} must be finite, got {float(a)}")
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise error(f"{name} must be finite, got {float(a[index])} at index {index}")
    return a
