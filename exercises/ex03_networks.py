# GENERATED from solutions/ex03_networks.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex03_networks
# ruff: noqa: E501, F401, F841
# fingerprint: bafd2d9bd79acf01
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
    raise NotImplementedError("Exercise 3.1: build the list of Linear and ReLU layers, initialise the last Linear, wrap in nn.Sequential")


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
        raise NotImplementedError("Exercise 3.2: self.net = mlp(obs_dim -> hidden... -> act_dim); register action_scale and action_bias")

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim) -> actions (B, act_dim) inside [low, high]."""
        # Pitfall: tanh alone gives actions in [-1, 1]: on Pendulum the agent could never use more than half its torque.
        raise NotImplementedError("Exercise 3.3: squash the network's output with tanh, then scale and shift it into [low, high]")


class Critic(nn.Module):
    """The action-value function Q(s, a): the observation and the action are concatenated at the input."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        raise NotImplementedError("Exercise 3.4: self.net = mlp(obs_dim + act_dim -> hidden... -> 1)")

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """obs (B, obs_dim), action (B, act_dim) -> Q (B,)."""
        # Pitfall: the last layer gives (B, 1). Subtracting a (B,) target from a (B, 1) Q broadcasts to (B, B):
        # no error, just a wrong loss. Squeeze the last dimension here, once, so every Q in the course is (B,).
        raise NotImplementedError("Exercise 3.5: concatenate obs and action along the last dim, run the net, squeeze (B, 1) -> (B,)")
