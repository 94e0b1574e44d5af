"""The speed measures change how fast the update runs, not what it computes.

- DDPGAgent.update (fused Adam, critic frozen during the actor step) against the textbook update it replaced
  (foreach Adam, critic weight gradients computed and thrown away).
- stacked.mlp_backward (gradients written out by hand) against autograd on the same stacked networks.
"""

import numpy as np
import torch

from benchmarks.speed import textbook_update  # the update as it was before the speed work, one copy
from ddpg_ref import DDPGAgent, ReplayBuffer, preset
from ddpg_ref.stacked import mlp_backward, mlp_forward

CONFIG = preset("pendulum", hidden=(32, 32), batch_size=32, critic_weight_decay=1e-2)


def test_fast_agent_update_computes_the_textbook_update():
    fast = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    plain = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    plain.actor_optimizer = torch.optim.Adam(plain.actor.parameters(), lr=CONFIG.actor_lr, foreach=True)
    plain.critic_optimizer = torch.optim.Adam(
        plain.critic.parameters(), lr=CONFIG.critic_lr, weight_decay=CONFIG.critic_weight_decay, foreach=True
    )
    assert fast.actor_optimizer.defaults["fused"] and fast.critic_optimizer.defaults["fused"]
    buffer = ReplayBuffer(100, 3, 1, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(64):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, 1), rng.normal(), rng.normal(size=3), False)
    for _ in range(5):
        batch = buffer.sample(32)
        fast.update(batch)
        textbook_update(plain, batch)
    for a, b in [(fast.actor, plain.actor), (fast.critic, plain.critic), (fast.actor_target, plain.actor_target)]:
        for p, q in zip(a.parameters(), b.parameters()):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    assert all(p.requires_grad for p in fast.critic.parameters())  # unfrozen again after the actor step


def test_hand_written_backward_matches_autograd():
    torch.manual_seed(0)
    n, batch, sizes = 3, 7, [4, 16, 16, 1]
    params = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:]):
        params += [torch.randn(n, n_out, n_in) / n_in**0.5, torch.randn(n, n_out) * 0.1]
    x = torch.randn(n, batch, sizes[0])
    grad_out = torch.randn(n, batch, sizes[-1])

    leaves = [p.clone().requires_grad_(True) for p in params]
    x_leaf = x.clone().requires_grad_(True)
    out, _ = mlp_forward(leaves, x_leaf)
    (out * grad_out).sum().backward()

    with torch.no_grad():
        out2, inputs = mlp_forward(params, x)
        grads = [torch.empty_like(p) for p in params]
        grad_x = mlp_backward(params, inputs, grad_out, grads, input_columns=slice(3, None))
    torch.testing.assert_close(out2, out.detach())
    for mine, theirs in zip(grads, leaves):
        torch.testing.assert_close(mine, theirs.grad, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(grad_x, x_leaf.grad[:, :, 3:], rtol=1e-5, atol=1e-6)
    # A frozen network: no weight gradients written, only the input gradient.
    assert mlp_backward(params, inputs, grad_out, None, None) is None


# ----- ddpg_ref/speed.py: each private torch API against its public fallback ------------------------------------


def both_paths(monkeypatch, fn):
    """fn() on the private torch APIs, then on the public fallbacks (each call gets fresh inputs from fn itself)."""
    from ddpg_ref import speed

    fast = fn()
    monkeypatch.setattr(speed, "PRIVATE_APIS", False)
    slow = fn()
    monkeypatch.setattr(speed, "PRIVATE_APIS", True)
    return fast, slow


def test_lerp_all_fallback_gives_the_same_numbers(monkeypatch):
    from ddpg_ref.speed import lerp_all_

    def run():
        g = torch.Generator().manual_seed(0)
        targets = [torch.randn(5, 4, generator=g), torch.randn(7, generator=g)]
        sources = [torch.randn(5, 4, generator=g), torch.randn(7, generator=g)]
        for tau in (0.005, 0.7):
            lerp_all_(targets, sources, tau)
        return targets

    fast, slow = both_paths(monkeypatch, run)
    for a, b in zip(fast, slow):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-7)
    assert not torch.equal(fast[0], run()[0] * 0)  # something was computed


def test_threshold_backward_fallback_gives_the_same_numbers(monkeypatch):
    from ddpg_ref.speed import threshold_backward_

    def run():
        g = torch.Generator().manual_seed(1)
        grad, x = torch.randn(3, 8, 6, generator=g), torch.randn(3, 8, 6, generator=g).relu()
        return threshold_backward_(grad, x)

    fast, slow = both_paths(monkeypatch, run)
    assert torch.equal(fast, slow)
    assert (fast == 0).any() and (fast != 0).any()


def test_adam_step_fallback_gives_the_same_numbers_as_torch_adam(monkeypatch):
    from ddpg_ref.speed import adam_step_

    def run():
        g = torch.Generator().manual_seed(2)
        param = torch.randn(50, generator=g)
        exp_avg, exp_avg_sq, step = torch.zeros(50), torch.zeros(50), torch.zeros(())
        for _ in range(4):
            grad = torch.randn(50, generator=g)
            step += 1
            adam_step_(param, grad, exp_avg, exp_avg_sq, step, lr=1e-2, weight_decay=1e-2)
        return param

    fast, slow = both_paths(monkeypatch, run)
    g = torch.Generator().manual_seed(2)
    textbook = torch.randn(50, generator=g).requires_grad_()
    opt = torch.optim.Adam([textbook], lr=1e-2, weight_decay=1e-2, foreach=False)
    for _ in range(4):
        textbook.grad = torch.randn(50, generator=g)
        opt.step()
    torch.testing.assert_close(fast, textbook.detach(), rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(slow, textbook.detach(), rtol=1e-6, atol=1e-7)


def test_the_stacked_engine_on_public_apis_gives_the_same_update(monkeypatch):
    from ddpg_ref import with_algo
    from ddpg_ref.buffer import Batch
    from ddpg_ref.stacked import StackedDDPG

    config = with_algo(CONFIG, "td3")

    def run():
        stacked = StackedDDPG([DDPGAgent(3, 1, [-2.0], [2.0], config, seed=s) for s in range(2)],
                              [torch.Generator().manual_seed(7 + s) for s in range(2)])  # fmt: skip
        g = torch.Generator().manual_seed(3)
        for _ in range(3):
            batch = Batch(torch.randn(2, 32, 3, generator=g), torch.rand(2, 32, 1, generator=g) * 4 - 2,
                          torch.randn(2, 32, generator=g), torch.randn(2, 32, 3, generator=g), torch.zeros(2, 32))
            stacked.update(batch)
        return stacked.actor + [p for critic in stacked.critics for p in critic]

    fast, slow = both_paths(monkeypatch, run)
    for a, b in zip(fast, slow):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
