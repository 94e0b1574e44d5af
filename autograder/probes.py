"""Small networks of the grader's own, handed to the student's functions as inputs (never graded themselves).

A test of soft_update, ddpg_update or fixed_td_target needs networks to pass in. These are deliberately NOT the
course's Actor and Critic (that would hand out exercise 3's answer in the student bundle): one tanh hidden layer,
a sigmoid-squashed actor, a critic that adds the projected observation and action. The grading process computes
the expected results by running ddpg_ref's own algorithm on the very same probes and weights.

Both follow the course's contract: ProbeActor(obs) -> (B, act_dim) inside [low, high], with buffers action_scale
and action_bias; ProbeCritic(obs, action) -> (B,) (or (B, 1) with keepdim=True, like the buggy listing's critic).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from autograder.checks import param_shapes, random_params, set_params


class ProbeActor(nn.Module):
    def __init__(self, obs_dim: int = 3, act_dim: int = 1, low=(-2.0,), high=(2.0,), hidden: int = 16):
        super().__init__()
        low_t = torch.as_tensor(np.asarray(low, dtype=np.float32)).reshape(act_dim)
        high_t = torch.as_tensor(np.asarray(high, dtype=np.float32)).reshape(act_dim)
        self.inp = nn.Linear(obs_dim, hidden)
        self.out = nn.Linear(hidden, act_dim)
        self.register_buffer("action_scale", (high_t - low_t) / 2)
        self.register_buffer("action_bias", (high_t + low_t) / 2)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        unit = torch.sigmoid(self.out(torch.tanh(self.inp(obs)))) * 2 - 1  # in (-1, 1)
        return self.action_bias + self.action_scale * unit


class ProbeCritic(nn.Module):
    def __init__(self, obs_dim: int = 3, act_dim: int = 1, hidden: int = 16, keepdim: bool = False):
        super().__init__()
        self.obs_in = nn.Linear(obs_dim, hidden)
        self.act_in = nn.Linear(act_dim, hidden, bias=False)
        self.out = nn.Linear(hidden, 1)
        self.keepdim = keepdim

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        q = self.out(torch.tanh(self.obs_in(obs) + self.act_in(action)))
        return q if self.keepdim else q[..., 0]


def probe_weights(net: nn.Module, seed: int, std: float = 0.5) -> list[np.ndarray]:
    """Random weights for a probe (what the grading process sends; the student's process loads them)."""
    return random_params(param_shapes(net), seed, std)


def loaded(net: nn.Module, weights) -> nn.Module:
    """net with `weights` copied into its parameters."""
    set_params(net, weights, type(net).__name__)
    return net
