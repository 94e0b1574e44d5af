# GENERATED from solutions/ex06_losses.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex06_losses
# ruff: noqa: E501, F401, F841
# fingerprint: bde3d26c546ee4bb
"""Exercise 6: the TD target and the two losses of DDPG, as small functions of (B,) tensors.

    TD target     y = r + gamma * (1 - terminated) * Q'(s', mu'(s'))       no gradient flows through y
    critic loss   L_Q  = mean_i (Q(s_i, a_i) - y_i)^2
    actor loss    L_mu = -mean_i Q(s_i, mu(s_i))       minimising it moves mu towards actions the critic rates higher

Every tensor here has shape (B,). `terminated` is 1.0 only where s' is a true terminal state; a transition cut by a
time limit has terminated = 0.0 and still bootstraps.
"""

from __future__ import annotations

import torch


def check_same_shape(name_a: str, a: torch.Tensor, name_b: str, b: torch.Tensor) -> None:
    """Raise a ValueError unless a and b both have shape (B,), instead of letting them broadcast.

    (B, 1) - (B,) broadcasts to (B, B) without any error and makes the loss meaningless, a classic DDPG bug.
    """
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError(f"{name_a} has shape {tuple(a.shape)} and {name_b} has shape {tuple(b.shape)}; "
                         "both must be (B,). Did a critic output of (B, 1) miss a .squeeze(-1)?")


def td_target(reward: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor, gamma: float) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * next_q, detached. reward, terminated, next_q: (B,) -> y: (B,).

    next_q is Q'(s', mu'(s')) from the target networks. Raise a ValueError (use check_same_shape) if the shapes differ.
    """
    # Pitfall: (1 - terminated) switches the bootstrap off only at true terminal states.
    # Pitfall: .detach() (or torch.no_grad() around the computation) so the critic loss never pushes on the target.
    raise NotImplementedError("Exercise 6.1: check the shapes, compute y with the (1 - terminated) mask, detach it")


def critic_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared TD error mean((q - target)^2), a scalar tensor. q, target: (B,)."""
    raise NotImplementedError("Exercise 6.2: check the shapes and return the mean of the squared differences (target detached)")


def actor_loss(q_of_policy: torch.Tensor) -> torch.Tensor:
    """-mean(Q(s, mu(s))), a scalar tensor. q_of_policy: (B,)."""
    # Pitfall: the minus sign. The optimiser MINIMISES; we want the actor to MAXIMISE Q.
    raise NotImplementedError("Exercise 6.3: return minus the mean of Q(s, mu(s))")
