"""Hidden tests of exercise 9."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.registry import graded

EX = "ex09"
LOW, HIGH = [-1.0, 0.0], [3.0, 1.0]


def _obs() -> torch.Tensor:
    return torch.randn(32, 4, generator=torch.Generator().manual_seed(41))


@graded(EX, 1, "FixedActor with two action dimensions and asymmetric bounds matches the reference", hidden=True,
        hint="The scale and bias are vectors, (high - low) / 2 and (high + low) / 2, one entry per action dimension.")
class test_fixed_actor_two_dims:
    def reference():
        from ddpg_ref.networks import Actor

        ref = C.randomize(Actor(4, 2, LOW, HIGH, hidden=(8, 8)), seed=42)
        with torch.no_grad():
            return {"weights": C.params(ref)}, ref(_obs())

    def run(m, given):
        actor = m.FixedActor(4, 2, LOW, HIGH, hidden=(8, 8))
        C.set_params(actor, given["weights"], "FixedActor(4, 2, hidden=(8, 8))")
        with torch.no_grad():
            return C.seen(actor(_obs()))

    def judge(got, given, expected):
        C.expect_close(got, expected, "FixedActor(4, 2, bounds [-1, 0]..[3, 1]) on a (32, 4) batch", atol=1e-5)
