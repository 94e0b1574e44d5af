"""Argument checks shared by the pendulum envs (the reference's, and the student edition's that runs exercise 1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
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


def checked_options(render_mode: str | None, render_modes: Sequence[str], integrator: str,
                    integrators: Sequence[str], substeps: int) -> int:
    """Check the envs' render_mode, integrator and substeps (ValueError naming the bad one); returns substeps."""
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode must be None or {', '.join(map(repr, render_modes))}, got {render_mode!r}")
    if integrator not in integrators:
        raise ValueError(f"unknown integrator {integrator!r}; valid integrators are {', '.join(integrators)}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be an int >= 1, got {substeps!r}")
    return int(substeps)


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
