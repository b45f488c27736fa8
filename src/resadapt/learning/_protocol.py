"""What the single online learners share: flat state, one step function, the protocol's views.

A learner keeps all of its state in a float64 vector ``_f`` and an int64 vector ``_s`` (see
``_layout``) and is advanced by one step function ``_step(u, label, f, s) -> int`` from the
compiled kernels or the numpy reference: > 0 accepted, 0 refused as non-finite, < 0 shapes
that do not fit. Everything else of the online-learner protocol (``learn_one``, ``predict_one``,
``reset``, the views) reads those two vectors.
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np

from resadapt.errors import ShapeError
from resadapt.learning._common import as_vector, coerce_vector, load_kernels, read_only


def constructor_repr(obj, names: tuple[str, ...]) -> str:
    """``ClassName(a=..., b=...)`` with the stored constructor arguments ``names``."""
    args = ", ".join(f"{name}={getattr(obj, name)!r}" for name in names)
    return f"{type(obj).__name__}({args})"


class FlatStateLearner:
    """Base of ``SlidingWindowRidge`` and ``RecursiveLeastSquares`` (not a learner by itself).

    A subclass sets the indices below from ``_layout``, ``_m``, ``_d``, ``_f``, ``_s``,
    ``_min_samples`` and ``backend`` in its constructor, then calls ``_bind``; it provides
    ``_select_step`` and ``reset``.
    """

    # indices into ``_s``: the sample counter, the refusal counter, the offsets of the weight
    # (d x m, row-major) and the bias (d,) in ``_f``
    _N: int
    _REJECTED: int
    _O_W: int
    _O_B: int
    # constructor arguments shown by ``repr``
    _REPR_ARGS: tuple[str, ...]
    # attributes ``_bind`` rebuilds, left out of pickles
    _TRANSIENT: tuple[str, ...] = ("_step", "_w", "_b", "_views")

    def _select_step(self, kernels: ModuleType | None) -> Callable:
        """The step function: from ``kernels``, or the numpy reference when it is None."""
        raise NotImplementedError

    def _bind(self) -> None:
        """Kernel and views of the state (rebuilt after unpickling)."""
        m, d, f, s = self._m, self._d, self._f, self._s
        kernels = load_kernels(self.backend)
        self.resolved_backend = "numpy" if kernels is None else "numba"
        self._step = self._select_step(kernels)
        self._w = f[s[self._O_W]:s[self._O_W] + d * m].reshape(d, m)
        self._b = f[s[self._O_B]:s[self._O_B] + d]
        self._views = (read_only(self._w), read_only(self._b))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in self._TRANSIENT:
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def learn_one(self, u, label) -> bool:
        """Add one sample (u: (m,), label: (d,)) and refit. False if refused as non-finite."""
        try:
            r = self._step(u, label, self._f, self._s)
        except TypeError:  # not 1-D float64 arrays: lists, other dtypes, read-only, 2-D
            r = self._step(coerce_vector(u, "u"), coerce_vector(label, "label"),
                           self._f, self._s)
        if r > 0:
            return True
        if r == 0:
            return False
        raise ShapeError(
            f"learn_one expects u of shape ({self._m},) and label of shape ({self._d},), "
            f"got {np.shape(u)} and {np.shape(label)}"
        )

    def predict_one(self, u) -> np.ndarray:
        """Residual label predicted for input u: ``weight @ u + bias``, shape (d,)."""
        return self._w @ as_vector(u, self._m, "u") + self._b

    @property
    def weight(self) -> np.ndarray:
        """Residual weight (d x m), a copy; zero until ``ready``."""
        return self._w.copy()

    @property
    def bias(self) -> np.ndarray:
        """Residual bias (d,), a copy; zero until ``ready``."""
        return self._b.copy()

    def parameter_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only (weight, bias) views that follow the learner, for copy-free hot paths."""
        return self._views

    @property
    def n_rejected(self) -> int:
        """Samples refused as non-finite since construction or ``reset``."""
        return int(self._s[self._REJECTED])

    @property
    def ready(self) -> bool:
        """True once ``min_samples`` samples were accepted; before that the parameters are zero."""
        return bool(self._s[self._N] >= self._min_samples)

    def reset(self) -> None:
        raise NotImplementedError

    def __repr__(self) -> str:
        return constructor_repr(self, self._REPR_ARGS)
