"""Hidden tests of exercise 4."""

from __future__ import annotations

from autograder import checks as C
from autograder.graded.ex04_target_networks import _pair, _weights
from autograder.registry import graded

EX = "ex04"


@graded(EX, 1, "twenty soft updates with tau = 0.05 follow the reference", hidden=True,
        hint="Each call blends once, in place: t <- tau * s + (1 - tau) * t.")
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
