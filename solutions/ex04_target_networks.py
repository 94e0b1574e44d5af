"""Exercise 4: target networks, slowly moving copies of the actor and the critic.

The TD target y = r + gamma * Q'(s', mu'(s')) uses the target networks mu' and Q'. If they were the networks being
trained, every update would move its own target. Instead the targets follow the trained networks slowly:

    soft update (Polyak averaging):   theta' <- tau * theta + (1 - tau) * theta'      (tau = 0.005, say)
    hard update:                      theta' <- theta                                  (the same as tau = 1)

Both change the target's tensors IN PLACE and must not be recorded by autograd. Targets are never trained: their
parameters have requires_grad = False and no optimiser holds them.
"""

from __future__ import annotations

import copy

import torch
from torch import nn


def make_target(net: nn.Module) -> nn.Module:
    """A target network for `net`: an independent deep copy, equal to it now, whose parameters do not require grad."""
    # Hint: copy.deepcopy copies the module with all its tensors; net.requires_grad_(False) switches gradients off.
    # BEGIN SOLUTION: deep-copy the network and switch off requires_grad on the copy
    target = copy.deepcopy(net)
    target.requires_grad_(False)
    return target
    # END SOLUTION


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """In place, for every parameter: target <- tau * source + (1 - tau) * target.

    tau = 0 leaves the target unchanged; tau = 1 copies the source. Buffers (such as the actor's action_scale) are
    copied as they are. @torch.no_grad() keeps autograd out of it.
    """
    # Hint: zip(target.parameters(), source.parameters()) pairs the tensors; t.mul_(a).add_(s, alpha=b) works in place.
    # BEGIN SOLUTION: blend each target parameter towards its source in place, then copy the buffers
    for t, s in zip(target.parameters(), source.parameters()):
        t.mul_(1.0 - tau).add_(s, alpha=tau)
    for t, s in zip(target.buffers(), source.buffers()):
        t.copy_(s)
    # END SOLUTION


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """In place: copy every parameter and buffer of source into target."""
    # BEGIN SOLUTION: copy each parameter and each buffer of the source into the target
    for t, s in zip(target.parameters(), source.parameters()):
        t.copy_(s)
    for t, s in zip(target.buffers(), source.buffers()):
        t.copy_(s)
    # END SOLUTION
