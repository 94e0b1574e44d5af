"""Exercise 9: the fixed versions of the buggy listing's pieces, each checked against ddpg_ref's behaviour."""

from __future__ import annotations

from collections import deque

import numpy as np
import torch
from torch import nn

from autograder import checks as C
from autograder.graded.ex02_replay_buffer import fill
from autograder.graded.ex05_noise import _increments, _uniform_or_gaussian
from autograder.registry import graded
from ddpg_ref.buffer import ReplayBuffer as RefBuffer
from ddpg_ref.losses import critic_loss as ref_critic_loss
from ddpg_ref.losses import td_target as ref_td_target
from ddpg_ref.networks import Actor as RefActor
from ddpg_ref.networks import Critic as RefCritic
from ddpg_ref.noise import OrnsteinUhlenbeckNoise as RefOU

EX = "ex09"
GAMMA = 0.9


class CriticB1(nn.Module):
    """A critic that returns (B, 1), like the listing's BuggyCritic, wrapping a reference critic's weights."""

    def __init__(self, seed: int):
        super().__init__()
        self.inner = C.randomize(RefCritic(3, 1, hidden=(16, 16)), seed=seed)

    def forward(self, obs, action):
        return self.inner(obs, action).unsqueeze(-1)


def _batch(seed: int = 0):
    rng = np.random.default_rng(seed)
    buffer = RefBuffer(32, 3, 1, seed=seed)
    for i in range(32):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, size=1), rng.normal(), rng.normal(size=3), i % 4 == 0)
    return buffer.sample(8)


def _networks():
    actor_target = C.randomize(RefActor(3, 1, [-2.0], [2.0], hidden=(16, 16)), seed=5, std=0.3)
    return CriticB1(seed=6), CriticB1(seed=7), actor_target  # critic, critic_target, actor_target


def _expected_target(critic_target, actor_target, batch):
    with torch.no_grad():
        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs)).squeeze(-1)
    return ref_td_target(batch.rewards, batch.terminated, next_q, GAMMA)


@graded(EX, 2, "FixedReplayBuffer is preallocated (no deque), a ring, and samples like the reference",
        hint="Arrays of capacity rows made in __init__, a ring index, and self.rng.integers(0, size, size=B) to pick "
             "rows: then sampling costs O(B) whatever the buffer holds, unlike random.sample on a deque (O(n)).")
def test_fixed_buffer_preallocated(m):
    capacity = 1000
    buffer = m.FixedReplayBuffer(capacity, 3, 1, seed=0)
    for name, value in vars(buffer).items():
        if isinstance(value, deque | list):
            C.fail(f"FixedReplayBuffer keeps self.{name}, a {type(value).__name__}: random.sample on a deque indexes "
                   "it O(n) per draw (a list grows by appending); preallocate NumPy arrays with capacity rows instead")
    arrays = {name: v for name, v in vars(buffer).items()
              if isinstance(v, np.ndarray | torch.Tensor) and v.ndim >= 1 and v.shape[0] == capacity}
    if not arrays:
        C.fail(f"right after FixedReplayBuffer({capacity}, 3, 1) there is no array with {capacity} rows: the storage "
               "must be preallocated in __init__, once")
    fill(buffer, 50)
    for name, value in arrays.items():
        if getattr(buffer, name) is not value:
            C.fail(f"self.{name} was replaced by a new array during add(): write into the preallocated rows")
    ref = fill(RefBuffer(capacity, 3, 1, seed=0), 50)
    for k in range(2):
        got, expected = buffer.sample(16), ref.sample(16)
        for name in expected._fields:
            C.expect_close(getattr(got, name), getattr(expected, name), f"batch.{name} of draw {k + 1} (seed 0)",
                           atol=1e-6, hint="Draw rows with self.rng.integers(0, self.size, size=batch_size).")
    small = fill(m.FixedReplayBuffer(5, 3, 1, seed=1), 8)
    rewards = {int(r) for _ in range(10) for r in C.to_numpy(small.sample(5).rewards)}
    if not rewards <= {3, 4, 5, 6, 7} or len(small) != 5:
        C.fail(f"after adding transitions 0..7 to capacity 5 the buffer holds {len(small)} and samples "
               f"{sorted(rewards)}; the oldest must be overwritten (a ring), leaving 3..7")


@graded(EX, 2, "FixedActor's actions span the whole action range (not just [-1, 1])",
        hint="Scale the tanh output by (high - low) / 2 and shift it by (high + low) / 2, as registered buffers.")
def test_fixed_actor_range(m):
    for low, high in (([-2.0], [2.0]), ([0.0], [1.0])):
        ref = C.randomize(RefActor(3, 1, low, high, hidden=(16, 16)), seed=8, std=2.0)
        actor = m.FixedActor(3, 1, low, high, hidden=(16, 16))
        C.copy_weights(ref, actor, "FixedActor(3, 1, hidden=(16, 16))")
        obs = torch.randn(256, 3, generator=torch.Generator().manual_seed(9))
        with torch.no_grad():
            got, expected = actor(obs), ref(obs)
        if got.min() >= -1 - 1e-6 and got.max() <= 1 + 1e-6 and not C.close(got, expected):
            C.fail(f"with bounds [{low[0]:g}, {high[0]:g}] FixedActor's actions stay in [-1, 1] "
                   f"(they range over {float(got.min()):.3g}..{float(got.max()):.3g}): the tanh output is not scaled "
                   "to the action bounds, so the agent can never use the full torque")
        C.expect_close(got, expected, f"FixedActor with bounds [{low[0]:g}, {high[0]:g}]", atol=1e-5)


@graded(EX, 2, "FixedOUNoise has Gaussian increments and matches the reference OU process",
        hint="sigma * sqrt(dt) * self.rng.standard_normal(self.act_dim): the listing's rng.random is uniform on "
             "[0, 1), with mean 0.5, so its noise drifts to one side.")
def test_fixed_ou_gaussian(m):
    args = {"theta": 0.15, "sigma": 1.0, "dt": 1.0, "mu": 0.0}
    noise = m.FixedOUNoise(1, seed=0, **args)
    values = np.array([noise.noise()[0] for _ in range(3000)])
    _uniform_or_gaussian(_increments(values, **args), "FixedOUNoise(1, sigma=1, dt=1)")
    ref = RefOU(1, seed=0, **args)
    C.expect_close(values[:50], np.array([ref.noise()[0] for _ in range(50)]),
                   "the first 50 values of FixedOUNoise(1, seed=0)", atol=1e-9)


@graded(EX, 2, "fixed_done_flag: a time limit (truncated) is not terminal",
        hint="Store `terminated` only. Pendulum's episodes are all cut by its 200-step time limit; the state after "
             "the cut still has a value, so the target must keep bootstrapping.")
def test_truncation_bootstraps(m):
    for terminated, truncated in ((False, True), (True, False), (True, True), (False, False)):
        got = m.fixed_done_flag(terminated, truncated)
        if bool(got) != terminated:
            extra = (": a time limit (truncated) is not a terminal state, so the flag must be False and the TD target "
                     "must still bootstrap" if truncated and not terminated else "")
            C.fail(f"fixed_done_flag(terminated={terminated}, truncated={truncated}) returned {got!r}; expected "
                   f"{terminated}{extra}")


@graded(EX, 2, "fixed_td_target has shape (B,) even with a (B, 1) critic, and equals the reference target",
        hint="next_q = critic_target(s', actor_target(s')).squeeze(-1) (or .reshape(-1)); otherwise (B,) rewards plus "
             "(B, 1) next_q broadcast to (B, B).")
def test_fixed_td_target_shape(m):
    _, critic_target, actor_target = _networks()
    batch = _batch()
    y = m.fixed_td_target(critic_target, actor_target, batch, GAMMA)
    if C.shape_of(y) == (8, 8):
        C.fail("fixed_td_target returned shape (8, 8) for a batch of 8: the (B, 1) next_q broadcast against the (B,) "
               "rewards. Squeeze next_q to (B,) first")
    C.expect_tensor(y, "fixed_td_target on a batch of 8", shape=(8,))
    C.expect_close(y, _expected_target(critic_target, actor_target, batch), "fixed_td_target", atol=1e-5,
                   hint="y = r + gamma * (1 - terminated) * next_q.")


@graded(EX, 2, "fixed_critic_update steps only the critic: no gradient reaches the target networks",
        hint="Compute the target under torch.no_grad() (fixed_td_target); the critic's q must be (B,) too.")
def test_fixed_update_leaves_target_alone(m):
    critic, critic_target, actor_target = _networks()
    batch = _batch(1)
    targets_before = (C.clone(critic_target), C.clone(actor_target))
    expected_critic = C.clone(critic)
    opt = torch.optim.Adam(expected_critic.parameters(), lr=1e-2)
    y = _expected_target(critic_target, actor_target, batch)
    loss = ref_critic_loss(expected_critic(batch.obs, batch.actions).squeeze(-1), y)
    opt.zero_grad()
    loss.backward()
    opt.step()

    m.fixed_critic_update(critic, critic_target, actor_target, torch.optim.Adam(critic.parameters(), lr=1e-2), batch,
                          GAMMA)
    with_grad = [f"{label}.{name}" for label, net in (("critic_target", critic_target), ("actor_target", actor_target))
                 for name, p in net.named_parameters() if p.grad is not None]
    if with_grad:
        C.fail(f"after fixed_critic_update the target networks have gradients ({with_grad[0]} and "
               f"{len(with_grad) - 1} more): the TD target was built with autograd on, so loss.backward() flowed into "
               "them. Compute it under torch.no_grad()")
    for before, after, label in ((targets_before[0], critic_target, "critic_target"),
                                 (targets_before[1], actor_target, "actor_target")):
        if C.max_param_diff(before, after) > 0:
            C.fail(f"fixed_critic_update changed {label}: only the critic may be stepped")
    diff = C.max_param_diff(critic, expected_critic)
    if diff > 1e-5:
        C.fail(f"after one fixed_critic_update the critic differs from one Adam step on mean((Q(s, a) - y)^2) by up to "
               f"{diff:.3g}: is q squeezed to (B,) before subtracting y? A (B, 1) q minus a (B,) y is (B, B)")
