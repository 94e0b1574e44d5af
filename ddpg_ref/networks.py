"""The actor mu(s) and the critic Q(s, a): small MLPs, kept apart from the algorithm.

Shapes: obs (B, obs_dim), actions (B, act_dim), Q-values (B,).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


def mlp(sizes: Sequence[int], final_init: float | None = 3e-3) -> nn.Sequential:
    """Linear layers with ReLU between them (none after the last).

    The last layer starts at U(-final_init, final_init), as in the DDPG paper, so initial actions and
    Q-values are near zero; the others keep PyTorch's default U(+-1/sqrt(fan_in)), also the paper's choice.
    """
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if final_init is not None:
        nn.init.uniform_(layers[-1].weight, -final_init, final_init)
        nn.init.uniform_(layers[-1].bias, -final_init, final_init)
    return nn.Sequential(*layers)


def action_affine(action_low, action_high, act_dim: int, who: str = "Actor") -> tuple[torch.Tensor, torch.Tensor]:
    """scale = (high - low) / 2, bias = (high + low) / 2, each (act_dim,): scale * tanh(x) + bias spans the bounds."""
    low = torch.as_tensor(np.asarray(action_low, dtype=np.float32)).reshape(act_dim)
    high = torch.as_tensor(np.asarray(action_high, dtype=np.float32)).reshape(act_dim)
    if not torch.all(torch.isfinite(low) & torch.isfinite(high) & (high > low)):
        raise ValueError(f"{who}: action bounds must be finite with high > low, got low={low}, high={high}")
    return (high - low) / 2, (high + low) / 2


class Actor(nn.Module):
    """Deterministic policy a = mu(s) = scale * tanh(net(s)) + bias, so every action lies inside [low, high].

    scale = (high - low) / 2 and bias = (high + low) / 2 are registered buffers: they move with .to(device)
    and are saved in the state_dict, but they are not trained.
    """

    def __init__(self, obs_dim: int, act_dim: int, action_low, action_high, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        scale, bias = action_affine(action_low, action_high, act_dim, "Actor")
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.net = mlp([obs_dim, *hidden, act_dim])
        self.register_buffer("action_scale", scale)
        self.register_buffer("action_bias", bias)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim) -> actions (B, act_dim)."""
        # Pitfall: tanh alone gives actions in [-1, 1]; Pendulum's torque range is [-2, 2].
        return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias


class Critic(nn.Module):
    """Action-value function Q(s, a): the observation and the action are concatenated at the input."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.net = mlp([obs_dim + act_dim, *hidden, 1])

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim), action (B, act_dim) -> Q (B,)."""
        if obs.ndim != 2 or action.ndim != 2 or obs.shape[0] != action.shape[0]:
            raise ValueError(
                f"Critic expects obs (B, {self.obs_dim}) and action (B, {self.act_dim}), "
                f"got {tuple(obs.shape)} and {tuple(action.shape)}"
            )
        # squeeze(-1): (B, 1) -> (B,), the shape every loss in this package expects.
        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)
