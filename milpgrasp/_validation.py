"""Input validation shared by every public entry point.

Each checker raises :class:`ValueError` (or :class:`TypeError` for a value of the wrong
kind) with a message that names the parameter in backticks and says what was expected.
"""

from __future__ import annotations

import numbers
import operator
from collections.abc import Collection, Sequence
from typing import TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "as_float_array",
    "check_int",
    "check_real",
    "check_choice",
    "check_bool",
    "as_rng",
    "SeedLike",
]

#: What an ``rng`` / ``seed`` argument accepts: None, a non-negative integer seed, a
#: :class:`numpy.random.SeedSequence` or a :class:`numpy.random.Generator` (used as is).
SeedLike = int | np.integer | np.random.SeedSequence | np.random.Generator | None

_T = TypeVar("_T")


def _shape_text(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + (",)" if len(shape) == 1 else ")")


def as_float_array(
    value: ArrayLike,
    name: str,
    *,
    ndim: int | Sequence[int] | None = None,
    shape: Sequence[int | None] | None = None,
    finite: bool = True,
    copy: bool = False,
) -> NDArray[np.float64]:
    """Return `value` as a float64 array, checked for dimension, shape and finiteness.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        The parameter's name, used in error messages.
    ndim : int or tuple of int, optional
        Allowed numbers of dimensions.
    shape : tuple of (int or None), optional
        Required shape; ``None`` entries match any length.
    finite : bool, default True
        Refuse NaN and infinite entries.
    copy : bool, default False
        Always return a new array.
    """
    if np.ma.isMaskedArray(value) and np.ma.is_masked(value):
        # np.asarray would silently use the values under the mask
        n_masked = int(np.ma.count_masked(value))
        raise ValueError(f"`{name}` is a masked array with {n_masked} masked entries, which cannot be honoured: "
                         "fill them (`.filled(value)`) or leave out the rows or columns they are in")
    try:
        complex_values = np.iscomplexobj(value)
    except ValueError as exc:  # (a ragged nested list: numpy's "inhomogeneous shape", which names nothing)
        raise ValueError(f"`{name}` must be an array of real numbers ({exc})") from None
    if complex_values:
        # numpy would drop the imaginary part with only a ComplexWarning
        raise ValueError(f"`{name}` must be an array of real numbers, got complex values")
    try:
        arr = np.array(value, dtype=np.float64, copy=True) if copy else np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"`{name}` must be an array of real numbers ({exc})") from None
    if shape is not None:
        ndim = len(shape)
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            want = " or ".join(f"{d}-D" for d in allowed)
            if shape is not None:
                want += f" of shape {_shape_text(shape)}"
            raise ValueError(f"`{name}` must be a {want} array, got shape {arr.shape}")
    if shape is not None:
        for got, length in zip(arr.shape, shape):
            if length is not None and got != length:
                raise ValueError(f"`{name}` must have shape {_shape_text(shape)}, got {arr.shape}")
    if finite and arr.size and not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must contain only finite values (found NaN or inf)")
    return arr


def check_int(value: object, name: str, *, low: int | None = None, high: int | None = None) -> int:
    """Return `value` as an int, requiring ``low <= value <= high`` where given."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        try:
            if isinstance(value, bool):
                raise TypeError
            # any object may come in: operator.index's TypeError is the test
            as_int = operator.index(value)  # type: ignore[arg-type]
        except TypeError:
            raise TypeError(f"`{name}` must be an integer, got {type(value).__name__} {value!r}") from None
        value = as_int
    value = int(value)
    if low is not None and value < low:
        raise ValueError(f"`{name}` must be >= {low}, got {value}")
    if high is not None and value > high:
        raise ValueError(f"`{name}` must be <= {high}, got {value}")
    return value


def check_real(
    value: object,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return `value` as a finite float within the given (closed or open) bounds."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"`{name}` must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"`{name}` must be finite, got {value}")
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError(f"`{name}` must be {'>' if low_open else '>='} {low}, got {value}")
    if high is not None and (value >= high if high_open else value > high):
        raise ValueError(f"`{name}` must be {'<' if high_open else '<='} {high}, got {value}")
    return value


def check_choice(value: object, name: str, choices: Collection[_T]) -> _T:
    """Return `value` if it is one of `choices` (compared case-insensitively for strings)."""
    if isinstance(value, str):
        lowered = value.lower()
        for choice in choices:
            if isinstance(choice, str) and choice.lower() == lowered:
                return choice
    elif value in choices:
        return cast(_T, value)  # equal to one of `choices`
    valid = ", ".join(repr(c) for c in choices)
    raise ValueError(f"`{name}` must be one of {valid}; got {value!r}")


def check_bool(value: object, name: str) -> bool:
    """Return `value` if it is a bool (numpy bools included)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def as_rng(rng: SeedLike, name: str = "rng") -> np.random.Generator:
    """Return a :class:`numpy.random.Generator` from a seed, a Generator or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (numbers.Integral, np.integer)) and not isinstance(rng, bool)):
        if rng is not None and rng < 0:
            raise ValueError(f"`{name}` must be a non-negative seed, got {rng}")
        return np.random.default_rng(rng)
    if isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    raise TypeError(f"`{name}` must be None, an integer seed or a numpy Generator, got {type(rng).__name__}")
