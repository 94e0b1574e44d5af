"""Exploration noise added to the deterministic action during training.

Units: both return noise in the units they are given sigma in. The agent uses them in *normalised* action
units (a fraction of the half range (high - low) / 2) and scales them to the env's units; on Pendulum-v1
(torque in [-2, 2] N*m) sigma = 0.1 means a standard deviation of 0.2 N*m.
"""

from __future__ import annotations

import numpy as np


class GaussianNoise:
    """Independent N(0, sigma^2) noise at every step (what TD3 and most modern DDPG code use)."""

    def __init__(self, act_dim: int, sigma: float, seed: int | None = None):
        if sigma < 0:
            raise ValueError(f"GaussianNoise: sigma must be >= 0, got {sigma}")
        self.act_dim, self.sigma = act_dim, sigma
        self.rng = np.random.default_rng(seed)

    def noise(self) -> np.ndarray:
        """One draw, shape (act_dim,)."""
        return self.sigma * self.rng.standard_normal(self.act_dim)

    __call__ = noise

    def reset(self) -> None:
        """Gaussian noise has no memory; present so both noises are used the same way."""


class OrnsteinUhlenbeckNoise:
    """Temporally correlated noise, the DDPG paper's choice (Lillicrap et al., 2016, section 7).

    x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * N(0, 1)

    Consecutive values are correlated over about 1 / (theta * dt) steps: with theta = 0.15, dt = 1 that is
    about 7 env steps; with dt = 0.01 (OpenAI Baselines' and SB3's default) about 667 steps, longer than a
    whole Pendulum episode. Call reset() at the start of every episode.
    """

    def __init__(
        self,
        act_dim: int,
        theta: float = 0.15,
        sigma: float = 0.2,
        dt: float = 1.0,
        mu: float = 0.0,
        seed: int | None = None,
    ):
        if theta < 0 or sigma < 0 or dt <= 0:
            raise ValueError(f"OrnsteinUhlenbeckNoise: need theta >= 0, sigma >= 0, dt > 0; got {theta}, {sigma}, {dt}")
        self.act_dim, self.theta, self.sigma, self.dt, self.mu = act_dim, theta, sigma, dt, mu
        self.rng = np.random.default_rng(seed)
        self.x = np.full(act_dim, mu, dtype=np.float64)

    def noise(self) -> np.ndarray:
        """Advance the process one step and return its value, shape (act_dim,)."""
        # Pitfall: the increment must be Gaussian (standard_normal), not uniform on [0, 1).
        dx = self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(
            self.act_dim
        )
        self.x = self.x + dx
        return self.x.copy()

    __call__ = noise

    def reset(self) -> None:
        """Start the process again from mu (at every episode start: otherwise the last episode's drift leaks in)."""
        self.x = np.full(self.act_dim, self.mu, dtype=np.float64)
