"""Learner settings shared by every robot's config (``learner.*`` keys)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from resadapt.errors import ConfigError


@dataclass(frozen=True)
class LearnerConfig:
    """How the residual is learned. ``window`` is the paper's k (100 in both applications)."""

    method: Literal["window", "rls"] = field(
        default="window", metadata={"help": "window: sliding-window ridge (paper); rls: RLS"}
    )
    window: int = field(default=100, metadata={"help": "samples in the sliding window (k)"})
    ridge: float = field(default=1e-3, metadata={"help": "ridge strength on the weight"})
    regularize_bias: bool = field(default=False, metadata={"help": "also shrink the bias"})
    min_samples: int = field(
        default=0,
        metadata={"help": "samples before the residual is used; 0 = min(window, 100) "
                          "(window), m + 1 (rls)"},
    )
    forgetting: float = field(default=0.99, metadata={"help": "RLS forgetting factor"})
    backend: Literal["auto", "numba", "numpy"] = field(
        default="auto", metadata={"help": "auto: numba if installed; numpy: pure reference"}
    )
    label_clip: float = field(
        default=0.0,
        metadata={"help": "clip learner labels at this many robust sigmas around the "
                          "prediction (learning.robust.ClippedLabels); 0 = off"},
    )

    @staticmethod
    def validate_label_clip(value: float, key: str) -> None:
        if not (0.0 <= value < math.inf):
            raise ConfigError(f"bad value {value!r} for {key}; expected a number >= 0 (0 = off)")
