"""Hidden tests of exercise 9."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex09_debugging import GAMMA, _batch, _update_inputs, _update_networks, judge_update, run_update
from autograder.registry import graded

EX = "ex09"
LOW, HIGH = [-1.0, 0.0], [3.0, 1.0]


def _obs() -> torch.Tensor:
    return torch.randn(32, 4, generator=torch.Generator().manual_seed(41))


@graded(EX, 1, "FixedActor with two action dimensions and asymmetric bounds matches the reference", hidden=True,
        hint="The constants of the map from [-1, 1] onto [low, high] are vectors, one entry per action dimension.",
        code_hint="Print the shapes of the constants FixedActor.__init__ makes for two action dimensions.")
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


@graded(EX, 1, "fixed_critic_update on a batch of 1 with two action dimensions matches one reference step",
        hidden=True, hint="Nothing in the update may depend on the batch size or on the action's width.",
        code_hint="Run fixed_critic_update on a batch of one transition and print the shapes of q, y and the loss.")
class test_fixed_update_batch_of_one:
    def reference():
        from ddpg_ref.losses import critic_loss, td_target

        given = _update_inputs(1, 2, seed=30)
        critic, critic_target, actor_target = _update_networks(given)
        batch = _batch(given["batch"])
        optimizer = torch.optim.Adam(critic.parameters(), lr=1e-2)
        with torch.no_grad():
            next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))
        loss = critic_loss(critic(batch.obs, batch.actions), td_target(batch.rewards, batch.terminated, next_q, GAMMA))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return given, C.params(critic)

    def run(m, given):
        return run_update(m, given, lr=1e-2)

    def judge(got, given, expected):
        judge_update(got, given, expected, batch_size=1)
