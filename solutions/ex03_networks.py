"""Exercise 3: the actor mu(s) and the critic Q(s, a), two small multilayer perceptrons.

Shapes (B = batch size):
    Actor:  obs (B, obs_dim)                         -> actions (B, act_dim), every action inside [low, high]
    Critic: obs (B, obs_dim), actions (B, act_dim)   -> Q-values (B,)        (not (B, 1)!)

Layer layout (the tests copy the reference's weights into yours, so keep this order):
    Actor:  Linear(obs_dim, h1), ReLU, Linear(h1, h2), ReLU, Linear(h2, act_dim), then tanh and the action scaling
    Critic: Linear(obs_dim + act_dim, h1), ReLU, Linear(h1, h2), ReLU, Linear(h2, 1), then squeeze to (B,)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


def mlp(sizes: Sequence[int], final_init: float = 3e-3) -> nn.Sequential:
    """Linear layers of the given sizes with a ReLU between consecutive layers and none after the last.

    mlp([3, 64, 64, 1]) is Linear(3, 64), ReLU, Linear(64, 64), ReLU, Linear(64, 1).
    The last layer's weight and bias start at U(-final_init, final_init), as in the DDPG paper, so that the first
    actions and Q-values are close to zero; the other layers keep PyTorch's default initialisation.
    """
    # Hint: nn.init.uniform_(layer.weight, -final_init, final_init) initialises in place.
    # BEGIN SOLUTION: build the list of Linear and ReLU layers, initialise the last Linear, wrap in nn.Sequential
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:  # no ReLU after the output layer
            layers.append(nn.ReLU())
    last = layers[-1]
    nn.init.uniform_(last.weight, -final_init, final_init)
    nn.init.uniform_(last.bias, -final_init, final_init)
    return nn.Sequential(*layers)
    # END SOLUTION


class Actor(nn.Module):
    """The deterministic policy a = mu(s) = action_scale * tanh(net(s)) + action_bias.

    action_scale = (high - low) / 2 and action_bias = (high + low) / 2, both float32 tensors of shape (act_dim,),
    are registered BUFFERS: saved with the weights and moved by .to(device), but not parameters, so no optimiser
    changes them. On Pendulum (low = -2, high = 2) the scale is 2 and the bias 0.
    """

    def __init__(self, obs_dim: int, act_dim: int, action_low, action_high, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32)).reshape(act_dim)
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32)).reshape(act_dim)
        # Hint: self.register_buffer("action_scale", tensor) makes a buffer.
        # BEGIN SOLUTION: self.net = mlp(obs_dim -> hidden... -> act_dim); register action_scale and action_bias
        self.net = mlp([obs_dim, *hidden, act_dim])
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)
        # END SOLUTION

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim) -> actions (B, act_dim) inside [low, high]."""
        # Pitfall: tanh alone gives actions in [-1, 1]: on Pendulum the agent could never use more than half its torque.
        # BEGIN SOLUTION: squash the network's output with tanh, then scale and shift it into [low, high]
        return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias
        # END SOLUTION


class Critic(nn.Module):
    """The action-value function Q(s, a): the observation and the action are concatenated at the input."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        # BEGIN SOLUTION: self.net = mlp(obs_dim + act_dim -> hidden... -> 1)
        self.net = mlp([obs_dim + act_dim, *hidden, 1])
        # END SOLUTION

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim), action (B, act_dim) -> Q (B,)."""
        # Pitfall: the last layer gives (B, 1). Subtracting a (B,) target from a (B, 1) Q broadcasts to (B, B):
        # no error, just a wrong loss. Squeeze the last dimension here, once, so every Q in the course is (B,).
        # BEGIN SOLUTION: concatenate obs and action along the last dim, run the net, squeeze (B, 1) -> (B,)
        x = torch.cat([obs, action], dim=-1)
        return self.net(x).squeeze(-1)
        # END SOLUTION
