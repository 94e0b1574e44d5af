"""Argument checks shared by the pendulum envs (the reference's, and the student edition's that runs exercise 1)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def positive(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise ValueError unless it is a finite number > 0."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return x


def torque_array(action: Any) -> np.ndarray:
    """The action as a float (1,) array, not clipped (float32 stays float32); ValueError if it is malformed."""
    a = np.asarray(action)
    if a.size != 1:
        raise ValueError(f"action must have shape (1,) (one torque), got shape {a.shape}")
    if a.dtype not in (np.float32, np.float64):
        if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
            raise ValueError(f"action must be a real number, got dtype {a.dtype}")
        a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action contains NaN/inf: {a.reshape(-1)}")
    return a.reshape(1).copy()
