"""Hidden tests of exercise 3."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex03_networks import _ref_actor, _ref_critic
from autograder.registry import graded

EX = "ex03"


def _obs(n: int, dim: int, seed: int) -> torch.Tensor:
    return torch.randn(n, dim, generator=torch.Generator().manual_seed(seed))


@graded(EX, 1, "other shapes: a one-layer actor (act_dim 3) and a three-layer critic match the reference", hidden=True,
        hint="Build the layers from obs_dim, act_dim and every entry of hidden: any number of hidden layers.")
class test_other_shapes:
    LOW, HIGH = [-1.0, 0.0, -3.0], [1.0, 2.0, 0.5]

    def reference():
        actor = C.randomize(_ref_actor(4, 3, test_other_shapes.LOW, test_other_shapes.HIGH, hidden=(12,)), seed=21)
        critic = C.randomize(_ref_critic(4, 3, hidden=(8, 8, 8)), seed=22)
        with torch.no_grad():
            a = actor(_obs(5, 4, 23))
            q = critic(_obs(5, 4, 23), _obs(5, 3, 24))
        return {"actor": C.params(actor), "critic": C.params(critic)}, {"actions": a, "q": q}

    def run(m, given):
        actor = m.Actor(4, 3, test_other_shapes.LOW, test_other_shapes.HIGH, hidden=(12,))
        C.set_params(actor, given["actor"], "Actor(4, 3, hidden=(12,))")
        critic = m.Critic(4, 3, hidden=(8, 8, 8))
        C.set_params(critic, given["critic"], "Critic(4, 3, hidden=(8, 8, 8))")
        with torch.no_grad():
            return {"actions": C.seen(actor(_obs(5, 4, 23))), "q": C.seen(critic(_obs(5, 4, 23), _obs(5, 3, 24)))}

    def judge(got, given, expected):
        C.expect_close(got["actions"], expected["actions"], "Actor(4, 3, hidden=(12,)) on a (5, 4) batch", atol=1e-5)
        C.expect_close(got["q"], expected["q"], "Critic(4, 3, hidden=(8, 8, 8)) on a batch of 5", atol=1e-5)
