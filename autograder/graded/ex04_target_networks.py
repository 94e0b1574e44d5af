"""Exercise 4: target networks, compared with ddpg_ref.soft_update / hard_update (on the grader's probe networks)."""

from __future__ import annotations

import math

import torch

from autograder import checks as C
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded

EX = "ex04"
BLEND = ("Each target parameter keeps part of itself and moves part of the way towards its source: tau = 0 must "
         "leave it where it is and tau = 1 must make it the source.")
IN_PLACE = ("A target network is updated, never rebuilt: its own tensors change value, outside autograd (nothing "
            "about the update is ever differentiated).")


def _weights(seed: int) -> dict:
    """Weights of a (target, source) pair of probe critics with different random weights."""
    return {"target": probe_weights(ProbeCritic(3, 1, 8), seed), "source": probe_weights(ProbeCritic(3, 1, 8),
                                                                                          seed + 100)}


def _pair(weights: dict):
    """(target, source) probe critics; the target does not require grad."""
    frozen = loaded(ProbeCritic(3, 1, 8), weights["target"]).requires_grad_(False)
    return frozen, loaded(ProbeCritic(3, 1, 8), weights["source"])


def _actors(seed: int) -> dict:
    """Weights of a (target, source) pair of probe actors; their bounds (buffers) differ too."""
    return {"target": probe_weights(ProbeActor(3, 2, [-2.0, 0.0], [2.0, 1.0], 8), seed),
            "source": probe_weights(ProbeActor(3, 2, [-3.0, -1.0], [1.0, 4.0], 8), seed + 100)}


def _actor_pair(weights: dict):
    frozen = loaded(ProbeActor(3, 2, [-2.0, 0.0], [2.0, 1.0], 8), weights["target"]).requires_grad_(False)
    return frozen, loaded(ProbeActor(3, 2, [-3.0, -1.0], [1.0, 4.0], 8), weights["source"])


def _autograd_state(net) -> list:
    return [[name, bool(p.requires_grad), type(p.grad_fn).__name__ if p.grad_fn else None]
            for name, p in net.named_parameters()]


@graded(EX, 3, "soft_update(target, source, tau) moves the target a fraction tau towards the source",
        hint=BLEND,
        code_hint="In soft_update: write the new target value as a weighted sum of the two parameters and check it "
                  "by hand at tau = 0 and tau = 1; then look at how that value gets into the target's tensor.")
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
                   "swapped tau and 1 - tau. A small tau must mean a target that moves little")
        if C.max_diff(target, given["target"]) == 0:
            C.fail("soft_update left the target unchanged: the new values never reached the target's own tensors "
                   "(assigning to a loop variable only rebinds the name)")
        if C.max_diff(target, given["source"]) <= 1e-6:
            C.fail(f"with tau={tau} the target was copied from the source: it should have moved only {tau:g} of the "
                   "way")
        C.fail(f"with tau={tau} the target's parameters differ from the reference's soft update by up to "
               f"{C.max_diff(target, expected['target']):.3g}")


@graded(EX, 1, "soft_update with tau = 0 leaves the target alone; with tau = 1 it copies the source",
        hint="Both follow from the one weighted average with no special case: check yours at the two ends.",
        code_hint="In soft_update: put tau = 0 and then tau = 1 into your formula and see what each gives.")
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
        hint=IN_PLACE,
        code_hint="In soft_update: PyTorch's in-place methods end in an underscore, and autograd can be switched "
                  "off for a block of code or a whole function. Is your update inside such a region?")
class test_soft_update_in_place_without_grad:
    def reference():
        return _weights(2), None

    def run(m, given):
        target, source = _pair(given)
        before = [(p, p.data_ptr()) for p in target.parameters()]
        m.soft_update(target, source, 0.3)
        after = list(target.parameters())
        same = len(after) == len(before) and all(p is q and p.data_ptr() == ptr for (q, ptr), p in zip(before, after))
        return {"same": same, "after": C.params(target), "grad": _autograd_state(target),
                "source_grad": [bool(p.requires_grad) for p in source.parameters()]}

    def judge(got, given, expected):
        if not got["same"]:
            C.fail("after soft_update the target's parameters are new tensors: the existing ones must change in "
                   "place, or an optimiser or another reference to them would keep the old values")
        for name, requires_grad, grad_fn in got["grad"]:
            if grad_fn is not None or requires_grad:
                C.fail(f"after soft_update the target's {name} has requires_grad={requires_grad} and grad_fn="
                       f"{grad_fn}: autograd recorded the update (the source requires grad), so gradients could "
                       "flow into the target")
        if not all(got["source_grad"]):
            C.fail("soft_update switched off requires_grad on the SOURCE network: it is the one being trained")
        if C.max_diff(got["after"], given["target"]) == 0:
            C.fail("soft_update with tau=0.3 left the target unchanged")


@graded(EX, 1, "soft_update blends an actor's parameters and copies its buffers (action_scale, action_bias)",
        hint="Buffers are not learnt: a target actor must use the same action bounds as its source.",
        code_hint="In soft_update: a module's parameters() and its buffers() are two different lists; which of "
                  "them does your code go through?")
class test_soft_update_copies_buffers:
    TAU = 0.25

    def reference():
        from ddpg_ref.targets import soft_update

        given = _actors(6)
        target, source = _actor_pair(given)
        soft_update(target, source, test_soft_update_copies_buffers.TAU)
        return given, {"params": C.params(target), "buffers": C.buffers(source)}

    def run(m, given):
        target, source = _actor_pair(given)
        m.soft_update(target, source, test_soft_update_copies_buffers.TAU)
        return {"params": C.params(target), "buffers": [[n, C.seen(b)] for n, b in target.named_buffers()]}

    def judge(got, given, expected):
        diff = C.max_diff(got["params"], expected["params"])
        if diff > 1e-6:
            C.fail(f"soft_update(tau={test_soft_update_copies_buffers.TAU}) on two actors (act_dim=2): their "
                   f"parameters differ from the reference's by up to {diff:.3g}")
        for (name, mine), want in zip(got["buffers"], expected["buffers"]):
            if not C.close(mine, want, atol=0.0):
                C.fail(f"after soft_update the target actor's buffer {name} is {C.fmt(mine)} but the source's is "
                       f"{C.fmt(want)}: the buffers were not copied")


@graded(EX, 1, "hard_update copies every parameter and buffer of the source, in place",
        hint="A hard update is the soft update with tau = 1: everything the target holds becomes the source's, in "
             "the target's own tensors.",
        code_hint="In hard_update: go through both the parameters and the buffers (or the whole state of the "
                  "module), and copy into the existing tensors.")
class test_hard_update:
    def reference():
        return {"target": probe_weights(ProbeActor(3, 1, [-2.0], [2.0], 8), 3),
                "source": probe_weights(ProbeActor(3, 1, [-3.0], [3.0], 8), 4)}, None

    def run(m, given):
        target = loaded(ProbeActor(3, 1, [-2.0], [2.0], 8), given["target"]).requires_grad_(False)
        source = loaded(ProbeActor(3, 1, [-3.0], [3.0], 8), given["source"])
        before = [p.data_ptr() for p in target.parameters()]
        m.hard_update(target, source)
        return {"params": C.params(target), "buffers": [[n, C.seen(b)] for n, b in target.named_buffers()],
                "source_buffers": C.buffers(source), "same": before == [p.data_ptr() for p in target.parameters()],
                "grad": _autograd_state(target)}

    def judge(got, given, expected):
        diff = C.max_diff(got["params"], given["source"])
        if diff > 0:
            C.fail(f"after hard_update the target's parameters differ from the source's by up to {diff:.3g}; they "
                   "must be equal")
        for (name, mine), source in zip(got["buffers"], got["source_buffers"]):
            if not C.close(mine, source, atol=0.0):
                C.fail(f"after hard_update the target's buffer {name} is {C.fmt(mine)} but the source's is "
                       f"{C.fmt(source)}: the buffers were not copied (an actor's action_scale is one)")
        if not got["same"]:
            C.fail("after hard_update the target's parameters are new tensors: copy into the existing ones")
        for name, requires_grad, grad_fn in got["grad"]:
            if grad_fn is not None or requires_grad:
                C.fail(f"after hard_update the target's {name} has requires_grad={requires_grad} and grad_fn="
                       f"{grad_fn}: the copy was recorded by autograd, or the target was unfrozen")


@graded(EX, 1, "make_target(net) is an independent copy whose parameters do not require grad",
        hint="A target starts equal to its network and then lives its own life: nothing done to one may change the "
             "other, and only the network is trained.",
        code_hint="In make_target: does your copy hold its own tensors (parameters AND buffers), or the same ones "
                  "as net? Which of the two modules did you freeze?")
class test_make_target:
    def reference():
        return {"net": probe_weights(ProbeActor(3, 2, [-1.0, 0.0], [3.0, 2.0], 8), 5)}, None

    def run(m, given):
        net = loaded(ProbeActor(3, 2, [-1.0, 0.0], [3.0, 2.0], 8), given["net"])
        buffers_before = C.buffers(net)
        target = m.make_target(net)
        if target is net:
            return {"itself": True}
        if not isinstance(target, torch.nn.Module):
            return {"itself": False, "module": False, "type": type(target).__name__}
        out = {"itself": False, "module": True, "type": type(target).__name__, "params": C.params(target),
               "buffers": C.buffers(target), "buffers_before": buffers_before,
               "keys": sorted(target.state_dict()), "net_keys": sorted(net.state_dict()),
               "target_grad": [bool(p.requires_grad) for p in target.parameters()],
               "net_grad": [bool(p.requires_grad) for p in net.parameters()]}
        target_before = C.params(target) + C.buffers(target)
        with torch.no_grad():  # the network trains on: its target must not follow by itself
            for t in [*net.parameters(), *net.buffers()]:
                t.add_(1.0)
        out["moved_with_net"] = C.max_diff(C.params(target) + C.buffers(target), target_before) > 0
        obs = torch.zeros(4, 3)
        out["outputs"] = C.seen(target(obs))
        return out

    def judge(got, given, expected):
        if got["itself"]:
            C.fail("make_target returned the network itself: the target must be a separate copy")
        if not got["module"]:
            C.fail(f"make_target returned a {got['type']}; expected a copy of the network (an nn.Module)")
        if got["type"] != "ProbeActor" or got["keys"] != got["net_keys"]:
            C.fail(f"make_target(net) returned a {got['type']} with state {got['keys']}; expected the same kind of "
                   f"module as net, with the same state {got['net_keys']}")
        if C.max_diff(got["params"], given["net"]) > 0 or C.max_diff(got["buffers"], got["buffers_before"]) > 0:
            C.fail("make_target(net) should start equal to net (parameters and buffers), but they differ")
        if got["moved_with_net"]:
            C.fail("after make_target(net), changing net's tensors changed the target's too: they share tensors, so "
                   "the target could never lag behind. The copy must hold tensors of its own")
        if any(got["target_grad"]):
            C.fail("the target's parameters still require grad: a target is never trained")
        if not all(got["net_grad"]):
            C.fail("make_target switched off requires_grad on the ORIGINAL network too: only the copy must be frozen")
        C.expect_tensor(got["outputs"], "the target's output on a (4, 3) batch", shape=(4, 2))


# ---- the questions ---------------------------------------------------------------------------------------------------

TAUS = (0.001, 0.005, 0.05, 0.5)


@graded(EX, 1, "question_half_life(tau): soft updates until the target has covered half the way",
        hint="Each soft update shrinks the remaining distance to a fixed source by the same factor: the approach is "
             "geometric, not linear.",
        code_hint="In question_half_life: write the remaining distance after n updates as a power of one factor, "
                  "set it to one half, and solve for n with logarithms.")
class test_question_half_life:
    def reference():
        return {}, [math.log(0.5) / math.log(1 - tau) for tau in TAUS]

    def run(m, given):
        return C.answers(m, "question_half_life", [(tau,) for tau in TAUS])

    def judge(got, given, expected):
        for tau, mine, want in zip(TAUS, got, expected):
            value = C.number(mine, f"question_half_life({tau})")
            if math.isclose(value, want, rel_tol=1e-4) or value == math.ceil(want):
                continue
            if math.isclose(value, 1 / tau, rel_tol=1e-3):
                C.fail(f"question_half_life({tau}) returned {value:.6g} = 1/tau: that is the time constant, after "
                       "which the target has covered about 63% of the way, not half of it")
            if math.isclose(value, 0.5 / tau, rel_tol=1e-3):
                C.fail(f"question_half_life({tau}) returned {value:.6g} = 1/(2 tau): that is where a target moving "
                       "at constant speed would be halfway; each soft update moves it a fraction of what REMAINS")
            C.fail(f"question_half_life({tau}) returned {value:.6g}; that is not the number of soft updates after "
                   "which a target started at 0 has covered half the way to a source fixed at 1")


@graded(EX, 1, "question_lag(tau): how many updates a target trails a steadily moving source",
        hint="A target is an exponential moving average of its source: tau sets its time scale.",
        code_hint="In question_lag: write one soft update with theta_t = v t and theta'_t = v (t - L) on both sides, "
                  "and solve for L.")
class test_question_lag:
    def reference():
        return {}, [(1 - tau) / tau for tau in TAUS]

    def run(m, given):
        return C.answers(m, "question_lag", [(tau,) for tau in TAUS])

    def judge(got, given, expected):
        for tau, mine, want in zip(TAUS, got, expected):
            value = C.number(mine, f"question_lag({tau})")
            if abs(value - want) <= 1.0 + 1e-6:  # L or 1/tau: the same time scale
                continue
            if math.isclose(value, tau, rel_tol=1e-3) or math.isclose(value, 1 - tau, rel_tol=1e-3):
                C.fail(f"question_lag({tau}) returned {value:.6g}: a weight of the update, not a number of updates. "
                       "The smaller tau, the longer the lag")
            C.fail(f"question_lag({tau}) returned {value:.6g}; a target with this tau trails a steadily moving "
                   "source by a different number of updates")
