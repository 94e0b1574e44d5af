# GENERATED from solutions/ex05_noise.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex05_noise
# ruff: noqa: E501, F401, F841
# fingerprint: 4233ec65e52ef45f
"""Exercise 5: exploration noise for a deterministic policy.

The actor always gives the same action for the same state, so during training we add noise to explore:

    Gaussian:              n_t ~ N(0, sigma^2), independent at every step
    Ornstein-Uhlenbeck:    x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * N(0, 1)
                           correlated over about 1 / (theta * dt) steps (about 7 with theta = 0.15, dt = 1)

Both give np.ndarray of shape (act_dim,) from noise() (and from calling the object), and have reset().
Units: sigma is in NORMALISED action units, a fraction of the half range (high - low) / 2; explore() turns it into
the env's units. On Pendulum (torque in [-2, 2]) sigma = 0.1 is a standard deviation of 0.2 N*m.
"""

from __future__ import annotations

import numpy as np


class GaussianNoise:
    """Independent N(0, sigma^2) noise at every step."""

    def __init__(self, act_dim: int, sigma: float, seed: int | None = None):
        self.act_dim, self.sigma = act_dim, sigma
        self.rng = np.random.default_rng(seed)

    def noise(self) -> np.ndarray:
        """One draw, shape (act_dim,)."""
        # Hint: self.rng.standard_normal(self.act_dim) draws N(0, 1) numbers (then yours match the reference draws).
        raise NotImplementedError("Exercise 5.1: scale standard normal draws by sigma")

    __call__ = noise

    def reset(self) -> None:
        """Gaussian noise has no memory: nothing to do (present so both noises are used the same way)."""


class OrnsteinUhlenbeckNoise:
    """Temporally correlated noise (the DDPG paper's choice): a random walk pulled back towards mu.

    Its state self.x, shape (act_dim,), starts at mu and must go back to mu at the start of every episode (reset()).
    """

    def __init__(self, act_dim: int, theta: float = 0.15, sigma: float = 0.2, dt: float = 1.0, mu: float = 0.0,
                 seed: int | None = None):
        self.act_dim, self.theta, self.sigma, self.dt, self.mu = act_dim, theta, sigma, dt, mu
        self.rng = np.random.default_rng(seed)
        self.x = np.full(act_dim, mu, dtype=np.float64)

    def noise(self) -> np.ndarray:
        """Advance the process by one step and return (a copy of) its new value, shape (act_dim,)."""
        # Pitfall: the random increment must be GAUSSIAN, N(0, 1), with mean 0. A uniform draw on [0, 1)
        # (np.random.random) has mean 0.5 and pushes the noise steadily to one side.
        raise NotImplementedError("Exercise 5.2: x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * standard_normal(act_dim); return a copy")

    __call__ = noise

    def reset(self) -> None:
        """Put the process back at mu (call it at the start of every episode)."""
        # Pitfall: without a reset the last episode's drift carries into the next one.
        raise NotImplementedError("Exercise 5.3: set self.x back to mu")


def explore(action: np.ndarray, noise, action_low: np.ndarray, action_high: np.ndarray) -> np.ndarray:
    """The exploratory action clip(action + scale * noise(), low, high), float32 of shape (act_dim,).

    action: the actor's action (act_dim,); noise: a noise object (noise() -> (act_dim,), normalised units);
    scale = (high - low) / 2 turns normalised units into the env's units.
    """
    # Pitfall: clip AFTER adding the noise, or the env gets torques outside its bounds.
    raise NotImplementedError("Exercise 5.4: scale the noise to the action range, add it, clip to the bounds, return float32")
