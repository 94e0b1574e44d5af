# GENERATED from solutions/ex04_target_networks.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex04_target_networks
# ruff: noqa: E501, F401, F841
# fingerprint: 16a2835ff61fa123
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
    raise NotImplementedError("Exercise 4.1: deep-copy the network and switch off requires_grad on the copy")


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """In place, for every parameter: target <- tau * source + (1 - tau) * target.

    tau = 0 leaves the target unchanged; tau = 1 copies the source. Buffers (such as the actor's action_scale) are
    copied as they are. @torch.no_grad() keeps autograd out of it.
    """
    # Hint: zip(target.parameters(), source.parameters()) pairs the tensors; t.mul_(a).add_(s, alpha=b) works in place.
    raise NotImplementedError("Exercise 4.2: blend each target parameter towards its source in place, then copy the buffers")


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """In place: copy every parameter and buffer of source into target."""
    raise NotImplementedError("Exercise 4.3: copy each parameter and each buffer of the source into the target")
