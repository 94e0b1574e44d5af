"""The three formulas of DDPG, as small pure functions. Every tensor here has shape (B,)."""

from __future__ import annotations

import torch


def check_same_shape(name_a: str, a: torch.Tensor, name_b: str, b: torch.Tensor) -> None:
    """Raise instead of broadcasting: (B, 1) - (B,) silently becomes (B, B), a classic DDPG bug."""
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"{name_a} has shape {tuple(a.shape)} and {name_b} has shape {tuple(b.shape)}; both must be (B,). "
            "Mixing (B, 1) with (B,) would broadcast to (B, B): squeeze the critic output with .squeeze(-1)."
        )


def td_target(reward: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor, gamma: float) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * Q'(s', mu'(s')).

    reward, terminated, next_q: (B,) -> y: (B,). `terminated` is 1 only where s' is a true terminal state;
    an episode cut by a time limit (truncated) still bootstraps. The result carries no gradient.
    """
    check_same_shape("reward", reward, "next_q", next_q)
    check_same_shape("terminated", terminated, "next_q", next_q)
    return (reward + gamma * (1.0 - terminated) * next_q).detach()


def critic_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared TD error: mean((Q(s, a) - y)^2). q, target: (B,) -> scalar."""
    check_same_shape("q", q, "target", target)
    return ((q - target.detach()) ** 2).mean()


def actor_loss(q_of_policy: torch.Tensor) -> torch.Tensor:
    """-mean Q(s, mu(s)): minimising it moves the actor towards actions the critic rates higher. (B,) -> scalar."""
    if q_of_policy.ndim != 1:
        raise ValueError(f"actor_loss expects Q(s, mu(s)) of shape (B,), got {tuple(q_of_policy.shape)}")
    return -q_of_policy.mean()
