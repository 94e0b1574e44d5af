"""Target networks: slowly moving copies of the actor and critic used to compute TD targets."""

from __future__ import annotations

import torch
from torch import nn

from ddpg_ref.speed import lerp_all_


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging in place: theta_target <- tau * theta_source + (1 - tau) * theta_target.

    tau = 1 copies the source; tau = 0 leaves the target unchanged. Buffers (e.g. action scale) are copied.
    """
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"soft_update: tau must be in [0, 1], got {tau}")
    target_params, source_params = list(target.parameters()), list(source.parameters())
    if len(target_params) != len(source_params):
        raise ValueError("soft_update: target and source have different architectures")
    lerp_all_(target_params, source_params, tau)  # target += tau * (source - target): the formula above
    for t, s in zip(target.buffers(), source.buffers()):
        t.copy_(s)


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """Copy every parameter and buffer of source into target (same as soft_update with tau = 1)."""
    target.load_state_dict(source.state_dict())
