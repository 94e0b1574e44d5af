# GENERATED from solutions/ex09_debugging.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex09_debugging
# ruff: noqa: E501, F401, F841
# fingerprint: adbe9a1146fce65e
"""Exercise 9: debugging DDPG. Find the six classic bugs in a listing that runs without errors, and fix them.

The listing below looks like many DDPG tutorials: it runs, prints losses, and never learns to swing the pendulum up.
Six bugs hide in it; none raises an exception. Read it piece by piece, and for every piece write a fixed version in
the second part of this file. Leave the listing as it is (the notebook runs it to show each bug's symptom).

Shapes to aim for: obs (B, obs_dim), actions (B, act_dim), rewards, terminated and Q-values (B,).
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from ddpg_ref.buffer import Batch  # the NamedTuple (obs, actions, rewards, next_obs, terminated) of float32 tensors

# =====================================================================================================================
# THE BUGGY LISTING: do not edit; every piece of it has a fixed version to write below.
# =====================================================================================================================


class BuggyReplayBuffer:
    """Stores transitions as tuples in a deque and samples them with random.sample."""

    def __init__(self, capacity: int, seed: int | None = None):
        self.memory: deque = deque(maxlen=capacity)
        self.rng = random.Random(seed)

    def __len__(self) -> int:
        return len(self.memory)

    def add(self, obs, action, reward, next_obs, done) -> None:
        self.memory.append((obs, action, reward, next_obs, done))

    def sample(self, batch_size: int) -> Batch:
        rows = self.rng.sample(self.memory, batch_size)
        columns = (torch.as_tensor(np.array(column), dtype=torch.float32) for column in zip(*rows))
        return Batch(*columns)


def buggy_mlp(sizes: Sequence[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class BuggyActor(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, action_low, action_high, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.action_low, self.action_high = action_low, action_high
        self.net = buggy_mlp([obs_dim, *hidden, act_dim])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class BuggyCritic(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.net = buggy_mlp([obs_dim + act_dim, *hidden, 1])

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, action], dim=-1))


class BuggyOUNoise:
    def __init__(self, act_dim: int, theta: float = 0.15, sigma: float = 0.2, dt: float = 1.0, mu: float = 0.0,
                 seed: int | None = None):
        self.act_dim, self.theta, self.sigma, self.dt, self.mu = act_dim, theta, sigma, dt, mu
        self.rng = np.random.default_rng(seed)
        self.x = np.full(act_dim, mu, dtype=np.float64)

    def noise(self) -> np.ndarray:
        dx = self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * self.rng.random(self.act_dim)
        self.x = self.x + dx
        return self.x.copy()

    def reset(self) -> None:
        self.x = np.full(self.act_dim, self.mu, dtype=np.float64)


def buggy_done_flag(terminated: bool, truncated: bool) -> bool:
    """The flag the listing stores in the buffer for each transition."""
    return terminated or truncated


def buggy_td_target(critic_target: nn.Module, actor_target: nn.Module, batch: Batch, gamma: float) -> torch.Tensor:
    next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))
    return batch.rewards + gamma * (1.0 - batch.terminated) * next_q


def buggy_critic_update(critic: nn.Module, critic_target: nn.Module, actor_target: nn.Module,
                        optimizer: torch.optim.Optimizer, batch: Batch, gamma: float) -> float:
    y = buggy_td_target(critic_target, actor_target, batch, gamma)
    q = critic(batch.obs, batch.actions)
    loss = ((q - y) ** 2).mean()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()


# =====================================================================================================================
# YOUR FIXES: one for each piece of the listing. Write them from scratch, or reuse your code from exercises 2 to 6.
# =====================================================================================================================


class FixedReplayBuffer:
    """The listing's buffer, fixed: same API as ex02's ReplayBuffer(capacity, obs_dim, act_dim, seed).

    add(obs, action, reward, next_obs, terminated) and sample(batch_size) -> Batch; len() gives the size.
    Your ex02 ReplayBuffer is a fine answer: you may copy it here.
    """

    # Hint: what does random.sample cost on a deque of a million transitions? What does indexing a NumPy array cost?
    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None):
        raise NotImplementedError("Exercise 9.1: preallocate arrays of capacity rows; index = size = 0; rng = np.random.default_rng(seed)")

    def __len__(self) -> int:
        raise NotImplementedError("Exercise 9.2: how many transitions are stored")

    def add(self, obs, action, reward, next_obs, terminated) -> None:
        raise NotImplementedError("Exercise 9.3: write the row at the ring index, then advance it (wrapping round) and grow the size")

    def sample(self, batch_size: int) -> Batch:
        # Hint: self.rng.integers(0, len(self), size=batch_size) picks the rows, as in ex02.
        raise NotImplementedError("Exercise 9.4: draw the row indices and gather each array's rows into a Batch of tensors")


class FixedActor(nn.Module):
    """The listing's actor, fixed: FixedActor(obs_dim, act_dim, action_low, action_high, hidden) -> (B, act_dim).

    Keep the layer layout of buggy_mlp (the tests copy weights in), and register any constants as buffers.
    """

    # Hint: which actions can BuggyActor produce on Pendulum, whose torque goes from -2 to 2?
    def __init__(self, obs_dim: int, act_dim: int, action_low, action_high, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32)).reshape(act_dim)
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32)).reshape(act_dim)
        raise NotImplementedError("Exercise 9.5: the same network as BuggyActor, plus the action scale and bias as registered buffers")

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError("Exercise 9.6: scale and shift the tanh output into [action_low, action_high]")


class FixedOUNoise:
    """The listing's OU noise, fixed: same constructor, noise() -> (act_dim,), reset()."""

    def __init__(self, act_dim: int, theta: float = 0.15, sigma: float = 0.2, dt: float = 1.0, mu: float = 0.0,
                 seed: int | None = None):
        self.act_dim, self.theta, self.sigma, self.dt, self.mu = act_dim, theta, sigma, dt, mu
        self.rng = np.random.default_rng(seed)
        self.x = np.full(act_dim, mu, dtype=np.float64)

    def noise(self) -> np.ndarray:
        # Hint: what is the mean of the listing's random increment? What should it be?
        raise NotImplementedError("Exercise 9.7: the same update with a Gaussian increment, self.rng.standard_normal(self.act_dim)")

    def reset(self) -> None:
        self.x = np.full(self.act_dim, self.mu, dtype=np.float64)


def fixed_done_flag(terminated: bool, truncated: bool) -> bool:
    """The flag to store in the buffer: True when the TD target must NOT bootstrap from s'."""
    # Hint: Pendulum's episodes all end by truncation after 200 steps. Is the state after step 200 worth nothing?
    raise NotImplementedError("Exercise 9.8: only a true terminal state stops the bootstrap")


def fixed_td_target(critic_target: nn.Module, actor_target: nn.Module, batch: Batch, gamma: float) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * Q'(s', mu'(s')), shape (B,), carrying no gradient.

    critic_target may return (B, 1), like BuggyCritic.
    """
    # Hint: print the shapes of batch.rewards, next_q and the result of buggy_td_target. Then ask: after
    # loss.backward() in buggy_critic_update, which networks have a .grad?
    raise NotImplementedError("Exercise 9.9: compute next_q without gradients, squeeze it to (B,), then the usual target")


def fixed_critic_update(critic: nn.Module, critic_target: nn.Module, actor_target: nn.Module,
                        optimizer: torch.optim.Optimizer, batch: Batch, gamma: float) -> float:
    """One critic step on mean((Q(s, a) - y)^2) with y from fixed_td_target; returns the loss as a float.

    critic may return (B, 1), like BuggyCritic. Only the critic's parameters may change.
    """
    raise NotImplementedError("Exercise 9.10: the fixed target, a (B,) Q, the mean squared error, one optimiser step")
