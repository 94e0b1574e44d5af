"""Exercise 4: target networks, compared with ddpg_ref.soft_update / hard_update."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.networks import Actor as RefActor
from ddpg_ref.networks import Critic as RefCritic
from ddpg_ref.targets import hard_update as ref_hard_update
from ddpg_ref.targets import soft_update as ref_soft_update

EX = "ex04"


def _pair(seed: int = 0):
    """(target, source): two critics with different random weights; the target does not require grad."""
    target = C.randomize(RefCritic(3, 1, hidden=(8, 8)), seed=seed).requires_grad_(False)
    source = C.randomize(RefCritic(3, 1, hidden=(8, 8)), seed=seed + 100)
    return target, source


@graded(EX, 3, "soft_update(target, source, tau) moves the target a fraction tau towards the source",
        hint="For each pair of parameters, in place: t.mul_(1 - tau).add_(s, alpha=tau), i.e. "
             "t <- tau * s + (1 - tau) * t.")
def test_soft_update_matches_reference(m):
    tau = 0.1
    target, source = _pair()
    expected, reversed_ = C.clone(target), C.clone(target)
    ref_soft_update(expected, source, tau)
    ref_soft_update(reversed_, source, 1 - tau)
    before, source_before = C.clone(target), C.clone(source)
    m.soft_update(target, source, tau)
    if C.max_param_diff(source, source_before) > 0:
        C.fail("soft_update changed the SOURCE network: only the target may change")
    if C.max_param_diff(target, expected) <= 1e-6:
        return
    if C.max_param_diff(target, reversed_) <= 1e-6:
        C.fail(f"with tau={tau} the target moved {1 - tau:g} of the way to the source instead of {tau:g}: you swapped "
               "tau and 1 - tau. The target must keep (1 - tau) of itself: t <- tau * s + (1 - tau) * t")
    if C.max_param_diff(target, before) == 0:
        C.fail("soft_update left the target unchanged: update its tensors IN PLACE (t.mul_(...).add_(...) or "
               "t.copy_(...)); rebinding a loop variable (t = ...) changes nothing")
    if C.max_param_diff(target, source) <= 1e-6:
        C.fail(f"with tau={tau} the target was copied from the source: blend instead, t <- tau * s + (1 - tau) * t")
    C.fail(f"with tau={tau} the target's parameters differ from tau * source + (1 - tau) * target by up to "
           f"{C.max_param_diff(target, expected):.3g}")


@graded(EX, 1, "soft_update with tau = 0 leaves the target alone; with tau = 1 it copies the source",
        hint="Both follow from t <- tau * s + (1 - tau) * t; no special case is needed.")
def test_soft_update_extremes(m):
    target, source = _pair(1)
    before = C.clone(target)
    m.soft_update(target, source, 0.0)
    if C.max_param_diff(target, before) > 1e-7:
        C.fail(f"soft_update with tau=0 changed the target by up to {C.max_param_diff(target, before):.3g}; it must "
               "not move at all")
    m.soft_update(target, source, 1.0)
    if C.max_param_diff(target, source) > 1e-6:
        C.fail(f"soft_update with tau=1 should copy the source, but they differ by up to "
               f"{C.max_param_diff(target, source):.3g}")


@graded(EX, 2, "soft_update works in place and is not recorded by autograd",
        hint="Decorate it with @torch.no_grad() (or use `with torch.no_grad():`) and change each tensor in place, so "
             "the target keeps the same parameter objects and gets no grad_fn.")
def test_soft_update_in_place_without_grad(m):
    target, source = _pair(2)
    before = [(p, p.data_ptr()) for p in target.parameters()]
    m.soft_update(target, source, 0.3)
    after = list(target.parameters())
    if len(after) != len(before) or any(p is not q or p.data_ptr() != ptr for (q, ptr), p in zip(before, after)):
        C.fail("after soft_update the target's parameters are new tensors: update the existing ones in place "
               "(mul_, add_, copy_, lerp_), or an optimiser or another reference to them would keep the old values")
    for name, p in target.named_parameters():
        if p.grad_fn is not None or p.requires_grad:
            C.fail(f"after soft_update the target's {name} has requires_grad={p.requires_grad} and grad_fn="
                   f"{type(p.grad_fn).__name__ if p.grad_fn else None}: autograd recorded the update, so gradients "
                   "could flow into the target. Run the update under torch.no_grad()")


@graded(EX, 1, "hard_update copies every parameter and buffer of the source",
        hint="Copy the parameters and the buffers (t.copy_(s) under torch.no_grad()), or use "
             "target.load_state_dict(source.state_dict()).")
def test_hard_update(m):
    target = C.randomize(RefActor(3, 1, [-2.0], [2.0], hidden=(8, 8)), seed=3).requires_grad_(False)
    source = C.randomize(RefActor(3, 1, [-3.0], [3.0], hidden=(8, 8)), seed=4)
    expected = C.clone(target)
    ref_hard_update(expected, source)
    m.hard_update(target, source)
    if C.max_param_diff(target, source) > 0:
        C.fail(f"after hard_update the target's parameters differ from the source's by up to "
               f"{C.max_param_diff(target, source):.3g}; they must be equal")
    for (name, t), s in zip(target.named_buffers(), source.buffers()):
        if not torch.equal(t, s):
            C.fail(f"after hard_update the target's buffer {name} is {C.fmt(t)} but the source's is {C.fmt(s)}: copy "
                   "the buffers too (an actor's action_scale is one)")


@graded(EX, 1, "make_target(net) is an independent copy whose parameters do not require grad",
        hint="target = copy.deepcopy(net); target.requires_grad_(False); return target.")
def test_make_target(m):
    net = C.randomize(RefCritic(3, 1, hidden=(8, 8)), seed=5)
    target = m.make_target(net)
    if target is net:
        C.fail("make_target returned the network itself: the target must be a separate copy")
    if C.param_shapes(target) != C.param_shapes(net) or C.max_param_diff(target, net) > 0:
        C.fail("make_target(net) should start equal to net, but their parameters differ")
    if any(p.data_ptr() == q.data_ptr() for p, q in zip(target.parameters(), net.parameters())):
        C.fail("make_target(net) shares its parameter tensors with net: use copy.deepcopy so the target can lag behind")
    if any(p.requires_grad for p in target.parameters()):
        C.fail("the target's parameters still require grad: call target.requires_grad_(False)")
    if not all(p.requires_grad for p in net.parameters()):
        C.fail("make_target switched off requires_grad on the ORIGINAL network too: only the copy must be frozen")
