"""Exercise 3: the actor and the critic, compared with ddpg_ref's (the reference's weights are copied into yours)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from autograder import checks as C
from autograder.registry import graded

EX = "ex03"


def _obs(n: int = 64, seed: int = 0) -> torch.Tensor:
    return torch.randn(n, 3, generator=torch.Generator().manual_seed(seed))


def _layers(net) -> str:
    return ", ".join(type(x).__name__ + (f"({x.in_features}, {x.out_features})" if isinstance(x, nn.Linear) else "")
                     for x in net.modules() if not isinstance(x, nn.Sequential)) or type(net).__name__


def _ref_actor(*args, **kwargs):
    from ddpg_ref.networks import Actor

    return Actor(*args, **kwargs)


def _ref_critic(*args, **kwargs):
    from ddpg_ref.networks import Critic

    return Critic(*args, **kwargs)


@graded(EX, 2, "mlp(sizes) is Linear, ReLU, ..., Linear, with a small last layer",
        hint="For consecutive sizes add nn.Linear(sizes[i], sizes[i+1]), with nn.ReLU() after every layer but the last;"
             " then nn.init.uniform_ the last layer's weight and bias in (-final_init, final_init).")
class test_mlp:
    def run(m, given):
        torch.manual_seed(0)
        net = m.mlp([3, 5, 4, 2])
        if not isinstance(net, nn.Module):
            return {"module": False, "type": type(net).__name__}
        linears = [x for x in net.modules() if isinstance(x, nn.Linear)]
        children = [x for x in net.modules() if not isinstance(x, nn.Sequential)]
        wide = [x for x in m.mlp([3, 7, 1], final_init=0.1).modules() if isinstance(x, nn.Linear)]
        return {
            "module": True, "layers": _layers(net), "linears": [[x.in_features, x.out_features] for x in linears],
            "relus": sum(isinstance(x, nn.ReLU) for x in net.modules()),
            "last_child": type(children[-1]).__name__ if children else "nothing",
            "last_weight": float(linears[-1].weight.abs().max()) if linears else 0.0,
            "last_bias": float(linears[-1].bias.abs().max()) if linears and linears[-1].bias is not None else 0.0,
            "wide_weight": float(wide[-1].weight.abs().max()) if wide else 0.0,
            "out": C.seen(net(torch.zeros(6, 3))),
        }

    def judge(got, given, expected):
        if not got["module"]:
            C.fail(f"mlp([3, 5, 4, 2]) returned {got['type']}; expected an nn.Sequential")
        want = "Linear(3, 5), ReLU, Linear(5, 4), ReLU, Linear(4, 2)"
        if got["linears"] != [[3, 5], [5, 4], [4, 2]] or got["relus"] != 2:
            C.fail(f"mlp([3, 5, 4, 2]) should be {want}; got {got['layers']}")
        if got["last_child"] != "Linear":
            C.fail(f"mlp([3, 5, 4, 2]) ends with {got['last_child']}: no activation after the last layer (the actor "
                   "applies tanh itself; the critic's Q must be unbounded)")
        if got["last_weight"] > 3e-3 or got["last_bias"] > 3e-3:
            C.fail(f"the last layer of mlp([3, 5, 4, 2]) has weights up to {got['last_weight']:.3g}: initialise it in "
                   "U(-3e-3, 3e-3) (the default final_init) so the first outputs are near zero")
        if got["wide_weight"] > 0.1 or got["wide_weight"] < 0.01:
            C.fail(f"mlp([3, 7, 1], final_init=0.1): the last layer's weights should lie in U(-0.1, 0.1); their "
                   f"largest magnitude is {got['wide_weight']:.3g}")
        C.expect_tensor(got["out"], "mlp([3, 5, 4, 2]) applied to a (6, 3) batch", shape=(6, 2))


@graded(EX, 1, "Actor has the reference's layers (obs_dim -> hidden -> act_dim)",
        hint="self.net = mlp([obs_dim, *hidden, act_dim]); the scale and bias are buffers, not parameters.")
class test_actor_layers:
    def reference():
        return {}, C.param_shapes(_ref_actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8)))

    def run(m, given):
        return C.param_shapes(m.Actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8)))

    def judge(got, given, expected):
        want, mine = [tuple(s) for s in expected], [tuple(s) for s in got]
        if mine != want:
            extra = ("; the action scale and bias are nn.Parameters here, so an optimiser would train them: use "
                     "self.register_buffer instead" if len(mine) > len(want) else "")
            C.fail(f"Actor(3, 2, hidden=(16, 8)) should have parameters of shapes {want}, got {mine}{extra}")


_BOUNDS = (([-2.0], [2.0]), ([-1.0, 0.0], [3.0, 1.0]))


@graded(EX, 2, "Actor(obs) equals the reference actor's output with the same weights",
        hint="forward: action_scale * torch.tanh(self.net(obs)) + action_bias, with scale = (high - low) / 2 and "
             "bias = (high + low) / 2.")
class test_actor_matches_reference:
    def reference():
        given, expected = [], []
        for low, high in _BOUNDS:
            ref = C.randomize(_ref_actor(3, len(low), low, high, hidden=(16, 16)), seed=1)
            given.append(C.params(ref))
            with torch.no_grad():
                expected.append(ref(_obs(6)).numpy())
        return {"weights": given}, expected

    def run(m, given):
        out = []
        for (low, high), weights in zip(_BOUNDS, given["weights"]):
            actor = m.Actor(3, len(low), low, high, hidden=(16, 16))
            C.set_params(actor, weights, f"Actor(3, {len(low)}, hidden=(16, 16))")
            out.append(C.seen(actor(_obs(6))))
        return out

    def judge(got, given, expected):
        for (low, high), mine, want in zip(_BOUNDS, got, expected):
            what = f"Actor with bounds low={low}, high={high} on a (6, 3) batch"
            C.expect_tensor(mine, what, shape=(6, len(low)))
            C.expect_close(mine, want, what, atol=1e-5)


_SPANS = (([-2.0], [2.0]), ([0.0], [1.0]), ([-1.0, 0.0], [3.0, 1.0]))


@graded(EX, 2, "the actor's actions span the bounds [low, high] and never leave them",
        hint="tanh gives [-1, 1]; multiply by (high - low) / 2 and add (high + low) / 2 to map it onto [low, high].")
class test_actor_respects_bounds:
    def reference():
        weights, expected = [], []
        for low, high in _SPANS:
            ref = C.saturating(_ref_actor(3, len(low), low, high, hidden=(16, 16)), seed=2)
            weights.append(C.params(ref))
            with torch.no_grad():
                obs = C.grid_batch(256, 3, seed=3)
                squashed = torch.tanh(ref.net(obs))
                expected.append({"out": ref(obs).numpy(), "squashed": squashed.numpy(),
                                 "scaled": (ref.action_scale * squashed).numpy()})
        return {"weights": weights}, expected

    def run(m, given):
        out = []
        for (low, high), weights in zip(_SPANS, given["weights"]):
            actor = m.Actor(3, len(low), low, high, hidden=(16, 16))
            C.set_params(actor, weights, f"Actor(3, {len(low)}, hidden=(16, 16))")
            with torch.no_grad():
                out.append(C.seen(actor(C.grid_batch(256, 3, seed=3))))
        return out

    def judge(got, given, expected):
        for (low, high), mine, want in zip(_SPANS, got, expected):
            C.expect_tensor(mine, f"Actor with bounds low={low}, high={high} on a (256, 3) batch",
                            shape=(256, len(low)))
            a = C.to_numpy(mine)
            lo, hi = np.asarray(low), np.asarray(high)
            span = "actions range over [{}] .. [{}]".format(", ".join(f"{x:.3g}" for x in a.min(axis=0)),
                                                             ", ".join(f"{x:.3g}" for x in a.max(axis=0)))
            bounds = f"with bounds low={low}, high={high} the {span}"
            right = C.close(mine, want["out"])
            if C.close(mine, want["squashed"]):
                C.fail(f"{bounds}: the tanh output in [-1, 1] is not scaled to the bounds. Multiply by action_scale = "
                       "(high - low) / 2 and add action_bias = (high + low) / 2")
            if C.close(mine, want["scaled"]) and not right:
                C.fail(f"{bounds}: the output is scaled but not shifted; add action_bias = (high + low) / 2")
            if C.close(mine, hi.astype(np.float32) * want["squashed"]) and not right:
                C.fail(f"{bounds}: the output is scaled by high; scale by (high - low) / 2 and add (high + low) / 2")
            if np.any(a.min(axis=0) < lo - 1e-5) or np.any(a.max(axis=0) > hi + 1e-5):
                C.fail(f"{bounds}, outside the bounds")
            if np.any(a.min(axis=0) > lo + 0.1 * (hi - lo)) or np.any(a.max(axis=0) < hi - 0.1 * (hi - lo)):
                C.fail(f"{bounds}: with saturated weights they should come close to both bounds")


@graded(EX, 1, "the action scale and bias are registered buffers (saved, moved, never trained)",
        hint="self.register_buffer('action_scale', (high - low) / 2) and the same for action_bias.")
class test_actor_scale_is_buffer:
    def run(m, given):
        actor = m.Actor(3, 1, [-2.0], [2.0], hidden=(8, 8))

        def scalars(named):
            return [[name, float(t.detach().reshape(-1)[0])] for name, t in named if t.numel() == 1]

        return {"buffers": sorted(name for name, _ in actor.named_buffers()),
                "scalar_buffers": scalars(actor.named_buffers()), "scalar_params": scalars(actor.named_parameters())}

    def judge(got, given, expected):
        if not any(value == 2.0 for _, value in got["scalar_buffers"]):
            C.fail(f"the actor for bounds [-2, 2] has buffers {got['buffers'] or 'none'}; register the action scale "
                   "(= 2 here) with self.register_buffer so it is saved in the state_dict and moves with .to(device)")
        trained = [name for name, value in got["scalar_params"] if value == 2.0]
        if trained:
            C.fail(f"{trained} is a parameter: an optimiser would change the action bounds; use register_buffer")


@graded(EX, 1, "Critic(obs, action) returns Q of shape (B,), not (B, 1)",
        hint="return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)")
class test_critic_output_shape:
    def run(m, given):
        return C.seen(m.Critic(3, 1, hidden=(8, 8))(_obs(5), torch.zeros(5, 1)))

    def judge(got, given, expected):
        if C.shape_of(got) == (5, 1):
            C.fail("Critic returned Q of shape (5, 1) for a batch of 5; it must be (B,) = (5,). A (B, 1) Q minus a "
                   "(B,) target silently broadcasts to (B, B): squeeze the last dimension with .squeeze(-1)")
        C.expect_tensor(got, "Critic(obs (5, 3), action (5, 1))", shape=(5,))


@graded(EX, 2, "Critic(obs, action) equals the reference critic's Q with the same weights",
        hint="self.net = mlp([obs_dim + act_dim, *hidden, 1]); concatenate [obs, action] in that order on the last "
             "dimension.")
class test_critic_matches_reference:
    def reference():
        ref = C.randomize(_ref_critic(3, 2, hidden=(16, 16)), seed=4)
        obs, action = _obs(7, seed=5), _obs(7, seed=6)[:, :2]
        with torch.no_grad():
            swapped = ref.net(torch.cat([action, obs], dim=-1)).squeeze(-1)
            return {"weights": C.params(ref)}, {"q": ref(obs, action).numpy(), "swapped": swapped.numpy()}

    def run(m, given):
        critic = m.Critic(3, 2, hidden=(16, 16))
        C.set_params(critic, given["weights"], "Critic(3, 2, hidden=(16, 16))")
        return C.seen(critic(_obs(7, seed=5), _obs(7, seed=6)[:, :2]).reshape(-1))

    def judge(got, given, expected):
        if C.close(got, expected["swapped"]) and not C.close(got, expected["q"]):
            C.fail("Critic's Q matches torch.cat([action, obs]): concatenate in the order [obs, action]")
        C.expect_close(got, expected["q"], "Critic(obs (7, 3), action (7, 2))", atol=1e-5)
