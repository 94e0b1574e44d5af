"""The speed measures change how fast the update runs, not what it computes.

- DDPGAgent.update (fused Adam, critic frozen during the actor step) against the textbook update it replaced
  (foreach Adam, critic weight gradients computed and thrown away).
- multiseed.mlp_backward (gradients written out by hand) against autograd on the same stacked networks.
"""

import numpy as np
import torch

from benchmarks.speed import textbook_update  # the update as it was before the speed work, one copy
from ddpg_ref import DDPGAgent, ReplayBuffer, preset
from ddpg_ref.multiseed import mlp_backward, mlp_forward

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
