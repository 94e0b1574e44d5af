"""Exercise 4: target networks, compared with ddpg_ref.soft_update / hard_update (on the grader's probe networks)."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded

EX = "ex04"


def _weights(seed: int) -> dict:
    """Weights of a (target, source) pair of probe critics with different random weights."""
    return {"target": probe_weights(ProbeCritic(3, 1, 8), seed), "source": probe_weights(ProbeCritic(3, 1, 8),
                                                                                          seed + 100)}


def _pair(weights: dict):
    """(target, source) probe critics; the target does not require grad."""
    target = loaded(ProbeCritic(3, 1, 8), weights["target"]).requires_grad_(False)
    return target, loaded(ProbeCritic(3, 1, 8), weights["source"])


@graded(EX, 3, "soft_update(target, source, tau) moves the target a fraction tau towards the source",
        hint="For each pair of parameters, in place: t.mul_(1 - tau).add_(s, alpha=tau), i.e. "
             "t <- tau * s + (1 - tau) * t.")
class test_soft_update_matches_reference:
    TAU = 0.1

    def reference():
        from ddpg_ref.targets import soft_update

        given = _weights(0)
        expected, reversed_ = _pair(given)[0], _pair(given)[0]
        source = _pair(given)[1]
        soft_update(expected, source, test_soft_update_matches_reference.TAU)
        soft_update(reversed_, source, 1 - test_soft_update_matches_reference.TAU)
        return given, {"target": C.params(expected), "reversed": C.params(reversed_)}

    def run(m, given):
        target, source = _pair(given)
        m.soft_update(target, source, test_soft_update_matches_reference.TAU)
        return {"target": C.params(target), "source": C.params(source)}

    def judge(got, given, expected):
        tau = test_soft_update_matches_reference.TAU
        if C.max_diff(got["source"], given["source"]) > 0:
            C.fail("soft_update changed the SOURCE network: only the target may change")
        target = got["target"]
        if C.max_diff(target, expected["target"]) <= 1e-6:
            return
        if C.max_diff(target, expected["reversed"]) <= 1e-6:
            C.fail(f"with tau={tau} the target moved {1 - tau:g} of the way to the source instead of {tau:g}: you "
                   "swapped tau and 1 - tau. The target must keep (1 - tau) of itself: t <- tau * s + (1 - tau) * t")
        if C.max_diff(target, given["target"]) == 0:
            C.fail("soft_update left the target unchanged: update its tensors IN PLACE (t.mul_(...).add_(...) or "
                   "t.copy_(...)); rebinding a loop variable (t = ...) changes nothing")
        if C.max_diff(target, given["source"]) <= 1e-6:
            C.fail(f"with tau={tau} the target was copied from the source: blend instead, t <- tau * s + (1 - tau) * t")
        C.fail(f"with tau={tau} the target's parameters differ from tau * source + (1 - tau) * target by up to "
               f"{C.max_diff(target, expected['target']):.3g}")


@graded(EX, 1, "soft_update with tau = 0 leaves the target alone; with tau = 1 it copies the source",
        hint="Both follow from t <- tau * s + (1 - tau) * t; no special case is needed.")
class test_soft_update_extremes:
    def reference():
        return _weights(1), None

    def run(m, given):
        target, source = _pair(given)
        m.soft_update(target, source, 0.0)
        after_zero = C.params(target)
        m.soft_update(target, source, 1.0)
        return {"zero": after_zero, "one": C.params(target)}

    def judge(got, given, expected):
        diff = C.max_diff(got["zero"], given["target"])
        if diff > 1e-7:
            C.fail(f"soft_update with tau=0 changed the target by up to {diff:.3g}; it must not move at all")
        diff = C.max_diff(got["one"], given["source"])
        if diff > 1e-6:
            C.fail(f"soft_update with tau=1 should copy the source, but they differ by up to {diff:.3g}")


@graded(EX, 2, "soft_update works in place and is not recorded by autograd",
        hint="Decorate it with @torch.no_grad() (or use `with torch.no_grad():`) and change each tensor in place, so "
             "the target keeps the same parameter objects and gets no grad_fn.")
class test_soft_update_in_place_without_grad:
    def reference():
        return _weights(2), None

    def run(m, given):
        target, source = _pair(given)
        before = [(p, p.data_ptr()) for p in target.parameters()]
        m.soft_update(target, source, 0.3)
        after = list(target.parameters())
        same = len(after) == len(before) and all(p is q and p.data_ptr() == ptr for (q, ptr), p in zip(before, after))
        return {"same": same, "after": C.params(target),
                "grad": [[name, bool(p.requires_grad), type(p.grad_fn).__name__ if p.grad_fn else None]
                         for name, p in target.named_parameters()]}

    def judge(got, given, expected):
        if not got["same"]:
            C.fail("after soft_update the target's parameters are new tensors: update the existing ones in place "
                   "(mul_, add_, copy_, lerp_), or an optimiser or another reference to them would keep the old values")
        for name, requires_grad, grad_fn in got["grad"]:
            if grad_fn is not None or requires_grad:
                C.fail(f"after soft_update the target's {name} has requires_grad={requires_grad} and grad_fn="
                       f"{grad_fn}: autograd recorded the update, so gradients could flow into the target. Run the "
                       "update under torch.no_grad()")
        if C.max_diff(got["after"], given["target"]) == 0:
            C.fail("soft_update with tau=0.3 left the target unchanged")


@graded(EX, 1, "hard_update copies every parameter and buffer of the source",
        hint="Copy the parameters and the buffers (t.copy_(s) under torch.no_grad()), or use "
             "target.load_state_dict(source.state_dict()).")
class test_hard_update:
    def reference():
        return {"target": probe_weights(ProbeActor(3, 1, [-2.0], [2.0], 8), 3),
                "source": probe_weights(ProbeActor(3, 1, [-3.0], [3.0], 8), 4)}, None

    def run(m, given):
        target = loaded(ProbeActor(3, 1, [-2.0], [2.0], 8), given["target"]).requires_grad_(False)
        source = loaded(ProbeActor(3, 1, [-3.0], [3.0], 8), given["source"])
        m.hard_update(target, source)
        return {"params": C.params(target), "buffers": [[n, C.seen(b)] for n, b in target.named_buffers()],
                "source_buffers": C.buffers(source)}

    def judge(got, given, expected):
        diff = C.max_diff(got["params"], given["source"])
        if diff > 0:
            C.fail(f"after hard_update the target's parameters differ from the source's by up to {diff:.3g}; they "
                   "must be equal")
        for (name, mine), source in zip(got["buffers"], got["source_buffers"]):
            if not C.close(mine, source, atol=0.0):
                C.fail(f"after hard_update the target's buffer {name} is {C.fmt(mine)} but the source's is "
                       f"{C.fmt(source)}: copy the buffers too (an actor's action_scale is one)")


@graded(EX, 1, "make_target(net) is an independent copy whose parameters do not require grad",
        hint="target = copy.deepcopy(net); target.requires_grad_(False); return target.")
class test_make_target:
    def reference():
        return {"net": probe_weights(ProbeCritic(3, 1, 8), 5)}, None

    def run(m, given):
        net = loaded(ProbeCritic(3, 1, 8), given["net"])
        target = m.make_target(net)
        if target is net:
            return {"itself": True}
        if not isinstance(target, torch.nn.Module):
            return {"itself": False, "module": False, "type": type(target).__name__}
        return {"itself": False, "module": True, "params": C.params(target),
                "shared": any(p.data_ptr() == q.data_ptr() for p, q in zip(target.parameters(), net.parameters())),
                "target_grad": [bool(p.requires_grad) for p in target.parameters()],
                "net_grad": [bool(p.requires_grad) for p in net.parameters()]}

    def judge(got, given, expected):
        if got["itself"]:
            C.fail("make_target returned the network itself: the target must be a separate copy")
        if not got["module"]:
            C.fail(f"make_target returned a {got['type']}; expected a copy of the network (an nn.Module)")
        if C.max_diff(got["params"], given["net"]) > 0:
            C.fail("make_target(net) should start equal to net, but their parameters differ")
        if got["shared"]:
            C.fail("make_target(net) shares its parameter tensors with net: use copy.deepcopy so the target can lag "
                   "behind")
        if any(got["target_grad"]):
            C.fail("the target's parameters still require grad: call target.requires_grad_(False)")
        if not all(got["net_grad"]):
            C.fail("make_target switched off requires_grad on the ORIGINAL network too: only the copy must be frozen")
