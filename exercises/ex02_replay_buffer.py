# GENERATED from solutions/ex02_replay_buffer.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex02_replay_buffer
# ruff: noqa: E501, F401, F841
# fingerprint: f0ea0b31d11dd064
"""Exercise 2: the replay buffer, a preallocated ring of transitions with seeded uniform sampling.

DDPG learns off-policy: every transition (s, a, r, s', terminated) goes into a big buffer, and each update trains on
a random minibatch from it. Random minibatches break the correlation between consecutive steps.

Shapes (B = batch size):
    obs, next_obs   (B, obs_dim)      actions   (B, act_dim)      rewards, terminated   (B,)
all float32 torch tensors.

Storage: five NumPy arrays allocated ONCE, in __init__, with `capacity` rows each. A write index goes round and
round: when the buffer is full, the oldest transition is overwritten. Adding is O(1), and sampling B transitions is
O(B) however many are stored (a Python deque with random.sample is O(n) per draw: see exercise 9).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    """A minibatch of transitions, each field a float32 tensor."""

    obs: torch.Tensor  # (B, obs_dim)
    actions: torch.Tensor  # (B, act_dim)
    rewards: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, obs_dim)
    terminated: torch.Tensor  # (B,)  1.0 where s' is a terminal state, 0.0 otherwise (a time limit is NOT terminal)


class ReplayBuffer:
    """A ring buffer of `capacity` transitions.

    Attributes (set them in __init__; the tests look at them):
        obs, next_obs: float32 arrays (capacity, obs_dim)
        actions: float32 array (capacity, act_dim)
        rewards, terminated: float32 arrays (capacity,)
        index: the row the next transition goes to
        size: how many rows hold a transition (at most capacity)
        rng: np.random.default_rng(seed), the only source of randomness
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None):
        self.capacity, self.obs_dim, self.act_dim = capacity, obs_dim, act_dim
        # Hint: np.zeros((capacity, obs_dim), dtype=np.float32) allocates all the memory now, once.
        raise NotImplementedError("Exercise 2.1: allocate the five arrays with capacity rows, set index = size = 0, make the Generator")

    def __len__(self) -> int:
        """How many transitions are stored."""
        return self.size

    def add(self, obs, action, reward: float, next_obs, terminated: bool) -> None:
        """Store one transition. obs, next_obs: (obs_dim,); action: (act_dim,); reward: a number; terminated: a bool.

        Write row self.index, then move the index on by one, wrapping round to 0 at the end (the ring); the size grows
        until it reaches the capacity.
        """
        # Pitfall: store `terminated`, never `terminated or truncated`: an episode cut by the time limit still
        # bootstraps from s' (see exercises 6 and 9).
        raise NotImplementedError("Exercise 2.2: write the row at self.index, advance the index modulo the capacity, grow the size")

    def sample(self, batch_size: int) -> Batch:
        """batch_size transitions drawn uniformly, with replacement, from the stored ones, as a Batch of tensors.

        Raise a ValueError when fewer than batch_size transitions are stored.
        """
        # Hint: idx = self.rng.integers(0, self.size, size=batch_size) picks the rows (use exactly this call and your
        # batches match the reference's for the same seed); self.obs[idx] gathers them; torch.from_numpy converts.
        raise NotImplementedError("Exercise 2.3: check there are enough transitions, draw the row indices, gather the rows into a Batch")
