"""Hidden tests of exercise 3."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex03_networks import _ref_actor, _ref_critic
from autograder.registry import graded

EX = "ex03"


def _obs(n: int, dim: int, seed: int) -> torch.Tensor:
    return torch.randn(n, dim, generator=torch.Generator().manual_seed(seed))


@graded(EX, 1, "other shapes: a one-layer actor (act_dim 3) and a three-layer critic match the reference, B = 5 and 1",
        hidden=True,
        hint="Build the layers from obs_dim, act_dim and every entry of hidden: any number of hidden layers.",
        code_hint="mlp() loops over all consecutive pairs of sizes; Actor and Critic pass every entry of hidden.")
class test_other_shapes:
    LOW, HIGH = [-1.0, 0.0, -3.0], [1.0, 2.0, 0.5]
    SIZES = (5, 1)

    def reference():
        t = test_other_shapes
        actor = C.randomize(_ref_actor(4, 3, t.LOW, t.HIGH, hidden=(12,)), seed=21)
        critic = C.randomize(_ref_critic(4, 3, hidden=(8, 8, 8)), seed=22)
        with torch.no_grad():
            a = [actor(_obs(b, 4, 23)) for b in t.SIZES]
            q = [critic(_obs(b, 4, 23), _obs(b, 3, 24)) for b in t.SIZES]
        return {"actor": C.params(actor), "critic": C.params(critic)}, {"actions": a, "q": q}

    def run(m, given):
        t = test_other_shapes
        actor = m.Actor(4, 3, t.LOW, t.HIGH, hidden=(12,))
        C.set_params(actor, given["actor"], "Actor(4, 3, hidden=(12,))")
        critic = m.Critic(4, 3, hidden=(8, 8, 8))
        C.set_params(critic, given["critic"], "Critic(4, 3, hidden=(8, 8, 8))")
        with torch.no_grad():
            return {"actions": [C.seen(actor(_obs(b, 4, 23))) for b in t.SIZES],
                    "q": [C.seen(critic(_obs(b, 4, 23), _obs(b, 3, 24))) for b in t.SIZES]}

    def judge(got, given, expected):
        for k, b in enumerate(test_other_shapes.SIZES):
            C.expect_tensor(got["actions"][k], f"Actor(4, 3, hidden=(12,)) on a ({b}, 4) batch", shape=(b, 3))
            C.expect_close(got["actions"][k], expected["actions"][k], f"Actor(4, 3, hidden=(12,)) on a ({b}, 4) batch",
                           atol=1e-5)
            C.expect_tensor(got["q"][k], f"Critic(4, 3, hidden=(8, 8, 8)) on a batch of {b}", shape=(b,))
            C.expect_close(got["q"][k], expected["q"][k], f"Critic(4, 3, hidden=(8, 8, 8)) on a batch of {b}",
                           atol=1e-5)


@graded(EX, 1, "a saved actor loads into a fresh one and acts the same (its bounds travel in the state_dict)",
        hidden=True,
        hint="A checkpoint is the state_dict: the weights and the registered buffers. Loaded into an actor built with "
             "other bounds, it must bring the saved bounds along.",
        code_hint="action_scale and action_bias are registered buffers (persistent), so load_state_dict sets them.")
class test_state_dict_round_trip:
    def run(m, given):
        torch.manual_seed(3)
        saved = C.randomize(m.Actor(3, 2, [-1.0, 0.0], [3.0, 1.0], hidden=(8, 8)), seed=31)
        fresh = m.Actor(3, 2, [-5.0, -5.0], [5.0, 5.0], hidden=(8, 8))
        fresh.load_state_dict(saved.state_dict())
        with torch.no_grad():
            return {"saved": C.seen(saved(_obs(6, 3, 32))), "fresh": C.seen(fresh(_obs(6, 3, 32)))}

    def judge(got, given, expected):
        C.expect_close(got["fresh"], got["saved"], "a fresh Actor after load_state_dict(saved.state_dict()), against "
                       "the saved actor (other bounds at construction)", atol=1e-6)
