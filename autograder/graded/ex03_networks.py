"""Exercise 3: the actor and the critic, compared with ddpg_ref's (the reference's weights are copied into yours)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.networks import Actor as RefActor
from ddpg_ref.networks import Critic as RefCritic

EX = "ex03"


def _obs(n: int = 64, seed: int = 0) -> torch.Tensor:
    return torch.randn(n, 3, generator=torch.Generator().manual_seed(seed))


def _layers(net) -> str:
    return ", ".join(type(x).__name__ + (f"({x.in_features}, {x.out_features})" if isinstance(x, nn.Linear) else "")
                     for x in net.modules() if not isinstance(x, nn.Sequential)) or type(net).__name__


@graded(EX, 2, "mlp(sizes) is Linear, ReLU, ..., Linear, with a small last layer",
        hint="For consecutive sizes add nn.Linear(sizes[i], sizes[i+1]), with nn.ReLU() after every layer but the last;"
             " then nn.init.uniform_ the last layer's weight and bias in (-final_init, final_init).")
def test_mlp(m):
    torch.manual_seed(0)
    net = m.mlp([3, 5, 4, 2])
    if not isinstance(net, nn.Module):
        C.fail(f"mlp([3, 5, 4, 2]) returned {type(net).__name__}; expected an nn.Sequential")
    linears = [x for x in net.modules() if isinstance(x, nn.Linear)]
    relus = [x for x in net.modules() if isinstance(x, nn.ReLU)]
    want = "Linear(3, 5), ReLU, Linear(5, 4), ReLU, Linear(4, 2)"
    if [(x.in_features, x.out_features) for x in linears] != [(3, 5), (5, 4), (4, 2)] or len(relus) != 2:
        C.fail(f"mlp([3, 5, 4, 2]) should be {want}; got {_layers(net)}")
    children = [x for x in net.modules() if not isinstance(x, nn.Sequential)]
    if not isinstance(children[-1], nn.Linear):
        C.fail(f"mlp([3, 5, 4, 2]) ends with {type(children[-1]).__name__}: no activation after the last layer "
               "(the actor applies tanh itself; the critic's Q must be unbounded)")
    last = linears[-1]
    if last.weight.abs().max() > 3e-3 or last.bias.abs().max() > 3e-3:
        C.fail(f"the last layer of mlp([3, 5, 4, 2]) has weights up to {float(last.weight.abs().max()):.3g}: "
               "initialise it in U(-3e-3, 3e-3) (the default final_init) so the first outputs are near zero")
    wide = m.mlp([3, 7, 1], final_init=0.1)
    last = [x for x in wide.modules() if isinstance(x, nn.Linear)][-1]
    if last.weight.abs().max() > 0.1 or last.weight.abs().max() < 0.01:
        C.fail(f"mlp([3, 7, 1], final_init=0.1): the last layer's weights should lie in U(-0.1, 0.1); their largest "
               f"magnitude is {float(last.weight.abs().max()):.3g}")
    out = net(torch.zeros(6, 3))
    C.expect_tensor(out, "mlp([3, 5, 4, 2]) applied to a (6, 3) batch", shape=(6, 2))


@graded(EX, 1, "Actor has the reference's layers (obs_dim -> hidden -> act_dim)",
        hint="self.net = mlp([obs_dim, *hidden, act_dim]); the scale and bias are buffers, not parameters.")
def test_actor_layers(m):
    actor = m.Actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8))
    ref = RefActor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8))
    if C.param_shapes(actor) != C.param_shapes(ref):
        extra = ("; the action scale and bias are nn.Parameters here, so an optimiser would train them: use "
                 "self.register_buffer instead" if len(C.param_shapes(actor)) > len(C.param_shapes(ref)) else "")
        C.fail(f"Actor(3, 2, hidden=(16, 8)) should have parameters of shapes {C.param_shapes(ref)}, got "
               f"{C.param_shapes(actor)}{extra}")


@graded(EX, 2, "Actor(obs) equals the reference actor's output with the same weights",
        hint="forward: action_scale * torch.tanh(self.net(obs)) + action_bias, with scale = (high - low) / 2 and "
             "bias = (high + low) / 2.")
def test_actor_matches_reference(m):
    for low, high in (([-2.0], [2.0]), ([-1.0, 0.0], [3.0, 1.0])):
        act_dim = len(low)
        ref = C.randomize(RefActor(3, act_dim, low, high, hidden=(16, 16)), seed=1)
        actor = m.Actor(3, act_dim, low, high, hidden=(16, 16))
        C.copy_weights(ref, actor, f"Actor(3, {act_dim}, hidden=(16, 16))")
        obs = _obs(6)
        got = actor(obs)
        what = f"Actor with bounds low={low}, high={high} on a (6, 3) batch"
        C.expect_tensor(got, what, shape=(6, act_dim))
        C.expect_close(got, ref(obs), what, atol=1e-5)


@graded(EX, 2, "the actor's actions span the bounds [low, high] and never leave them",
        hint="tanh gives [-1, 1]; multiply by (high - low) / 2 and add (high + low) / 2 to map it onto [low, high].")
def test_actor_respects_bounds(m):
    for low, high in (([-2.0], [2.0]), ([0.0], [1.0]), ([-1.0, 0.0], [3.0, 1.0])):
        act_dim = len(low)
        ref = C.randomize(RefActor(3, act_dim, low, high, hidden=(16, 16)), seed=2, std=2.0)  # saturating tanh
        actor = m.Actor(3, act_dim, low, high, hidden=(16, 16))
        C.copy_weights(ref, actor, f"Actor(3, {act_dim}, hidden=(16, 16))")
        obs = _obs(256, seed=3)
        with torch.no_grad():
            got, squashed = actor(obs), torch.tanh(ref.net(obs))
        a = C.to_numpy(got)
        lo, hi = np.asarray(low), np.asarray(high)
        span = "actions range over [{}] .. [{}]".format(", ".join(f"{x:.3g}" for x in a.min(axis=0)),
                                                         ", ".join(f"{x:.3g}" for x in a.max(axis=0)))
        bounds = f"with bounds low={low}, high={high} the {span}"
        if C.close(got, squashed):
            C.fail(f"{bounds}: the tanh output in [-1, 1] is not scaled to the bounds. Multiply by action_scale = "
                   "(high - low) / 2 and add action_bias = (high + low) / 2")
        if C.close(got, ref.action_scale * squashed) and not C.close(got, ref(obs)):
            C.fail(f"{bounds}: the output is scaled but not shifted; add action_bias = (high + low) / 2")
        if C.close(got, torch.as_tensor(hi, dtype=torch.float32) * squashed) and not C.close(got, ref(obs)):
            C.fail(f"{bounds}: the output is scaled by high; scale by (high - low) / 2 and add (high + low) / 2")
        if np.any(a.min(axis=0) < lo - 1e-5) or np.any(a.max(axis=0) > hi + 1e-5):
            C.fail(f"{bounds}, outside the bounds")
        if np.any(a.min(axis=0) > lo + 0.1 * (hi - lo)) or np.any(a.max(axis=0) < hi - 0.1 * (hi - lo)):
            C.fail(f"{bounds}: with saturated weights they should come close to both bounds")


@graded(EX, 1, "the action scale and bias are registered buffers (saved, moved, never trained)",
        hint="self.register_buffer('action_scale', (high - low) / 2) and the same for action_bias.")
def test_actor_scale_is_buffer(m):
    actor = m.Actor(3, 1, [-2.0], [2.0], hidden=(8, 8))
    buffers = {name: b for name, b in actor.named_buffers()}
    if not any(b.numel() == 1 and float(b.reshape(-1)[0]) == 2.0 for b in buffers.values()):
        C.fail(f"the actor for bounds [-2, 2] has buffers {sorted(buffers) or 'none'}; register the action scale "
               "(= 2 here) with self.register_buffer so it is saved in the state_dict and moves with .to(device)")
    trained = [name for name, p in actor.named_parameters() if p.numel() == 1 and float(p.detach().reshape(-1)[0]) == 2]
    if trained:
        C.fail(f"{trained} is a parameter: an optimiser would change the action bounds; use register_buffer")


@graded(EX, 1, "Critic(obs, action) returns Q of shape (B,), not (B, 1)",
        hint="return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)")
def test_critic_output_shape(m):
    critic = m.Critic(3, 1, hidden=(8, 8))
    q = critic(_obs(5), torch.zeros(5, 1))
    if C.shape_of(q) == (5, 1):
        C.fail("Critic returned Q of shape (5, 1) for a batch of 5; it must be (B,) = (5,). A (B, 1) Q minus a (B,) "
               "target silently broadcasts to (B, B): squeeze the last dimension with .squeeze(-1)")
    C.expect_tensor(q, "Critic(obs (5, 3), action (5, 1))", shape=(5,))


@graded(EX, 2, "Critic(obs, action) equals the reference critic's Q with the same weights",
        hint="self.net = mlp([obs_dim + act_dim, *hidden, 1]); concatenate [obs, action] in that order on the last "
             "dimension.")
def test_critic_matches_reference(m):
    ref = C.randomize(RefCritic(3, 2, hidden=(16, 16)), seed=4)
    critic = m.Critic(3, 2, hidden=(16, 16))
    C.copy_weights(ref, critic, "Critic(3, 2, hidden=(16, 16))")
    obs, action = _obs(7, seed=5), _obs(7, seed=6)[:, :2]
    got = critic(obs, action).reshape(-1)
    swapped = ref.net(torch.cat([action, obs], dim=-1)).squeeze(-1)
    if C.close(got, swapped) and not C.close(got, ref(obs, action)):
        C.fail("Critic's Q matches torch.cat([action, obs]): concatenate in the order [obs, action]")
    C.expect_close(got, ref(obs, action), "Critic(obs (7, 3), action (7, 2))", atol=1e-5)
