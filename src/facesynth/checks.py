"""Checks of array arguments, with the argument's name in the message (floor 1).

``as_array(points, "points", ("N", 3))`` gives ``points`` as a float64 array, or raises
``InputError("points: expected shape (N, 3), got (5, 2)")``. A shape lists exact sizes (ints)
and named free sizes (``"N"``, ``"V"``, ...); a name used twice in one shape must be the same
size both times. Sizes shared between arguments are checked by passing the first one's size,
e.g. ``as_array(pixels, "pixels", (len(points), 2))``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from facesynth.errors import InputError

__all__ = ["Dim", "as_array", "shape_text"]

Dim = int | str  # an exact size, or the name of a free size
_S = TypeVar("_S", bound=np.generic)


def shape_text(shape: Sequence[Dim]) -> str:
    """A shape as numpy prints one, names for free sizes: ``(N, 3)``, ``(68, 2)``, ``(3,)``."""
    dims = [str(d) for d in shape]
    return f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"


def _fits(shape: tuple[int, ...], expected: Sequence[Dim]) -> bool:
    if len(shape) != len(expected):
        return False
    named: dict[str, int] = {}
    for size, want in zip(shape, expected, strict=True):
        if isinstance(want, str):
            if named.setdefault(want, size) != size:
                return False
        elif size != want:
            return False
    return True


@overload
def as_array(
    value: ArrayLike,
    name: str,
    shape: Sequence[Dim] | None = None,
    *,
    finite: bool = False,
    copy: bool = False,
    contiguous: bool = False,
    error: type[InputError] = InputError,
) -> NDArray[np.float64]: ...


@overload
def as_array(
    value: ArrayLike,
    name: str,
    shape: Sequence[Dim] | None = None,
    *,
    dtype: type[_S],
    finite: bool = False,
    copy: bool = False,
    contiguous: bool = False,
    error: type[InputError] = InputError,
) -> NDArray[_S]: ...


@overload
def as_array(
    value: ArrayLike,
    name: str,
    shape: Sequence[Dim] | None = None,
    *,
    dtype: None,
    finite: bool = False,
    copy: bool = False,
    contiguous: bool = False,
    error: type[InputError] = InputError,
) -> NDArray[Any]: ...


def as_array(
    value: ArrayLike,
    name: str,
    shape: Sequence[Dim] | None = None,
    *,
    dtype: DTypeLike | None = np.float64,
    finite: bool = False,
    copy: bool = False,
    contiguous: bool = False,
    error: type[InputError] = InputError,
) -> NDArray[Any]:
    """``value`` as an array of ``dtype`` (``None``: its own), checked.

    Args:
        value: the argument.
        name: the argument's name, which starts every message.
        shape: the expected shape (see the module's docstring); ``None`` accepts any.
        finite: refuse NaN and infinities (``"NAME: must be finite"``).
        copy: always return a new array (for one the caller goes on to modify).
        contiguous: return a C-contiguous array (as :func:`numpy.ascontiguousarray`, which
            makes a scalar a (1,) array).
        error: the :class:`InputError` subclass raised (e.g. ``CameraError``).

    Raises:
        InputError (or ``error``): ``"NAME: expected shape (N, 3), got (5, 2)"``.
    """
    if contiguous:
        arr = np.ascontiguousarray(value, dtype=dtype)
        if copy and arr is value:
            arr = arr.copy()
    elif copy:
        arr = np.array(value, dtype=dtype)
    else:
        arr = np.asarray(value, dtype=dtype)
    if shape is not None and not _fits(arr.shape, shape):
        raise error(f"{name}: expected shape {shape_text(shape)}, got {shape_text(arr.shape)}")
    if finite and not np.all(np.isfinite(arr)):
        raise error(f"{name}: must be finite")
    return arr
