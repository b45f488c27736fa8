"""Argument checks and backend selection shared by the learners."""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np

from resadapt.errors import ConfigError, ShapeError, UnknownChoiceError

BACKENDS = ("auto", "numba", "numpy")
F64 = np.dtype(np.float64)


def load_kernels(backend: str) -> ModuleType | None:
    """The compiled kernels module for ``backend``, or None for the numpy reference.

    ``auto`` takes numba when it imports, else numpy. Importing the kernels compiles them (or
    loads them from numba's on-disk cache), which is why this runs at construction, not import.
    """
    if backend not in BACKENDS:
        raise UnknownChoiceError("backend", str(backend), BACKENDS)
    if backend == "numpy":
        return None
    try:
        from resadapt.learning import _kernels
    except ImportError as exc:
        if backend == "numba":
            raise ConfigError(f"backend='numba' needs numba ({exc}); pip install numba") from exc
        return None
    return _kernels


def positive_int(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def positive_float(name: str, value, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name} must be finite and {bound}, got {value!r}")
    return x


def min_samples_or_default(value, default: int, maximum: int | None = None) -> int:
    """``None`` -> default; otherwise an int in [1, maximum]."""
    if value is None:
        return default
    n = positive_int("min_samples", value)
    if maximum is not None and n > maximum:
        raise ConfigError(f"min_samples must be <= window ({maximum}), got {value!r}")
    return n


def coerce_vector(x, name: str) -> np.ndarray:
    """A fresh, writable, contiguous float64 copy of ``x``; ShapeError unless it is 1-D."""
    out = np.array(x, dtype=np.float64)
    if out.ndim != 1:
        raise ShapeError(f"{name} must be a 1-D array, got shape {out.shape}")
    return out


def as_vector(x, size: int, name: str) -> np.ndarray:
    """``x`` as a float64 vector of length ``size``; ShapeError names the bad shape."""
    if x.__class__ is not np.ndarray or x.dtype is not F64:
        x = np.asarray(x, dtype=np.float64)
    if x.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {x.shape}")
    return x


def as_array(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``x`` as a float64 array of exactly ``shape``."""
    if x.__class__ is not np.ndarray or x.dtype is not F64:
        x = np.asarray(x, dtype=np.float64)
    if x.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {x.shape}")
    return x


def read_only(view: np.ndarray) -> np.ndarray:
    out = view.view()
    out.flags.writeable = False
    return out
