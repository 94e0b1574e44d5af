"""Hidden tests of exercise 6."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.registry import graded

EX = "ex06"


def _inputs():
    g = torch.Generator().manual_seed(31)
    return torch.randn(1, generator=g), torch.ones(1), torch.randn(1, generator=g), torch.randn(1, generator=g)


@graded(EX, 1, "a batch of one, terminal, with gamma = 0.99: target and both losses match the reference", hidden=True,
        hint="Nothing may assume a batch size or a gamma; shapes stay (B,) even for B = 1.",
        code_hint="In td_target, critic_loss and actor_loss: no squeeze or indexing that would change a (1,) shape.")
class test_batch_of_one:
    def reference():
        from ddpg_ref import losses

        reward, terminated, next_q, q = _inputs()
        y = losses.td_target(reward, terminated, next_q, 0.99)
        return {}, {"y": y, "critic": losses.critic_loss(q, y), "actor": losses.actor_loss(q)}

    def run(m, given):
        reward, terminated, next_q, q = _inputs()
        y = m.td_target(reward, terminated, next_q, 0.99)
        return {"y": C.seen(y), "critic": C.seen(m.critic_loss(q, torch.as_tensor(y))), "actor": C.seen(
            m.actor_loss(q))}

    def judge(got, given, expected):
        C.expect_tensor(got["y"], "td_target of a batch of one", shape=(1,))
        C.expect_close(got["y"], expected["y"], "td_target of one terminal transition (gamma 0.99)", atol=1e-6)
        C.expect_close(got["critic"], expected["critic"], "critic_loss of a batch of one", atol=1e-6)
        C.expect_close(got["actor"], expected["actor"], "actor_loss of a batch of one", atol=1e-6)
