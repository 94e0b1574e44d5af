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
        # BEGIN SOLUTION: scale standard normal draws by sigma
        return self.sigma * self.rng.standard_normal(self.act_dim)
        # END SOLUTION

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
        # BEGIN SOLUTION: x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * standard_normal(act_dim); return a copy
        drift = self.theta * (self.mu - self.x) * self.dt
        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.act_dim)
        dx = drift + diffusion
        self.x = self.x + dx
        return self.x.copy()
        # END SOLUTION

    __call__ = noise

    def reset(self) -> None:
        """Put the process back at mu (call it at the start of every episode)."""
        # Pitfall: without a reset the last episode's drift carries into the next one.
        # BEGIN SOLUTION: set self.x back to mu
        self.x = np.full(self.act_dim, self.mu, dtype=np.float64)
        # END SOLUTION


def explore(action: np.ndarray, noise, action_low: np.ndarray, action_high: np.ndarray) -> np.ndarray:
    """The exploratory action clip(action + scale * noise(), low, high), float32 of shape (act_dim,).

    action: the actor's action (act_dim,); noise: a noise object (noise() -> (act_dim,), normalised units);
    scale = (high - low) / 2 turns normalised units into the env's units.
    """
    # Pitfall: clip AFTER adding the noise, or the env gets torques outside its bounds.
    # BEGIN SOLUTION: scale the noise to the action range, add it, clip to the bounds, return float32
    scale = (np.asarray(action_high) - np.asarray(action_low)) / 2
    noisy = np.asarray(action) + scale * noise()
    return np.clip(noisy, action_low, action_high).astype(np.float32)
    # END SOLUTION
