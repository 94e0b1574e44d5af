"""Exercise 8: TD3, compared with ddpg_ref.DDPGAgent configured by with_algo(config, "td3"), on probe networks."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex07_ddpg import as_batch, bare_ref_agent, ref_batches
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded
from ddpg_ref.config import DDPGConfig, with_algo

EX = "ex08"
CONFIG = with_algo(DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=0.95, tau=0.05, batch_size=16,
                              device="cpu"), "td3")
LOW, HIGH = torch.tensor([-2.0]), torch.tensor([2.0])
NETS = ("critic_1", "critic_2", "actor", "critic_target_1", "critic_target_2", "actor_target")


def _next_obs(n: int = 8) -> torch.Tensor:
    return torch.randn(n, 3, generator=torch.Generator().manual_seed(11))


def _next_actions() -> torch.Tensor:
    return torch.rand(8, 1, generator=torch.Generator().manual_seed(4)) * 4 - 2


def _actor(weights) -> ProbeActor:
    return loaded(ProbeActor(3, 1, [-2.0], [2.0]), weights)


def _weights(seed: int) -> dict:
    return {name: probe_weights(ProbeActor() if "actor" in name else ProbeCritic(), seed + i)
            for i, name in enumerate(NETS)}


def _nets(weights: dict) -> dict:
    nets = {name: loaded(ProbeActor(3, 1, [-2.0], [2.0]) if "actor" in name else ProbeCritic(), w)
            for name, w in weights.items()}
    for name in ("critic_target_1", "critic_target_2", "actor_target"):
        nets[name].requires_grad_(False)
    return nets


def _student_agent(m, weights: dict):
    nets = _nets(weights)
    return m.TD3Agent(
        **nets, actor_optimizer=torch.optim.Adam(nets["actor"].parameters(), lr=CONFIG.actor_lr),
        critic_optimizer=torch.optim.Adam([*nets["critic_1"].parameters(), *nets["critic_2"].parameters()],
                                          lr=CONFIG.critic_lr),
        action_low=LOW.clone(), action_high=HIGH.clone(),
    )


def _ref_agent(weights: dict):
    ref = bare_ref_agent(CONFIG)
    nets = _nets(weights)
    ref.actor, ref.actor_target = nets["actor"], nets["actor_target"]
    ref.critics = [nets["critic_1"], nets["critic_2"]]
    ref.critic_targets = [nets["critic_target_1"], nets["critic_target_2"]]
    ref.actor_optimizer = torch.optim.Adam(ref.actor.parameters(), lr=CONFIG.actor_lr)
    ref.critic_optimizer = torch.optim.Adam([p for c in ref.critics for p in c.parameters()], lr=CONFIG.critic_lr)
    return ref, {"critic_1": ref.critics[0], "critic_2": ref.critics[1], "actor": ref.actor,
                 "critic_target_1": ref.critic_targets[0], "critic_target_2": ref.critic_targets[1],
                 "actor_target": ref.actor_target}


@graded(EX, 2, "target_policy_smoothing adds clipped, scaled Gaussian noise to mu'(s') and clips to the bounds",
        hint="a = actor_target(next_obs); eps = (torch.randn_like(a) * noise_std).clamp(-noise_clip, noise_clip); "
             "return (a + eps * (high - low) / 2).clamp(low, high)")
class test_smoothing_matches_reference:
    def reference():
        weights = probe_weights(ProbeActor(), 1, std=0.3)
        actor, next_obs = _actor(weights), _next_obs()
        torch.manual_seed(3)  # the same draws as the student's process makes after torch.manual_seed(3)
        with torch.no_grad():
            a = actor(next_obs)
            eps = (torch.randn_like(a) * 0.5).clamp(-0.3, 0.3)
            smoothed = (a + eps * (HIGH - LOW) / 2).clamp(LOW, HIGH)
        return {"weights": weights}, {"plain": a, "smoothed": smoothed}

    def run(m, given):
        actor = _actor(given["weights"])
        torch.manual_seed(3)
        with torch.no_grad():
            return C.seen(m.target_policy_smoothing(actor, _next_obs(), 0.5, 0.3, LOW, HIGH))

    def judge(got, given, expected):
        C.expect_tensor(got, "target_policy_smoothing on next_obs (8, 3)", shape=(8, 1))
        if C.close(got, expected["plain"], atol=1e-7):
            C.fail("target_policy_smoothing returned mu'(s') unchanged: add the clipped noise")
        values = C.to_numpy(got)
        if values.min() < -2 - 1e-6 or values.max() > 2 + 1e-6:
            C.fail(f"target_policy_smoothing returned actions up to {abs(values).max():.3g}: clip the result to "
                   "[low, high]")
        C.expect_close(got, expected["smoothed"], "target_policy_smoothing(noise_std=0.5, noise_clip=0.3) for torch "
                       "seed 3", atol=1e-5,
                       hint="Draw the noise with torch.randn_like(a) (one draw per action), clip it to +-noise_clip, "
                            "then multiply by (high - low) / 2.")


@graded(EX, 1, "the smoothing noise is clipped to +-noise_clip (in normalised units)",
        hint="Clip eps BEFORE scaling it by (high - low) / 2.")
class test_smoothing_noise_clipped:
    def reference():
        weights = probe_weights(ProbeActor(), 5, std=0.05)  # its actions are near 0, far from the bounds
        with torch.no_grad():
            return {"weights": weights}, _actor(weights)(_next_obs(256))

    def run(m, given):
        with torch.no_grad():
            return C.seen(m.target_policy_smoothing(_actor(given["weights"]), _next_obs(256), 10.0, 0.2, LOW, HIGH))

    def judge(got, given, expected):
        C.expect_tensor(got, "target_policy_smoothing on next_obs (256, 3)", shape=(256, 1))
        shift = abs(C.to_numpy(got) - C.to_numpy(expected))
        if shift.max() > 0.2 * 2 + 1e-5:
            C.fail(f"with noise_std=10 and noise_clip=0.2 the target action moved by up to {shift.max():.3g}; the "
                   "noise must be clipped to +-0.2 in normalised units, i.e. +-0.4 N*m on Pendulum")
        if shift.max() < 0.2 * 2 - 1e-3:
            C.fail(f"with noise_std=10 and noise_clip=0.2 the noise never reaches the clip (largest shift "
                   f"{shift.max():.3g}, expected 0.4): scale the clipped noise by (high - low) / 2")


@graded(EX, 2, "clipped_double_q takes the elementwise minimum of the two target critics",
        hint="torch.min(critic_target_1(next_obs, next_actions), critic_target_2(next_obs, next_actions))")
class test_clipped_double_q:
    def reference():
        w1, w2 = probe_weights(ProbeCritic(), 2), probe_weights(ProbeCritic(), 3)
        with torch.no_grad():
            a = loaded(ProbeCritic(), w1)(_next_obs(), _next_actions())
            b = loaded(ProbeCritic(), w2)(_next_obs(), _next_actions())
        return {"q1": w1, "q2": w2}, {"min": torch.min(a, b), "max": torch.max(a, b), "mean": (a + b) / 2}

    def run(m, given):
        q1, q2 = loaded(ProbeCritic(), given["q1"]), loaded(ProbeCritic(), given["q2"])
        with torch.no_grad():
            return C.seen(m.clipped_double_q(q1, q2, _next_obs(), _next_actions()))

    def judge(got, given, expected):
        C.expect_tensor(got, "clipped_double_q on a batch of 8", shape=(8,))
        if C.close(got, expected["max"]):
            C.fail("clipped_double_q took the MAXIMUM of the two critics: take the minimum, which is what counters "
                   "overestimation")
        if C.close(got, expected["mean"]):
            C.fail("clipped_double_q took the mean of the two critics: take the elementwise minimum")
        C.expect_close(got, expected["min"], "clipped_double_q(Q1', Q2', s', a')", atol=1e-6)


@graded(EX, 1, "make_td3_agent builds two independent critics, three targets and one optimiser for both critics",
        hint="Two separate Critic objects (different initial weights), make_target for each network, "
             "Adam([*critic_1.parameters(), *critic_2.parameters()], lr=config.critic_lr).")
class test_make_td3_agent:
    def run(m, given):
        agent = m.make_td3_agent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
        out = {"critics_same": agent.critic_1 is agent.critic_2,
               "critics_diff": C.max_diff(C.params(agent.critic_1), C.params(agent.critic_2)), "targets": {}}
        for net, target in (("actor", "actor_target"), ("critic_1", "critic_target_1"),
                            ("critic_2", "critic_target_2")):
            a, b = getattr(agent, net), getattr(agent, target)
            out["targets"][target] = [net, a is b or C.max_diff(C.params(a), C.params(b)) > 0
                                      or any(p.requires_grad for p in b.parameters())]
        held = {id(p) for g in agent.critic_optimizer.param_groups for p in g["params"]}
        both = {id(p) for c in (agent.critic_1, agent.critic_2) for p in c.parameters()}
        out["critic_opt"] = [held == both, len(held), len(both)]
        held = {id(p) for g in agent.actor_optimizer.param_groups for p in g["params"]}
        out["actor_opt"] = held == {id(p) for p in agent.actor.parameters()}
        return out

    def judge(got, given, expected):
        if got["critics_same"] or got["critics_diff"] == 0:
            C.fail("critic_1 and critic_2 are the same network (or start with the same weights): build two Critics, "
                   "so that their errors differ and the minimum helps")
        for target, (net, wrong) in got["targets"].items():
            if wrong:
                C.fail(f"agent.{target} must be a frozen copy of agent.{net} (make_target)")
        ok, held, both = got["critic_opt"]
        if not ok:
            C.fail(f"critic_optimizer holds {held} tensors; it should hold exactly the parameters of both critics "
                   f"({both})")
        if not got["actor_opt"]:
            C.fail("actor_optimizer should hold exactly the actor's parameters")


@graded(EX, 3, "td3_update matches the reference TD3 update over four steps (all six networks)",
        hint="Under no_grad: a' by smoothing, next_q by clipped double Q, y by td_target; one critic step on the sum "
             "of both critic losses; updates += 1; every policy_delay updates an actor step on Q1 and soft updates.")
class test_td3_update_matches_reference:
    def reference():
        weights, batches = _weights(20), ref_batches(count=4)
        ref, nets = _ref_agent(weights)
        steps = []
        for step, b in enumerate(batches, start=1):
            torch.manual_seed(100 + step)
            ref.update(as_batch(b))
            steps.append({name: C.params(net) for name, net in nets.items()})
        return {"weights": weights, "batches": batches}, steps

    def run(m, given):
        agent = _student_agent(m, given["weights"])
        out = []
        for step, b in enumerate(given["batches"], start=1):
            torch.manual_seed(100 + step)
            info = m.td3_update(agent, as_batch(b), CONFIG)
            out.append({"info": C.seen(info), **{name: C.params(getattr(agent, name)) for name in NETS}})
        return out

    def judge(got, given, expected):
        for step, (mine, want) in enumerate(zip(got, expected), start=1):
            info = mine["info"]
            if info.kind != "mapping" or "critic_loss" not in (info.keys or []):
                C.fail(f"td3_update returned {C.fmt(info)}; return {{'critic_loss': float, 'actor_loss': float}}")
            for name in NETS:
                diff = C.max_diff(mine[name], want[name])
                if diff > 1e-5:
                    C.fail(f"after update {step}, agent.{name} differs from the reference's by up to {diff:.3g}" + (
                        ": check the target (smoothing, the min of both target critics, td_target) and that one "
                        "optimiser steps on the SUM of both critic losses" if name.startswith("critic_") else
                        ": the actor and the targets move only when agent.updates % policy_delay == 0, after the "
                        "critic step, with actor_loss(critic_1(obs, actor(obs)))"))


@graded(EX, 1, "with policy_delay = 2 the actor and targets move only every second update",
        hint="agent.updates += 1 after the critic step; then `if agent.updates % config.policy_delay == 0:` "
             "actor step and soft updates.")
class test_policy_delay:
    def reference():
        return {"weights": _weights(30), "batch": ref_batches(count=1)[0]}, None

    def run(m, given):
        agent = _student_agent(m, given["weights"])
        batch = as_batch(given["batch"])
        states = []
        for _ in range(2):
            m.td3_update(agent, batch, CONFIG)
            states.append({name: C.params(getattr(agent, name)) for name in ("actor", "critic_target_1",
                                                                             "critic_1")})
        return {"states": states, "updates": C.seen(agent.updates)}

    def judge(got, given, expected):
        start, (first, second) = given["weights"], got["states"]
        if C.max_diff(first["critic_1"], start["critic_1"]) == 0:
            C.fail("after the first td3_update critic_1 has not changed: the critics learn at EVERY update")
        if C.max_diff(first["actor"], start["actor"]) > 0:
            C.fail("the actor changed at the first update: with policy_delay=2 it must wait for the second one")
        if C.max_diff(first["critic_target_1"], start["critic_target_1"]) > 0:
            C.fail("critic_target_1 changed at the first update: with policy_delay=2 the targets move with the "
                   "actor, every second update")
        if (C.max_diff(second["actor"], start["actor"]) == 0
                or C.max_diff(second["critic_target_1"], start["critic_target_1"]) == 0):
            C.fail("after the second td3_update the actor or the targets have still not moved: they update when "
                   "agent.updates % policy_delay == 0")
        if not got["updates"].is_number or got["updates"].value != 2:
            C.fail(f"after two td3_update calls agent.updates is {C.fmt(got['updates'])}; expected 2")
