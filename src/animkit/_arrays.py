"""Read-only validated arrays (the one helper every immutable object stores its data with)
and validated scalars."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .errors import AnimkitError


def frozen(
    a: ArrayLike,
    shape: tuple[int | None, ...] | None = None,
    what: str = "array",
    *,
    dtype: DTypeLike = np.float64,
    error: type[AnimkitError] = AnimkitError,
    copy: bool = True,
    finite: bool = True,
) -> NDArray:
    """``a`` as a read-only array of ``dtype`` (copied unless ``copy=False`` and it already
    is one), checked to have ``shape`` (``None`` entries match any length) and, for floats,
    finite values. Problems raise ``error`` with a message naming ``what``."""
    try:
        arr = np.array(a, dtype=dtype, copy=True) if copy else np.asarray(a, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise error(f"{what}: not a numeric array ({exc})") from None
    if shape is not None and (
        arr.ndim != len(shape)
        or any(s is not None and n != s for n, s in zip(arr.shape, shape, strict=True))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise error(f"{what} must have shape {want}, got {arr.shape}")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise error(f"{what} has a non-finite value at index {tuple(int(i) for i in bad)}")
    arr.setflags(write=False)
    return arr


def finite_number(x: Any, what: str, error: type[AnimkitError] | None = None) -> float:
    """``x`` as a finite float; else ``error`` (default :class:`~animkit.errors.MotionError`)
    with a message naming ``what``."""
    if error is None:
        from .errors import MotionError

        error = MotionError
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {x!r}") from None
    if not math.isfinite(v):
        raise error(f"{what} must be finite, got {x!r}")
    return v
