"""Exercise 8: TD3, compared with ddpg_ref.DDPGAgent configured by with_algo(config, "td3")."""

from __future__ import annotations

import copy

import torch

from autograder import checks as C
from autograder.graded.ex07_ddpg import _ref_batch
from autograder.registry import graded
from ddpg_ref.agent import DDPGAgent
from ddpg_ref.config import DDPGConfig, with_algo
from ddpg_ref.networks import Actor as RefActor
from ddpg_ref.networks import Critic as RefCritic

EX = "ex08"
CONFIG = with_algo(DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=0.95, tau=0.05, batch_size=16,
                              device="cpu"), "td3")
LOW, HIGH = torch.tensor([-2.0]), torch.tensor([2.0])


def _next_obs(n: int = 8) -> torch.Tensor:
    return torch.randn(n, 3, generator=torch.Generator().manual_seed(11))


def _smoothed(actor, next_obs, std, clip, low, high, seed):
    """What target policy smoothing should give for this torch seed."""
    torch.manual_seed(seed)
    with torch.no_grad():
        a = actor(next_obs)
        eps = (torch.randn_like(a) * std).clamp(-clip, clip)
        return (a + eps * (high - low) / 2).clamp(low, high)


def _agent_like_reference(m, ref: DDPGAgent):
    actor, (c1, c2) = copy.deepcopy(ref.actor), (copy.deepcopy(c) for c in ref.critics)
    t1, t2 = (copy.deepcopy(c) for c in ref.critic_targets)
    return m.TD3Agent(
        actor=actor, critic_1=c1, critic_2=c2, actor_target=copy.deepcopy(ref.actor_target), critic_target_1=t1,
        critic_target_2=t2, actor_optimizer=torch.optim.Adam(actor.parameters(), lr=CONFIG.actor_lr),
        critic_optimizer=torch.optim.Adam([*c1.parameters(), *c2.parameters()], lr=CONFIG.critic_lr),
        action_low=LOW.clone(), action_high=HIGH.clone(),
    )


@graded(EX, 2, "target_policy_smoothing adds clipped, scaled Gaussian noise to mu'(s') and clips to the bounds",
        hint="a = actor_target(next_obs); eps = (torch.randn_like(a) * noise_std).clamp(-noise_clip, noise_clip); "
             "return (a + eps * (high - low) / 2).clamp(low, high)")
def test_smoothing_matches_reference(m):
    actor = C.randomize(RefActor(3, 1, [-2.0], [2.0], hidden=(16, 16)), seed=1, std=0.3)
    next_obs = _next_obs()
    torch.manual_seed(3)
    with torch.no_grad():
        got = m.target_policy_smoothing(actor, next_obs, 0.5, 0.3, LOW, HIGH)
    C.expect_tensor(got, "target_policy_smoothing on next_obs (8, 3)", shape=(8, 1))
    with torch.no_grad():
        plain = actor(next_obs)
    if C.close(got, plain, atol=1e-7):
        C.fail("target_policy_smoothing returned mu'(s') unchanged: add the clipped noise")
    if got.min() < -2 - 1e-6 or got.max() > 2 + 1e-6:
        C.fail(f"target_policy_smoothing returned actions up to {float(got.abs().max()):.3g}: clip the result to "
               "[low, high]")
    C.expect_close(got, _smoothed(actor, next_obs, 0.5, 0.3, LOW, HIGH, seed=3),
                   "target_policy_smoothing(noise_std=0.5, noise_clip=0.3) for torch seed 3", atol=1e-5,
                   hint="Draw the noise with torch.randn_like(a) (one draw per action), clip it to +-noise_clip, then "
                        "multiply by (high - low) / 2.")


@graded(EX, 1, "the smoothing noise is clipped to +-noise_clip (in normalised units)",
        hint="Clip eps BEFORE scaling it by (high - low) / 2.")
def test_smoothing_noise_clipped(m):
    actor = RefActor(3, 1, [-2.0], [2.0], hidden=(16, 16))  # its first actions are near 0
    next_obs = _next_obs(256)
    with torch.no_grad():
        got = m.target_policy_smoothing(actor, next_obs, 10.0, 0.2, LOW, HIGH)
        shift = (got - actor(next_obs)).abs()
    if shift.max() > 0.2 * 2 + 1e-5:
        C.fail(f"with noise_std=10 and noise_clip=0.2 the target action moved by up to {float(shift.max()):.3g}; the "
               "noise must be clipped to +-0.2 in normalised units, i.e. +-0.4 N*m on Pendulum")
    if shift.max() < 0.2 * 2 - 1e-3:
        C.fail(f"with noise_std=10 and noise_clip=0.2 the noise never reaches the clip (largest shift "
               f"{float(shift.max()):.3g}, expected 0.4): scale the clipped noise by (high - low) / 2")


@graded(EX, 2, "clipped_double_q takes the elementwise minimum of the two target critics",
        hint="torch.min(critic_target_1(next_obs, next_actions), critic_target_2(next_obs, next_actions))")
def test_clipped_double_q(m):
    q1 = C.randomize(RefCritic(3, 1, hidden=(16, 16)), seed=2)
    q2 = C.randomize(RefCritic(3, 1, hidden=(16, 16)), seed=3)
    next_obs, next_actions = _next_obs(), torch.rand(8, 1, generator=torch.Generator().manual_seed(4)) * 4 - 2
    with torch.no_grad():
        got = m.clipped_double_q(q1, q2, next_obs, next_actions)
        a, b = q1(next_obs, next_actions), q2(next_obs, next_actions)
    C.expect_tensor(got, "clipped_double_q on a batch of 8", shape=(8,))
    if C.close(got, torch.max(a, b)):
        C.fail("clipped_double_q took the MAXIMUM of the two critics: take the minimum, which is what counters "
               "overestimation")
    if C.close(got, (a + b) / 2):
        C.fail("clipped_double_q took the mean of the two critics: take the elementwise minimum")
    C.expect_close(got, torch.min(a, b), "clipped_double_q(Q1', Q2', s', a')", atol=1e-6)


@graded(EX, 1, "make_td3_agent builds two independent critics, three targets and one optimiser for both critics",
        hint="Two separate Critic objects (different initial weights), make_target for each network, "
             "Adam([*critic_1.parameters(), *critic_2.parameters()], lr=config.critic_lr).")
def test_make_td3_agent(m):
    agent = m.make_td3_agent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    if agent.critic_1 is agent.critic_2 or C.max_param_diff(agent.critic_1, agent.critic_2) == 0:
        C.fail("critic_1 and critic_2 are the same network (or start with the same weights): build two Critics, "
               "so that their errors differ and the minimum helps")
    for net, target in (("actor", "actor_target"), ("critic_1", "critic_target_1"), ("critic_2", "critic_target_2")):
        a, b = getattr(agent, net), getattr(agent, target)
        if a is b or C.max_param_diff(a, b) > 0 or any(p.requires_grad for p in b.parameters()):
            C.fail(f"agent.{target} must be a frozen copy of agent.{net} (make_target)")
    held = {id(p) for g in agent.critic_optimizer.param_groups for p in g["params"]}
    both = {id(p) for c in (agent.critic_1, agent.critic_2) for p in c.parameters()}
    if held != both:
        C.fail(f"critic_optimizer holds {len(held)} tensors; it should hold exactly the parameters of both critics "
               f"({len(both)})")
    held = {id(p) for g in agent.actor_optimizer.param_groups for p in g["params"]}
    if held != {id(p) for p in agent.actor.parameters()}:
        C.fail("actor_optimizer should hold exactly the actor's parameters")


@graded(EX, 3, "td3_update matches the reference TD3 update over four steps (all six networks)",
        hint="Under no_grad: a' by smoothing, next_q by clipped double Q, y by td_target; one critic step on the sum "
             "of both critic losses; updates += 1; every policy_delay updates an actor step on Q1 and soft updates.")
def test_td3_update_matches_reference(m):
    ref = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    agent = _agent_like_reference(m, ref)
    buffer = _ref_batch()
    pairs = (("critic_1", ref.critics[0]), ("critic_2", ref.critics[1]), ("actor", ref.actor),
             ("critic_target_1", ref.critic_targets[0]), ("critic_target_2", ref.critic_targets[1]),
             ("actor_target", ref.actor_target))
    for step in range(1, 5):
        batch = buffer.sample(CONFIG.batch_size)
        torch.manual_seed(100 + step)
        ref.update(batch)
        torch.manual_seed(100 + step)
        info = m.td3_update(agent, batch, CONFIG)
        if not isinstance(info, dict) or "critic_loss" not in info:
            C.fail(f"td3_update returned {C.fmt(info)}; return {{'critic_loss': float, 'actor_loss': float}}")
        for name, net in pairs:
            diff = C.max_param_diff(getattr(agent, name), net)
            if diff > 1e-5:
                C.fail(f"after update {step}, agent.{name} differs from the reference's by up to {diff:.3g}" + (
                    ": check the target (smoothing, the min of both target critics, td_target) and that one "
                    "optimiser steps on the SUM of both critic losses" if name.startswith("critic_") else
                    ": the actor and the targets move only when agent.updates % policy_delay == 0, after the critic "
                    "step, with actor_loss(critic_1(obs, actor(obs)))"))


@graded(EX, 1, "with policy_delay = 2 the actor and targets move only every second update",
        hint="agent.updates += 1 after the critic step; then `if agent.updates % config.policy_delay == 0:` "
             "actor step and soft updates.")
def test_policy_delay(m):
    ref = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    agent = _agent_like_reference(m, ref)
    batch = _ref_batch().sample(CONFIG.batch_size)
    actor0, target0, critic0 = (copy.deepcopy(agent.actor), copy.deepcopy(agent.critic_target_1),
                                copy.deepcopy(agent.critic_1))
    m.td3_update(agent, batch, CONFIG)
    if C.max_param_diff(agent.critic_1, critic0) == 0:
        C.fail("after the first td3_update critic_1 has not changed: the critics learn at EVERY update")
    if C.max_param_diff(agent.actor, actor0) > 0:
        C.fail("the actor changed at the first update: with policy_delay=2 it must wait for the second one")
    if C.max_param_diff(agent.critic_target_1, target0) > 0:
        C.fail("critic_target_1 changed at the first update: with policy_delay=2 the targets move with the actor, "
               "every second update")
    m.td3_update(agent, batch, CONFIG)
    if C.max_param_diff(agent.actor, actor0) == 0 or C.max_param_diff(agent.critic_target_1, target0) == 0:
        C.fail("after the second td3_update the actor or the targets have still not moved: they update when "
               "agent.updates % policy_delay == 0")
    if agent.updates != 2:
        C.fail(f"after two td3_update calls agent.updates is {agent.updates}; expected 2")
