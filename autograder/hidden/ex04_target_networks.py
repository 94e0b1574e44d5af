"""Hidden tests of exercise 4."""

from __future__ import annotations

from autograder import checks as C
from autograder.graded.ex04_target_networks import _actor_pair, _actors, _pair, _weights
from autograder.registry import graded

EX = "ex04"


@graded(EX, 1, "twenty soft updates with tau = 0.05 follow the reference", hidden=True,
        hint="Each call blends once, in place, and keeps no state of its own between calls.",
        code_hint="In soft_update: nothing may depend on how many times it was called before.")
class test_repeated_soft_updates:
    def reference():
        from ddpg_ref.targets import soft_update

        given = _weights(40)
        target, source = _pair(given)
        for _ in range(20):
            soft_update(target, source, 0.05)
        return given, C.params(target)

    def run(m, given):
        target, source = _pair(given)
        for _ in range(20):
            m.soft_update(target, source, 0.05)
        return C.params(target)

    def judge(got, given, expected):
        diff = C.max_diff(got, expected)
        if diff > 1e-5:
            C.fail(f"after 20 soft updates with tau=0.05 the target differs from the reference's by up to {diff:.3g}")


@graded(EX, 1, "soft updates with changing tau on actors, then a hard update, follow the reference", hidden=True,
        hint="tau is an argument of every call; a hard update then makes the target equal to the source.",
        code_hint="In soft_update and hard_update: use the tau you are given, and both parameters and buffers.")
class test_mixed_updates:
    TAUS = (0.001, 0.3, 0.9)

    def reference():
        from ddpg_ref.targets import hard_update, soft_update

        given = _actors(41)
        target, source = _actor_pair(given)
        steps = []
        for tau in test_mixed_updates.TAUS:
            soft_update(target, source, tau)
            steps.append(C.params(target))
        hard_update(target, source)
        return given, {"steps": steps, "hard": C.params(target) + C.buffers(target)}

    def run(m, given):
        target, source = _actor_pair(given)
        steps = []
        for tau in test_mixed_updates.TAUS:
            m.soft_update(target, source, tau)
            steps.append(C.params(target))
        m.hard_update(target, source)
        return {"steps": steps, "hard": C.params(target) + C.buffers(target)}

    def judge(got, given, expected):
        for tau, mine, want in zip(test_mixed_updates.TAUS, got["steps"], expected["steps"]):
            diff = C.max_diff(mine, want)
            if diff > 1e-5:
                C.fail(f"after the soft update with tau={tau} the target differs from the reference's by up to "
                       f"{diff:.3g}")
        diff = C.max_diff(got["hard"], expected["hard"])
        if diff > 0:
            C.fail(f"after the hard update the target differs from the source by up to {diff:.3g}")
