"""Experience replay: a preallocated ring buffer with seeded uniform sampling.

Shapes (B = batch size): obs and next_obs (B, obs_dim), actions (B, act_dim), rewards and terminated (B,).
All float32 tensors. Adding is O(1) and sampling is O(B), whatever the capacity: no deque, no list of tuples.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    """A minibatch of transitions (s, a, r, s', terminated), each a float32 tensor."""

    obs: torch.Tensor  # (B, obs_dim)
    actions: torch.Tensor  # (B, act_dim)
    rewards: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, obs_dim)
    terminated: torch.Tensor  # (B,)  1.0 where s' is terminal (NOT where the episode was cut by a time limit)


class ReplayBuffer:
    """Fixed-capacity storage of transitions; when full, the oldest is overwritten first.

    Args:
        capacity: how many transitions it holds.
        obs_dim: length of an observation vector.
        act_dim: length of an action vector.
        seed: seeds the sampler (a NumPy Generator of its own), so batches are reproducible.
        device: where sampled batches are placed.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None, device: str = "cpu"):
        for name, value in (("capacity", capacity), ("obs_dim", obs_dim), ("act_dim", act_dim)):
            if not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"ReplayBuffer: {name} must be a positive integer, got {value!r}")
        self.capacity, self.obs_dim, self.act_dim = int(capacity), int(obs_dim), int(act_dim)
        self.device = torch.device(device)
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, act_dim), dtype=np.float32)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.index = 0  # where the next transition goes
        self.size = 0  # how many slots are filled
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward: float, next_obs, terminated: bool) -> None:
        """Store one transition. obs/next_obs: (obs_dim,), action: (act_dim,), reward and terminated: scalars."""
        obs = self._check("obs", obs, self.obs_dim)
        next_obs = self._check("next_obs", next_obs, self.obs_dim)
        action = self._check("action", action, self.act_dim)
        i = self.index
        self.obs[i], self.actions[i], self.next_obs[i] = obs, action, next_obs
        self.rewards[i] = float(reward)
        self.terminated[i] = float(bool(terminated))
        self.index = (i + 1) % self.capacity  # ring: wrap around and overwrite the oldest
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """Draw batch_size transitions uniformly at random (with replacement) from what is stored."""
        if self.size == 0:
            raise ValueError("ReplayBuffer.sample: the buffer is empty; add transitions before sampling")
        if batch_size < 1:
            raise ValueError(f"ReplayBuffer.sample: batch_size must be at least 1, got {batch_size}")
        if batch_size > self.size:
            raise ValueError(
                f"ReplayBuffer.sample: asked for {batch_size} transitions but only {self.size} are stored; "
                "wait until the buffer holds at least one batch (see learning_starts)"
            )
        idx = self.rng.integers(0, self.size, size=batch_size)
        return Batch(
            *(self._tensor(a[idx]) for a in (self.obs, self.actions, self.rewards, self.next_obs, self.terminated))
        )

    def _tensor(self, array: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(array).to(self.device)

    @staticmethod
    def _check(name: str, value, dim: int) -> np.ndarray:
        array = np.asarray(value, dtype=np.float32)
        if array.shape != (dim,):
            raise ValueError(f"ReplayBuffer.add: {name} must have shape ({dim},), got {array.shape}")
        return array

    def state_dict(self) -> dict:
        """Everything needed to restore the buffer exactly (used by checkpoints)."""
        n = self.size
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "index": self.index,
            "size": n,
            "rng": self.rng.bit_generator.state,
            "obs": self.obs[:n].copy(),
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "next_obs": self.next_obs[:n].copy(),
            "terminated": self.terminated[:n].copy(),
        }

    def load_state_dict(self, state: dict) -> None:
        dims = (state["capacity"], state["obs_dim"], state["act_dim"])
        if dims != (self.capacity, self.obs_dim, self.act_dim):
            raise ValueError(
                f"ReplayBuffer.load_state_dict: saved (capacity, obs_dim, act_dim) = {dims} does not match "
                f"this buffer's {(self.capacity, self.obs_dim, self.act_dim)}"
            )
        n = state["size"]
        for key in ("obs", "actions", "rewards", "next_obs", "terminated"):
            getattr(self, key)[:n] = state[key]
        self.index, self.size = state["index"], n
        self.rng.bit_generator.state = state["rng"]
