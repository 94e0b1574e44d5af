"""Unit tests of the reference components on small, known values."""

import numpy as np
import pytest
import torch

from ddpg_ref import (
    Actor,
    Critic,
    GaussianNoise,
    OrnsteinUhlenbeckNoise,
    ReplayBuffer,
    actor_loss,
    critic_loss,
    hard_update,
    soft_update,
    td_target,
)

# ----- ReplayBuffer ----------------------------------------------------------------------------------------------


def filled_buffer(n: int, capacity: int = 10, seed: int = 0) -> ReplayBuffer:
    buf = ReplayBuffer(capacity, obs_dim=3, act_dim=1, seed=seed)
    for i in range(n):
        buf.add(np.full(3, i), [i / 10], -float(i), np.full(3, i + 1), terminated=(i % 2 == 0))
    return buf


def test_buffer_is_preallocated_and_samples_shapes():
    buf = ReplayBuffer(100, 3, 1, seed=0)
    assert buf.obs.shape == (100, 3) and buf.actions.shape == (100, 1) and len(buf) == 0
    buf = filled_buffer(5)
    batch = buf.sample(4)
    assert batch.obs.shape == (4, 3) and batch.actions.shape == (4, 1) and batch.next_obs.shape == (4, 3)
    assert batch.rewards.shape == (4,) and batch.terminated.shape == (4,)
    assert all(t.dtype == torch.float32 for t in batch)
    # Every sampled row is a consistent transition: next_obs = obs + 1, reward = -obs, terminated = obs even.
    torch.testing.assert_close(batch.next_obs, batch.obs + 1)
    torch.testing.assert_close(batch.rewards, -batch.obs[:, 0])
    torch.testing.assert_close(batch.terminated, (batch.obs[:, 0] % 2 == 0).float())


def test_buffer_ring_overwrites_oldest():
    buf = filled_buffer(13, capacity=10)
    assert len(buf) == 10 and buf.index == 3
    assert sorted(buf.obs[:, 0].tolist()) == list(range(3, 13))  # 0, 1, 2 were overwritten
    assert buf.obs[0, 0] == 10 and buf.obs[2, 0] == 12


def test_buffer_sampling_is_seeded_and_uniform():
    a, b = filled_buffer(10, seed=7), filled_buffer(10, seed=7)
    torch.testing.assert_close(a.sample(8).obs, b.sample(8).obs)
    c = filled_buffer(10, seed=1)
    drawn = torch.cat([c.sample(10).obs[:, 0] for _ in range(1000)])
    counts = np.bincount(drawn.int().numpy(), minlength=10)
    assert counts.min() > 850 and counts.max() < 1150  # ~1000 each


def test_buffer_errors_are_clear():
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(10, 3, 1).sample(1)
    with pytest.raises(ValueError, match="only 3 are stored"):
        filled_buffer(3).sample(4)
    with pytest.raises(ValueError, match=r"obs must have shape \(3,\), got \(2,\)"):
        ReplayBuffer(10, 3, 1).add(np.zeros(2), [0.0], 0.0, np.zeros(3), False)
    with pytest.raises(ValueError, match="action must have shape"):
        ReplayBuffer(10, 3, 1).add(np.zeros(3), [0.0, 1.0], 0.0, np.zeros(3), False)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 3, 1)


def test_buffer_state_dict_round_trip():
    a = filled_buffer(13)
    b = ReplayBuffer(10, 3, 1, seed=99)
    b.load_state_dict(a.state_dict())
    assert len(b) == 10 and b.index == a.index
    torch.testing.assert_close(a.sample(8).obs, b.sample(8).obs)


# ----- Networks ------------------------------------------------------------------------------------------------------


def test_actor_scales_tanh_to_the_bounds():
    torch.manual_seed(0)
    actor = Actor(3, 2, action_low=[-2.0, 0.0], action_high=[2.0, 1.0], hidden=(8,))
    torch.testing.assert_close(actor.action_scale, torch.tensor([2.0, 0.5]))
    torch.testing.assert_close(actor.action_bias, torch.tensor([0.0, 0.5]))
    with torch.no_grad():
        actor.net[-1].bias.copy_(torch.tensor([50.0, -50.0]))  # saturate tanh: +1 and -1
        out = actor(torch.zeros(4, 3))
    torch.testing.assert_close(out, torch.tensor([[2.0, 0.0]] * 4))
    assert {"action_scale", "action_bias"} <= set(actor.state_dict())
    assert not any(p is actor.action_scale for p in actor.parameters())


def test_critic_returns_shape_B_and_rejects_bad_shapes():
    critic = Critic(3, 1, hidden=(16, 16))
    assert critic(torch.zeros(5, 3), torch.zeros(5, 1)).shape == (5,)
    with pytest.raises(ValueError, match="Critic expects"):
        critic(torch.zeros(5, 3), torch.zeros(5))
    with pytest.raises(ValueError, match="Critic expects"):
        critic(torch.zeros(5, 3), torch.zeros(4, 1))


def test_final_layer_starts_small():
    critic = Critic(3, 1)
    assert critic.net[-1].weight.abs().max() <= 3e-3
    assert critic(torch.randn(64, 3), torch.randn(64, 1)).abs().max() < 0.1


# ----- Noise ---------------------------------------------------------------------------------------------------------


def test_gaussian_noise_is_seeded_with_the_given_sigma():
    a, b = GaussianNoise(2, sigma=0.3, seed=1), GaussianNoise(2, sigma=0.3, seed=1)
    np.testing.assert_array_equal(a(), b())
    draws = np.stack([a.noise() for _ in range(20_000)])
    assert draws.shape == (20_000, 2)
    np.testing.assert_allclose(draws.std(axis=0), 0.3, rtol=0.03)
    np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=0.01)


def test_ou_noise_follows_its_update_rule():
    ou = OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=0.2, dt=0.5, mu=0.1, seed=3)
    rng = np.random.default_rng(3)
    x = np.array([0.1])
    for _ in range(5):
        x = x + 0.15 * (0.1 - x) * 0.5 + 0.2 * np.sqrt(0.5) * rng.standard_normal(1)
        np.testing.assert_allclose(ou(), x, rtol=1e-12)


def test_ou_noise_reset_and_statistics():
    ou = OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=0.2, dt=1.0, seed=0)
    xs = np.array([ou()[0] for _ in range(50_000)])
    # Stationary std of the discrete process: sigma * sqrt(dt / (1 - (1 - theta dt)^2)).
    np.testing.assert_allclose(xs.std(), 0.2 / np.sqrt(1 - 0.85**2), rtol=0.1)
    assert abs(xs.mean()) < 0.05
    lag1 = np.corrcoef(xs[:-1], xs[1:])[0, 1]
    np.testing.assert_allclose(lag1, 0.85, atol=0.02)  # consecutive values are correlated
    ou.reset()
    np.testing.assert_array_equal(ou.x, [0.0])


# ----- Target networks ---------------------------------------------------------------------------------------------


def two_nets():
    torch.manual_seed(0)
    return torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)


@pytest.mark.parametrize("tau", [0.0, 0.25, 1.0])
def test_soft_update_known_values(tau):
    target, source = two_nets()
    before = [p.clone() for p in target.parameters()]
    soft_update(target, source, tau)
    for t, b, s in zip(target.parameters(), before, source.parameters()):
        torch.testing.assert_close(t, tau * s + (1 - tau) * b)
    assert all(p.grad is None for p in target.parameters())


def test_hard_update_copies_and_soft_update_checks_tau():
    target, source = two_nets()
    hard_update(target, source)
    for t, s in zip(target.parameters(), source.parameters()):
        torch.testing.assert_close(t, s)
    with pytest.raises(ValueError, match="tau"):
        soft_update(target, source, 1.5)


# ----- Losses --------------------------------------------------------------------------------------------------------


def test_td_target_hand_checked():
    reward = torch.tensor([1.0, -1.0, 0.5])
    terminated = torch.tensor([0.0, 1.0, 0.0])
    next_q = torch.tensor([10.0, 10.0, -2.0], requires_grad=True)
    y = td_target(reward, terminated, next_q, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([1.0 + 9.0, -1.0, 0.5 - 1.8]))
    assert not y.requires_grad  # the target is a constant for the critic's gradient


def test_losses_refuse_to_broadcast():
    with pytest.raises(ValueError, match=r"\(B, B\)"):
        td_target(torch.zeros(4), torch.zeros(4), torch.zeros(4, 1), 0.99)
    with pytest.raises(ValueError, match="both must be"):
        critic_loss(torch.zeros(4, 1), torch.zeros(4))
    with pytest.raises(ValueError, match=r"\(B,\)"):
        actor_loss(torch.zeros(4, 1))


def test_critic_and_actor_loss_values_and_gradients():
    q = torch.tensor([1.0, 2.0, 3.0], requires_grad=True)
    loss = critic_loss(q, torch.tensor([0.0, 2.0, 5.0]))
    torch.testing.assert_close(loss, torch.tensor((1 + 0 + 4) / 3))
    loss.backward()
    torch.testing.assert_close(q.grad, torch.tensor([2 / 3, 0.0, -4 / 3]))
    q_pi = torch.tensor([1.0, 3.0], requires_grad=True)
    torch.testing.assert_close(actor_loss(q_pi), torch.tensor(-2.0))  # minimising it raises Q
