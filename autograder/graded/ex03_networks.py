"""Exercise 3: the actor and the critic, compared with ddpg_ref's (the reference's weights are copied into yours),
at batch sizes 1 and more, with symmetric and asymmetric action bounds; two questions."""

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


def _bounds_text(values) -> str:
    return "[" + ", ".join(f"{float(x):.3g}" for x in np.ravel(values)) + "]"


# ---- mlp ---------------------------------------------------------------------------------------------------------

@graded(EX, 2, "mlp(sizes) is Linear, ReLU, ..., Linear, with a small last layer",
        hint="A ReLU between two Linear layers, none after the last (the actor squashes its output itself, the "
             "critic's Q must be unbounded). Only the last layer starts small, weight and bias, so the first actions "
             "and Q-values are near 0; the hidden layers keep PyTorch's default initialisation.",
        code_hint="mlp(): one nn.Linear per pair of consecutive sizes, an nn.ReLU after all but the last; then the "
                  "in-place uniform initialiser of torch.nn.init on the last Linear's weight and on its bias.")
class test_mlp:
    def run(m, given):
        torch.manual_seed(0)
        net = m.mlp([3, 5, 4, 2])
        if not isinstance(net, nn.Module):
            return {"module": False, "type": type(net).__name__}
        linears = [x for x in net.modules() if isinstance(x, nn.Linear)]
        wide = [x for x in m.mlp([3, 7, 1], final_init=0.1).modules() if isinstance(x, nn.Linear)]

        def largest(t) -> float:
            return float(t.detach().abs().max()) if t is not None and t.numel() else 0.0

        return {
            "module": True, "layers": _layers(net),
            "first_weight": largest(linears[0].weight) if linears else 0.0,
            "last_weight": largest(linears[-1].weight) if linears else 0.0,
            "last_bias": largest(linears[-1].bias) if linears else 0.0,
            "wide_weight": largest(wide[-1].weight) if wide else 0.0,
            "out": [C.seen(net(torch.zeros(b, 3))) for b in (6, 1)],
        }

    def judge(got, given, expected):
        if not got["module"]:
            C.fail(f"mlp([3, 5, 4, 2]) returned {got['type']}; expected an nn.Sequential")
        want = "Linear(3, 5), ReLU, Linear(5, 4), ReLU, Linear(4, 2)"
        if got["layers"] != want:
            last = got["layers"].rsplit(", ", 1)[-1]
            after = (" (no activation after the last layer: the actor applies tanh itself, the critic's Q must be "
                     "unbounded)" if not last.startswith("Linear") else "")
            C.fail(f"mlp([3, 5, 4, 2]) should be {want}; got {got['layers']}{after}")
        if got["last_weight"] > 3e-3:
            C.fail(f"the last layer of mlp([3, 5, 4, 2]) has weights up to {got['last_weight']:.3g}: with the default "
                   "final_init it should start in U(-3e-3, 3e-3), so that the first outputs are near zero")
        if got["last_bias"] > 3e-3:
            C.fail(f"the last layer of mlp([3, 5, 4, 2]) has its weights in U(-3e-3, 3e-3) but biases up to "
                   f"{got['last_bias']:.3g}: the bias starts in the same small range, or the first outputs are not "
                   "near zero")
        if got["first_weight"] < 0.03:
            C.fail(f"the first layer of mlp([3, 5, 4, 2]) has weights of at most {got['first_weight']:.3g}: only the "
                   "last layer starts small; the hidden layers keep PyTorch's default initialisation (about "
                   "U(-1/sqrt(fan_in), 1/sqrt(fan_in))), or the signal shrinks layer after layer")
        if got["wide_weight"] > 0.1 or got["wide_weight"] < 0.01:
            C.fail(f"mlp([3, 7, 1], final_init=0.1): the last layer's weights should lie in U(-0.1, 0.1); their "
                   f"largest magnitude is {got['wide_weight']:.3g}: use the final_init argument")
        for b, out in zip((6, 1), got["out"]):
            C.expect_tensor(out, f"mlp([3, 5, 4, 2]) applied to a ({b}, 3) batch", shape=(b, 2))


# ---- actor -------------------------------------------------------------------------------------------------------

@graded(EX, 1, "Actor has the reference's layers (obs_dim -> hidden -> act_dim)",
        hint="The actor's network maps an observation to one pre-activation per action dimension, through every "
             "hidden size in turn. The action scale and bias are constants of the env, not weights to learn.",
        code_hint="Actor.__init__: self.net from mlp, with the sizes obs_dim, then each entry of hidden, then "
                  "act_dim; the scale and bias go in buffers, not nn.Parameter.")
class test_actor_layers:
    def reference():
        return {}, C.param_shapes(_ref_actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8)))

    def run(m, given):
        return C.param_shapes(m.Actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(16, 8)))

    def judge(got, given, expected):
        want, mine = [tuple(s) for s in expected], [tuple(s) for s in got]
        if mine != want:
            extra = ("; the action scale and bias are nn.Parameters here, so an optimiser would train them: make "
                     "them registered buffers" if len(mine) > len(want) else "")
            C.fail(f"Actor(3, 2, hidden=(16, 8)) should have parameters of shapes {want}, got {mine}{extra}")


_BOUNDS = (([-2.0], [2.0]), ([-1.0, 0.0], [3.0, 1.0]))


@graded(EX, 2, "Actor(obs) equals the reference actor's output with the same weights, at B = 6 and B = 1",
        hint="mu(s) = c * tanh(f(s)) + b, elementwise: f the network, c and b per action dimension, chosen so that "
             "tanh's -1 lands on low and +1 on high, for any bounds, symmetric or not.",
        code_hint="Actor.forward: the network, then torch.tanh, then action_scale and action_bias (in that order: "
                  "scale, then shift); derive both buffers in __init__ from low and high.")
class test_actor_matches_reference:
    SIZES = (6, 1)

    def reference():
        given, expected = [], []
        for low, high in _BOUNDS:
            ref = C.randomize(_ref_actor(3, len(low), low, high, hidden=(16, 16)), seed=1)
            given.append(C.params(ref))
            with torch.no_grad():
                expected.append([ref(_obs(b)).numpy() for b in test_actor_matches_reference.SIZES])
        return {"weights": given}, expected

    def run(m, given):
        out = []
        for (low, high), weights in zip(_BOUNDS, given["weights"]):
            actor = m.Actor(3, len(low), low, high, hidden=(16, 16))
            C.set_params(actor, weights, f"Actor(3, {len(low)}, hidden=(16, 16))")
            with torch.no_grad():
                out.append([C.seen(actor(_obs(b))) for b in test_actor_matches_reference.SIZES])
        return out

    def judge(got, given, expected):
        for (low, high), mine, want in zip(_BOUNDS, got, expected):
            for b, g, w in zip(test_actor_matches_reference.SIZES, mine, want):
                what = f"Actor with bounds low={low}, high={high} on a ({b}, 3) batch"
                C.expect_tensor(g, what, shape=(b, len(low)))
                C.expect_close(g, w, what, atol=1e-5)


_SPANS = (([-2.0], [2.0]), ([0.0], [1.0]), ([-1.0, 0.0], [3.0, 1.0]))


@graded(EX, 2, "the actor's actions span the bounds [low, high] and never leave them",
        hint="tanh reaches only (-1, 1). The action must reach [low, high] in every dimension: a scale stretches "
             "tanh's range of width 2 to the width of the bounds, a shift moves its centre 0 to the bounds' centre.",
        code_hint="Actor.__init__: action_scale and action_bias, one value per action dimension, computed from low "
                  "and high; Actor.forward applies both to the tanh output.")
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
                                 "scaled": (ref.action_scale * squashed).numpy(),
                                 "doubled": (2 * ref.action_scale * squashed + ref.action_bias).numpy(),
                                 "by_high": (torch.as_tensor(high) * squashed).numpy()})
        return {"weights": weights}, expected

    def run(m, given):
        out = []
        for (low, high), weights in zip(_SPANS, given["weights"]):
            actor = m.Actor(3, len(low), low, high, hidden=(16, 16))
            C.set_params(actor, weights, f"Actor(3, {len(low)}, hidden=(16, 16))")
            with torch.no_grad():
                actions = C.seen(actor(C.grid_batch(256, 3, seed=3)))
                scale, bias = getattr(actor, "action_scale", None), getattr(actor, "action_bias", None)
                ends = None
                if isinstance(scale, torch.Tensor) and isinstance(bias, torch.Tensor):
                    ends = C.seen(torch.stack([torch.as_tensor(bias - scale).reshape(-1),
                                               torch.as_tensor(bias + scale).reshape(-1)]))
            out.append({"actions": actions, "ends": ends})
        return out

    def judge(got, given, expected):
        for (low, high), mine_and_ends, want in zip(_SPANS, got, expected):
            mine, ends = mine_and_ends["actions"], mine_and_ends["ends"]
            C.expect_tensor(mine, f"Actor with bounds low={low}, high={high} on a (256, 3) batch",
                            shape=(256, len(low)))
            a = C.to_numpy(mine)
            lo, hi = np.asarray(low), np.asarray(high)
            span = f"actions range over {_bounds_text(a.min(axis=0))} .. {_bounds_text(a.max(axis=0))}"
            bounds = f"with bounds low={low}, high={high} the {span}"
            right = C.close(mine, want["out"])
            if right:
                continue
            if C.close(mine, want["squashed"]):
                C.fail(f"{bounds}: the tanh output in (-1, 1) is not scaled to the bounds; a stretch and a shift, "
                       "per dimension, must send -1 to low and +1 to high")
            if C.close(mine, want["scaled"]):
                C.fail(f"{bounds}: the output is scaled but not shifted: tanh's centre 0 must land on the centre of "
                       "[low, high]")
            if C.close(mine, want["doubled"]):
                C.fail(f"{bounds}: the scale is twice too large: tanh's range (-1, 1) is 2 wide, so the stretch is "
                       "the width of the bounds divided by that")
            if C.close(mine, want["by_high"]):
                C.fail(f"{bounds}: the output is tanh times high, which fits only bounds centred on 0; stretch by "
                       "the half-width of [low, high] and shift to its centre")
            if ends is not None and C.shape_of(ends) == (2, len(low)) and not C.close(ends, [low, high], atol=1e-6):
                e = C.to_numpy(ends)
                C.fail(f"{bounds}: your action_scale and action_bias send tanh = -1 to {_bounds_text(e[0])} and "
                       f"tanh = +1 to {_bounds_text(e[1])}; they should land on low = {low} and high = {high}")
            if np.any(a.min(axis=0) < lo - 1e-5) or np.any(a.max(axis=0) > hi + 1e-5):
                C.fail(f"{bounds}, outside the bounds: check where your scale and shift send tanh's -1 and +1")
            if np.any(a.min(axis=0) > lo + 0.1 * (hi - lo)) or np.any(a.max(axis=0) < hi - 0.1 * (hi - lo)):
                C.fail(f"{bounds}: with saturated weights they should come close to both bounds")
            C.expect_close(mine, want["out"], f"Actor with bounds low={low}, high={high}, saturated weights")


@graded(EX, 1, "the action scale and bias are registered buffers: in the state_dict, moved by .to(), never trained",
        hint="A registered buffer is a tensor the module owns without training it: it is saved and loaded with the "
             "state_dict and converted by .to(device or dtype), and the optimiser never sees it. A plain tensor "
             "attribute is none of that; an nn.Parameter is trained.",
        code_hint="Actor.__init__: nn.Module's method that registers a buffer, once for the name action_scale and "
                  "once for action_bias, each a float32 tensor of shape (act_dim,).")
class test_actor_scale_is_buffer:
    LOW, HIGH = [-1.0, 0.0], [3.0, 1.0]

    def run(m, given):
        actor = m.Actor(3, 2, test_actor_scale_is_buffer.LOW, test_actor_scale_is_buffer.HIGH, hidden=(8, 8))
        state = actor.state_dict()
        named = {k: C.seen(state[k]) for k in ("action_scale", "action_bias") if k in state}
        params = [name for name, _ in actor.named_parameters()]
        actor.to(torch.float64)
        moved = {k: str(getattr(actor, k).dtype) for k in ("action_scale", "action_bias")
                 if isinstance(getattr(actor, k, None), torch.Tensor)}
        return {"state_keys": sorted(state)[:20], "state": named, "params": params, "moved": moved}

    def judge(got, given, expected):
        low, high = test_actor_scale_is_buffer.LOW, test_actor_scale_is_buffer.HIGH
        trained = [p for p in got["params"] if "action" in p or "scale" in p]
        if trained:
            C.fail(f"{trained} are parameters of the actor: an optimiser would change the action bounds; make them "
                   "registered buffers")
        missing = [k for k in ("action_scale", "action_bias") if k not in got["state"]]
        if missing:
            C.fail(f"the actor's state_dict has no {missing} (its keys: {got['state_keys']}): a plain tensor "
                   "attribute (or a non-persistent buffer) is not saved with the weights nor moved by .to(); "
                   "register it as a buffer")
        for k in ("action_scale", "action_bias"):
            C.expect_tensor(got["state"][k], f"state_dict()['{k}'] of Actor(3, 2, low={low}, high={high})",
                            shape=(2,))
            if got["moved"].get(k) != "torch.float64":
                C.fail(f"after actor.to(torch.float64), self.{k} is still {got['moved'].get(k)}: it does not move "
                       "with the module, so it is not a registered buffer")


# ---- critic ------------------------------------------------------------------------------------------------------

@graded(EX, 1, "Critic(obs, action) returns Q of shape (B,), not (B, 1), at B = 5 and B = 1",
        hint="Q, rewards and terminated flags all have shape (B,) in this course, so that r + gamma * Q' and Q - y "
             "compare row with row. A (B, 1) Q next to a (B,) target broadcasts to (B, B) without an error; at B = 1 "
             "the batch dimension must survive.",
        code_hint="Critic.forward: the last Linear gives (B, 1); remove exactly that last dimension, and no other.")
class test_critic_output_shape:
    SIZES = (5, 1)

    def run(m, given):
        critic = m.Critic(3, 2, hidden=(8, 8))
        return [C.seen(critic(_obs(b), torch.zeros(b, 2))) for b in test_critic_output_shape.SIZES]

    def judge(got, given, expected):
        for b, q in zip(test_critic_output_shape.SIZES, got):
            if C.shape_of(q) == (b, 1):
                C.fail(f"Critic returned Q of shape ({b}, 1) for a batch of {b}; it must be (B,) = ({b},). A (B, 1) Q "
                       "minus a (B,) target silently broadcasts to (B, B): the last Linear's extra dimension must go")
            if b == 1 and C.shape_of(q) == ():
                C.fail("Critic returned Q of shape () for a batch of 1 (B = 1); it must be (1,): squeezing every "
                       "size-1 dimension removes the batch dimension too, when B = 1")
            C.expect_tensor(q, f"Critic(obs ({b}, 3), action ({b}, 2))", shape=(b,))


@graded(EX, 2, "Critic(obs, action) equals the reference critic's Q with the same weights",
        hint="Q(s, a) = g([s; a]): the observation and the action side by side in one input vector, obs first (the "
             "layer layout the weights are copied into), one row per transition.",
        code_hint="Critic.__init__: self.net from mlp with the sizes obs_dim + act_dim, each hidden size, 1; "
                  "Critic.forward joins obs and action on their last dimension (torch.cat) before the network.")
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
        with torch.no_grad():
            return C.seen(critic(_obs(7, seed=5), _obs(7, seed=6)[:, :2]).reshape(-1))

    def judge(got, given, expected):
        if C.close(got, expected["swapped"]) and not C.close(got, expected["q"]):
            C.fail("Critic's Q is the reference's for the input [action, obs]: the layout puts the observation first, "
                   "then the action")
        C.expect_close(got, expected["q"], "Critic(obs (7, 3), action (7, 2))", atol=1e-5)


@graded(EX, 1, "gradients flow: dQ/da through the critic (the actor learns through it) and into the actor's weights",
        hint="The actor is trained by the chain rule through the critic: the gradient of Q with respect to the "
             "action. Anything that leaves the autograd graph in forward (detach, torch.no_grad, a NumPy round trip) "
             "cuts that path, silently.",
        code_hint="Critic.forward and Actor.forward: keep every step in torch operations on the tensors you are "
                  "given; no .detach(), .numpy(), .item() or no_grad there.")
class test_gradients_flow:
    def reference():
        critic = C.randomize(_ref_critic(3, 1, hidden=(16, 16)), seed=7)
        obs, action = _obs(4, seed=8), _obs(4, seed=9)[:, :1].clone().requires_grad_(True)
        critic(obs, action).sum().backward()
        return {"weights": C.params(critic)}, {"dq_da": action.grad.numpy()}

    def run(m, given):
        critic = m.Critic(3, 1, hidden=(16, 16))
        C.set_params(critic, given["weights"], "Critic(3, 1, hidden=(16, 16))")
        action = _obs(4, seed=9)[:, :1].clone().requires_grad_(True)
        q = critic(_obs(4, seed=8), action)
        out = {"q": C.seen(q), "dq_da": None, "actor_grads": None}
        if isinstance(q, torch.Tensor) and q.requires_grad:
            q.sum().backward()
            out["dq_da"] = C.seen(action.grad)
        actor = m.Actor(3, 1, [-2.0], [2.0], hidden=(8, 8))
        a = actor(_obs(4, seed=10))
        if isinstance(a, torch.Tensor) and a.requires_grad:
            a.sum().backward()
            out["actor_grads"] = [p.grad is not None for p in actor.parameters()]
        return out

    def judge(got, given, expected):
        if got["dq_da"] is None or got["dq_da"].kind == "none":
            C.fail(f"Critic(obs, action) with an action that requires grad returned {C.describe(got['q'])} with no "
                   "gradient back to the action (requires_grad False or action.grad None): the actor could not learn "
                   "through this critic")
        C.expect_close(got["dq_da"], expected["dq_da"], "dQ/da of Critic(3, 1, hidden=(16, 16)) at 4 transitions",
                       atol=1e-5)
        if got["actor_grads"] is None:
            C.fail("Actor(obs) returned actions that carry no gradient: the actor's weights could never be trained")
        if not all(got["actor_grads"]):
            C.fail("after actor(obs).sum().backward(), some of the actor's parameters have no gradient: every layer "
                   "of self.net must take part in forward")


# ---- questions -------------------------------------------------------------------------------------------------------

@graded(EX, 1, "question: how much gradient does the actor's tanh pass back at a given action?",
        hint="tanh'(x) = 1 - tanh(x)^2. The action is not tanh(x) itself: it is tanh(x) stretched and shifted onto "
             "[low, high]. Undo that map first, to find the tanh output behind the action.",
        code_hint="question_tanh_slope(action, low, high): write u, the value of tanh behind the action, from the "
                  "three arguments, then the slope from u; test it at the middle of [low, high] (slope 1) and at a "
                  "bound (slope 0).")
class test_question_tanh_slope:
    CASES = ((0.0, -2.0, 2.0), (1.98, -2.0, 2.0), (0.9, 0.0, 1.0), (2.0, -1.0, 3.0), (-0.5, -1.0, 0.0))

    def reference():
        slopes, as_if_unit = [], []
        for a, low, high in test_question_tanh_slope.CASES:
            u = (a - (high + low) / 2) / ((high - low) / 2)
            slopes.append(float(1.0 - u**2))
            as_if_unit.append(float(1.0 - a**2))  # the action taken for tanh's output: a likely mistake
        return {}, {"slope": slopes, "as_if_unit": as_if_unit}

    def run(m, given):
        return C.answers(m, "question_tanh_slope", test_question_tanh_slope.CASES)

    def judge(got, given, expected):
        cases = zip(test_question_tanh_slope.CASES, got, expected["slope"], expected["as_if_unit"])
        for (a, low, high), mine, want, as_if_unit in cases:
            value = C.number(mine, "question_tanh_slope")
            if np.isfinite(value) and abs(value - want) <= 1e-6:
                continue
            if abs(value - as_if_unit) <= 1e-6:
                C.fail(f"question_tanh_slope({a}, {low}, {high}) = {value:.6g}: that treats the action itself as "
                       f"tanh's output, true only for bounds [-1, 1]; with [{low}, {high}] map the action back into "
                       "(-1, 1) first")
            C.fail(f"question_tanh_slope(action={a}, low={low}, high={high}) = {value:.6g}, not tanh's slope behind "
                   "that action; it should be 1 at the middle of the bounds and fall to 0 at either bound")


@graded(EX, 1, "question: how many trained numbers does mlp(sizes) hold?",
        hint="A Linear layer from n_in to n_out features holds one weight per (input, output) pair and one bias per "
             "output; ReLU holds nothing. Add the layers up.",
        code_hint="question_parameter_count(sizes): a sum over consecutive pairs of sizes; compare with "
                  "sum(p.numel() for p in mlp(sizes).parameters()).")
class test_question_parameter_count:
    CASES = (([3, 64, 64, 1],), ([4, 256, 256, 1],), ([5, 3],), ([2, 7, 1, 9],))

    def reference():
        from ddpg_ref.networks import mlp

        counts = [int(sum(p.numel() for p in mlp(sizes).parameters())) for (sizes,) in
                  test_question_parameter_count.CASES]
        weights_only = [int(sum(p.numel() for name, p in mlp(sizes).named_parameters() if name.endswith("weight")))
                        for (sizes,) in test_question_parameter_count.CASES]
        return {}, {"count": counts, "weights_only": weights_only}

    def run(m, given):
        return C.answers(m, "question_parameter_count", test_question_parameter_count.CASES)

    def judge(got, given, expected):
        cases = zip(test_question_parameter_count.CASES, got, expected["count"], expected["weights_only"])
        for (sizes,), mine, want, weights_only in cases:
            value = C.number(mine, "question_parameter_count")
            if value == want:
                continue
            if value == weights_only:
                C.fail(f"question_parameter_count({sizes}) = {value:.0f}: that counts the weights only; every Linear "
                       "layer has a bias too")
            C.fail(f"question_parameter_count({sizes}) = {value:.6g}, not the number of weights and biases in "
                   f"mlp({sizes})")
