"""Exercise 8: TD3, compared with ddpg_ref.DDPGAgent configured by with_algo(config, "td3"), on probe networks.

The update is compared with the reference's with smoothing off (no random numbers involved) and on (the same torch
seed before each update); a wrong update is matched against the reference's update with each classic mistake
injected (computed in reference()), and told which one reproduces its numbers. Target policy smoothing is checked by
its behaviour (the shifts it can make, their spread), not by the order of its random draws.
"""

from __future__ import annotations

import numpy as np
import torch

from autograder import checks as C
from autograder.graded.ex07_ddpg import as_batch, holding, ref_batches
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded
from ddpg_ref.config import DDPGConfig, with_algo

EX = "ex08"
CONFIG = with_algo(DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=0.95, tau=0.05, batch_size=16,
                              device="cpu"), "td3")
LOW, HIGH = torch.tensor([-2.0]), torch.tensor([2.0])
NETS = ("critic_1", "critic_2", "actor", "critic_target_1", "critic_target_2", "actor_target")
SMOOTHING = CONFIG.replace(target_noise_clip=0.3)  # a clip that binds often enough to be seen in four updates
LOOP = with_algo(DDPGConfig(hidden=(16, 16), batch_size=32, buffer_size=1000, learning_starts=100, device="cpu"),
                 "td3")
LOOP_STEPS = 130


def _next_obs(n: int = 8, seed: int = 11) -> torch.Tensor:
    return torch.randn(n, 3, generator=torch.Generator().manual_seed(seed))


def _next_actions(n: int = 8) -> torch.Tensor:
    return torch.rand(n, 1, generator=torch.Generator().manual_seed(4)) * 4 - 2


def _actor(weights, low=(-2.0,), high=(2.0,)) -> ProbeActor:
    return loaded(ProbeActor(3, len(low), low, high), weights)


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


def _ref_agent(weights: dict, config: DDPGConfig = CONFIG):
    nets = _nets(weights)
    ref = holding(config, nets["actor"], [nets["critic_1"], nets["critic_2"]], nets["actor_target"],
                  [nets["critic_target_1"], nets["critic_target_2"]])  # fmt: skip
    return ref, {"critic_1": ref.critics[0], "critic_2": ref.critics[1], "actor": ref.actor,
                 "critic_target_1": ref.critic_targets[0], "critic_target_2": ref.critic_targets[1],
                 "actor_target": ref.actor_target}


# ---- target policy smoothing, by its behaviour ---------------------------------------------------------------------

SMOOTH_LOW, SMOOTH_HIGH = [-1.0, 0.0], [3.0, 2.0]  # two action dimensions, asymmetric bounds: scales 2 and 1


@graded(EX, 2, "target_policy_smoothing adds zero-mean Gaussian noise of the right spread to mu'(s'), in bounds",
        hint="Smoothing evaluates the target at a perturbed action: mu'(s') plus Gaussian noise whose std is "
             "noise_std in normalised units (a fraction of (high - low) / 2), and the result stays inside the bounds.",
        code_hint="With noise_std = 0 the result must be mu'(s') itself; the noise is one standard normal per action "
                  "element, times noise_std, times the half-range of that dimension.")
class test_smoothing_matches_reference:
    def reference():
        weights = probe_weights(ProbeActor(3, 2, SMOOTH_LOW, SMOOTH_HIGH), 1, std=0.05)
        with torch.no_grad():
            plain = _actor(weights, SMOOTH_LOW, SMOOTH_HIGH)(_next_obs(2000))
            one = _actor(weights, SMOOTH_LOW, SMOOTH_HIGH)(_next_obs(1))
        return {"weights": weights}, {"plain": plain, "one": one}

    def run(m, given):
        actor = _actor(given["weights"], SMOOTH_LOW, SMOOTH_HIGH)
        low, high = torch.tensor(SMOOTH_LOW), torch.tensor(SMOOTH_HIGH)
        torch.manual_seed(3)
        with torch.no_grad():
            return {"zero": C.seen(m.target_policy_smoothing(actor, _next_obs(1), 0.0, 0.5, low, high)),
                    "spread": C.seen(m.target_policy_smoothing(actor, _next_obs(2000), 0.2, 10.0, low, high)),
                    "bounds": C.seen(m.target_policy_smoothing(actor, _next_obs(2000), 3.0, 10.0, low, high))}

    def judge(got, given, expected):
        C.expect_tensor(got["zero"], "target_policy_smoothing on next_obs (1, 3), act_dim 2", shape=(1, 2))
        C.expect_close(got["zero"], expected["one"], "target_policy_smoothing with noise_std = 0", atol=1e-6,
                       hint="Without noise, the smoothed target action is mu'(s') itself.")
        C.expect_tensor(got["spread"], "target_policy_smoothing on next_obs (2000, 3)", shape=(2000, 2))
        shift = C.to_numpy(got["spread"]) - C.to_numpy(expected["plain"])
        if np.abs(shift).max() < 1e-7:
            C.fail("target_policy_smoothing returned mu'(s') unchanged with noise_std = 0.2: add the noise")
        scale = (np.array(SMOOTH_HIGH) - np.array(SMOOTH_LOW)) / 2
        std, mean = (shift / scale).std(axis=0), (shift / scale).mean(axis=0)
        if np.any(np.abs(mean) > 0.03):
            C.fail(f"with noise_std = 0.2 the target actions moved on average by {C.fmt(mean)} (in units of the "
                   "half-range): the noise must have mean 0")
        if np.any(np.abs(std - 0.2) > 0.02):
            unscaled = np.abs(shift.std(axis=0) - 0.2).max() < 0.02
            C.fail(f"with noise_std = 0.2 and bounds {SMOOTH_LOW} to {SMOOTH_HIGH} the shifts, divided by each "
                   f"dimension's half-range (2 and 1), have std {C.fmt(std)}; expected 0.2 in both" + (
                       ": the noise was not scaled by (high - low) / 2 (noise_std is in normalised units)"
                       if unscaled else ""))
        values = C.to_numpy(got["bounds"])
        if np.any(values < np.array(SMOOTH_LOW) - 1e-6) or np.any(values > np.array(SMOOTH_HIGH) + 1e-6):
            C.fail(f"with noise_std = 3 the smoothed actions reach {C.fmt(values.min(axis=0))} to "
                   f"{C.fmt(values.max(axis=0))}, outside the bounds {SMOOTH_LOW} to {SMOOTH_HIGH}: clip the result "
                   "to [low, high], per dimension")


@graded(EX, 1, "the smoothing noise is clipped to +-noise_clip (in normalised units)",
        hint="noise_clip bounds the noise in normalised units, like noise_std: at most noise_clip times the "
             "half-range (high - low) / 2 of each dimension, so the clip applies to the noise before it is scaled.",
        code_hint="With a huge noise_std every noise value saturates at the clip: each shift is then exactly "
                  "+-noise_clip times that dimension's half-range.")
class test_smoothing_noise_clipped:
    def reference():
        weights = probe_weights(ProbeActor(3, 2, SMOOTH_LOW, SMOOTH_HIGH), 5, std=0.05)  # actions near the middle
        with torch.no_grad():
            return {"weights": weights}, _actor(weights, SMOOTH_LOW, SMOOTH_HIGH)(_next_obs(256))

    def run(m, given):
        low, high = torch.tensor(SMOOTH_LOW), torch.tensor(SMOOTH_HIGH)
        with torch.no_grad():
            return C.seen(m.target_policy_smoothing(_actor(given["weights"], SMOOTH_LOW, SMOOTH_HIGH), _next_obs(256),
                                                    1000.0, 0.3, low, high))

    def judge(got, given, expected):
        C.expect_tensor(got, "target_policy_smoothing on next_obs (256, 3)", shape=(256, 2))
        shift = np.abs(C.to_numpy(got) - C.to_numpy(expected))
        scale = (np.array(SMOOTH_HIGH) - np.array(SMOOTH_LOW)) / 2
        want = 0.3 * scale
        if np.any(shift.max(axis=0) > want + 1e-4):
            C.fail(f"with noise_std = 1000 and noise_clip = 0.3 the target actions moved by up to "
                   f"{C.fmt(shift.max(axis=0))} per dimension; the noise must be clipped to +-0.3 in normalised "
                   f"units, i.e. shifts of at most {C.fmt(want)} for half-ranges {C.fmt(scale)}")
        if np.allclose(shift, 0.3, atol=1e-4):
            C.fail(f"with noise_clip = 0.3 every shift is 0.3, whatever the dimension's half-range {C.fmt(scale)}: the "
                   "noise was clipped after it was scaled (or never scaled); clip it in normalised units, then scale")
        if not np.allclose(shift, want, atol=1e-4):
            C.fail(f"with noise_std = 1000 and noise_clip = 0.3 each shift should be exactly {C.fmt(want)} (the noise "
                   f"saturates at the clip, then is scaled); got shifts from {C.fmt(shift.min(axis=0))} to "
                   f"{C.fmt(shift.max(axis=0))}")


# ---- clipped double Q ----------------------------------------------------------------------------------------------

@graded(EX, 2, "clipped_double_q takes the elementwise minimum of the two target critics",
        hint="Two critics with independent errors are unlikely to overestimate the same action: the target keeps, "
             "for each transition, the SMALLER of the two estimates.",
        code_hint="Evaluate both target critics on (s', a') and combine them elementwise, row by row (B,).")
class test_clipped_double_q:
    def reference():
        w1, w2 = probe_weights(ProbeCritic(), 4), probe_weights(ProbeCritic(), 5)  # 4 rows each way
        with torch.no_grad():
            a = loaded(ProbeCritic(), w1)(_next_obs(), _next_actions())
            b = loaded(ProbeCritic(), w2)(_next_obs(), _next_actions())
        assert (a > b).any() and (b > a).any(), "the critics must disagree both ways"
        return {"q1": w1, "q2": w2}, {"min": torch.min(a, b), "max": torch.max(a, b), "mean": (a + b) / 2, "q1": a,
                                      "q2": b}

    def run(m, given):
        q1, q2 = loaded(ProbeCritic(), given["q1"]), loaded(ProbeCritic(), given["q2"])
        with torch.no_grad():
            return {"batch": C.seen(m.clipped_double_q(q1, q2, _next_obs(), _next_actions())),
                    "one": C.seen(m.clipped_double_q(q1, q2, _next_obs()[:1], _next_actions()[:1]))}

    def judge(got, given, expected):
        C.expect_tensor(got["one"], "clipped_double_q on a batch of 1", shape=(1,))
        mine = got["batch"]
        C.expect_tensor(mine, "clipped_double_q on a batch of 8", shape=(8,))
        if C.close(mine, expected["max"]):
            C.fail("clipped_double_q took the MAXIMUM of the two critics: that keeps the optimistic estimate, the "
                   "one the actor would exploit")
        if C.close(mine, expected["mean"]):
            C.fail("clipped_double_q took the mean of the two critics: the mean still carries half of an "
                   "overestimate; the target keeps the smaller of the two, row by row")
        for which in ("q1", "q2"):
            if C.close(mine, expected[which]):
                C.fail(f"clipped_double_q returned only {'the first' if which == 'q1' else 'the second'} critic's "
                       "values, though the other is smaller on some rows: compare the two on every row")
        C.expect_close(mine, expected["min"], "clipped_double_q(Q1', Q2', s', a')", atol=1e-6)
        C.expect_close(got["one"], expected["min"][:1], "clipped_double_q on the first row alone", atol=1e-6)


@graded(EX, 1, "make_td3_agent builds two independent critics, three targets and one optimiser for both critics",
        hint="TD3 keeps two critics with their own initial weights (identical critics would make the minimum "
             "useless), a frozen target copy of each network, and one optimiser that steps both critics on the sum "
             "of their losses.",
        code_hint="Two separate Critic objects, make_target for each of the three networks, and a critic optimiser "
                  "holding exactly the parameters of both critics.")
class test_make_td3_agent:
    def run(m, given):
        config = CONFIG.replace(critic_weight_decay=0.01)
        agent = m.make_td3_agent(3, 2, [-1.0, 0.0], [3.0, 2.0], config, seed=0)
        again = m.make_td3_agent(3, 2, [-1.0, 0.0], [3.0, 2.0], config, seed=0)
        out = {"critics_same": agent.critic_1 is agent.critic_2,
               "critics_diff": C.max_diff(C.params(agent.critic_1), C.params(agent.critic_2)), "targets": {}}
        for net, target in (("actor", "actor_target"), ("critic_1", "critic_target_1"),
                            ("critic_2", "critic_target_2")):
            a, b = getattr(agent, net), getattr(agent, target)
            out["targets"][target] = [net, a is b or C.max_diff(C.params(a), C.params(b)) > 0
                                      or any(p.requires_grad for p in b.parameters())]
        held = {id(p) for g in agent.critic_optimizer.param_groups for p in g["params"]}
        both = {id(p) for c in (agent.critic_1, agent.critic_2) for p in c.parameters()}
        out["critic_opt"] = [held == both, len(held), len(both),
                             [float(g["lr"]) for g in agent.critic_optimizer.param_groups],
                             [float(g.get("weight_decay", 0.0)) for g in agent.critic_optimizer.param_groups]]
        held = {id(p) for g in agent.actor_optimizer.param_groups for p in g["params"]}
        out["actor_opt"] = [held == {id(p) for p in agent.actor.parameters()},
                            [float(g["lr"]) for g in agent.actor_optimizer.param_groups]]
        out["same_seed"] = max(C.max_diff(C.params(getattr(agent, n)), C.params(getattr(again, n)))
                               for n in ("actor", "critic_1", "critic_2"))
        out["bounds"] = [C.seen(agent.action_low), C.seen(agent.action_high)]
        return out

    def judge(got, given, expected):
        if got["critics_same"] or got["critics_diff"] == 0:
            C.fail("critic_1 and critic_2 are the same network (or start with the same weights): build two Critics, "
                   "so that their errors differ and the minimum helps")
        for target, (net, wrong) in got["targets"].items():
            if wrong:
                C.fail(f"agent.{target} must be a frozen copy of agent.{net} (make_target)")
        ok, held, both, lrs, decay = got["critic_opt"]
        if not ok:
            C.fail(f"critic_optimizer holds {held} tensors; it should hold exactly the parameters of both critics "
                   f"({both})")
        if any(abs(x - CONFIG.critic_lr) > 1e-12 for x in lrs) or any(abs(d - 0.01) > 1e-12 for d in decay):
            C.fail(f"critic_optimizer has lr {lrs[0]} and weight_decay {decay[0]}; expected config.critic_lr = "
                   f"{CONFIG.critic_lr} and config.critic_weight_decay = 0.01")
        if not got["actor_opt"][0]:
            C.fail("actor_optimizer should hold exactly the actor's parameters")
        if any(abs(x - CONFIG.actor_lr) > 1e-12 for x in got["actor_opt"][1]):
            C.fail(f"actor_optimizer has lr {got['actor_opt'][1][0]}; expected config.actor_lr = {CONFIG.actor_lr}")
        if got["same_seed"] > 0:
            C.fail("make_td3_agent(..., seed=0) twice gave different initial weights: seed torch before building")
        for which, value in zip(("action_low", "action_high"), got["bounds"]):
            C.expect_tensor(value, f"agent.{which}", shape=(2,))


# ---- the update, and what each classic mistake does to it ----------------------------------------------------------

TD3_MISTAKES = {
    "max": "the target bootstraps from the MAXIMUM of the two target critics: clipped double Q keeps the smaller",
    "q1_only": "the target bootstraps from the first target critic only: clipped double Q keeps the smaller of Q1' "
               "and Q2'",
    "mean": "the target bootstraps from the mean of the two target critics: clipped double Q keeps the smaller",
    "no_smoothing": "the target was computed without target policy smoothing: a' is mu'(s') plus clipped noise",
    "unclipped_noise": "the smoothing noise was not clipped to +-target_noise_clip",
    "clip_after_scale": "the smoothing noise was clipped after it was scaled: target_noise_clip is in normalised "
                        "units, like target_policy_noise",
    "online_target": "the target was computed from the ONLINE actor and critics: it bootstraps from the target "
                     "networks",
    "targets_every_step": "the target networks moved at every update: in TD3 the targets move with the actor, only "
                          "every policy_delay updates",
    "critic_targets_every_step": "the critic targets moved at every update: in TD3 all three targets move with the "
                                 "actor, only every policy_delay updates",
    "no_delay": "the actor and the targets moved at every update: they wait policy_delay critic updates",
    "delay_phase": "the actor moved at the first update: it moves when the count of critic updates done (this one "
                   "included) is a multiple of policy_delay",
    "actor_on_min": "the actor climbed the minimum of the two critics: the actor follows Q1 alone",
    "one_critic_loss": "only critic_1 learned: one critic step on the SUM of both critics' losses",
}


def run_td3_updates(m, given: dict, config: DDPGConfig) -> list[dict]:
    agent = _student_agent(m, given["weights"])
    out = []
    for b, torch_seed in zip(given["batches"], given["seeds"]):
        torch.manual_seed(torch_seed)
        info = m.td3_update(agent, as_batch(b), config)
        out.append({"info": C.seen(info), **{name: C.params(getattr(agent, name)) for name in NETS}})
    return out


def judge_td3(got: list[dict], expected: dict, what: str, smoothing_note: str = "") -> None:
    for mine in got:
        info = mine["info"]
        if info.kind != "mapping" or "critic_loss" not in (info.keys or []):
            C.fail(f"td3_update returned {C.fmt(info)}; return {{'critic_loss': float, 'actor_loss': float}}")
    for step, (mine, want) in enumerate(zip(got, expected["steps"]), start=1):
        diffs = {name: C.max_diff(mine[name], want[name]) for name in NETS}
        if max(diffs.values()) <= 1e-5:
            continue
        for name, theirs in expected["variants"].items():
            if all(C.max_diff(got[-1][k], theirs[-1][k]) <= 1e-5 for k in NETS):  # (the last update is kept)
                C.fail(f"{what}: after update {step} your networks differ from the reference's, and they are exactly "
                       f"what this mistake gives: {TD3_MISTAKES[name]}")
        first = next(name for name in NETS if diffs[name] > 1e-5)
        C.fail(f"{what}: after update {step} agent.{first} differs from the reference's by up to {diffs[first]:.3g}; "
               "none of the usual mistakes (min, smoothing, delay, which targets wait, the loss sum) gives these "
               "numbers" + smoothing_note)


@graded(EX, 3, "td3_update matches the reference TD3 update over four steps (smoothing off: no random numbers)",
        hint="TD3's update is DDPG's with three changes: the target keeps the smaller of two target critics (at a "
             "smoothed target action), both critics step on one summed loss at every update, and the actor and all "
             "three targets move only every policy_delay updates.",
        code_hint="Count the critic updates in agent.updates; the actor step and the three soft updates happen "
                  "together, when that count is a multiple of config.policy_delay.")
class test_td3_update_matches_reference:
    def reference(weights=None, batches=None, config: DDPGConfig | None = None, seeds=None):
        """ddpg_ref's TD3 update on the probes (networks after each update, torch seeded before each), and the
        networks each mistake of TD3_MISTAKES gives (also the smoothing test's and the hidden test's)."""
        from ddpg_ref.losses import actor_loss, critic_loss, td_target
        from ddpg_ref.targets import soft_update

        weights = _weights(30) if weights is None else weights  # critics that disagree both ways
        batches = ref_batches(count=4) if batches is None else batches
        config = CONFIG.replace(target_policy_noise=0.0) if config is None else config
        seeds = [101, 102, 103, 104] if seeds is None else seeds
        ref, ref_nets = _ref_agent(weights, config)
        steps = []
        for b, seed in zip(batches, seeds):
            torch.manual_seed(seed)
            ref.update(as_batch(b))
            steps.append({name: C.params(net) for name, net in ref_nets.items()})
        out = {}
        for variant in ("correct", *TD3_MISTAKES):
            n = _nets(weights)
            actor_opt = torch.optim.Adam(n["actor"].parameters(), lr=config.actor_lr)
            critic_opt = torch.optim.Adam([*n["critic_1"].parameters(), *n["critic_2"].parameters()],
                                          lr=config.critic_lr)
            updates, trail = 0, []
            for arrays, seed in zip(batches, seeds):
                torch.manual_seed(seed)
                obs, actions, rewards, next_obs, terminated = as_batch(arrays)
                online = variant == "online_target"
                with torch.no_grad():
                    a = (n["actor"] if online else n["actor_target"])(next_obs)
                    if variant != "no_smoothing" and config.target_policy_noise > 0:
                        eps, c, scale = torch.randn_like(a) * config.target_policy_noise, config.target_noise_clip, \
                            (HIGH - LOW) / 2
                        shift = {"unclipped_noise": eps * scale, "clip_after_scale": (eps * scale).clamp(-c, c)}.get(
                            variant, eps.clamp(-c, c) * scale)
                        a = (a + shift).clamp(LOW, HIGH)
                    q1 = n["critic_1" if online else "critic_target_1"](next_obs, a)
                    q2 = n["critic_2" if online else "critic_target_2"](next_obs, a)
                    next_q = {"max": torch.max(q1, q2), "q1_only": q1, "mean": (q1 + q2) / 2}.get(variant,
                                                                                                 torch.min(q1, q2))
                    y = td_target(rewards, terminated, next_q, config.gamma)
                loss = critic_loss(n["critic_1"](obs, actions), y)
                if variant != "one_critic_loss":
                    loss = loss + critic_loss(n["critic_2"](obs, actions), y)
                critic_opt.zero_grad()
                loss.backward()
                critic_opt.step()
                if variant == "delay_phase":
                    due = updates % config.policy_delay == 0
                    updates += 1
                else:
                    updates += 1
                    due = variant == "no_delay" or updates % config.policy_delay == 0
                if due:
                    q = n["critic_1"](obs, n["actor"](obs))
                    if variant == "actor_on_min":
                        q = torch.min(q, n["critic_2"](obs, n["actor"](obs)))
                    loss_pi = actor_loss(q)
                    actor_opt.zero_grad()
                    loss_pi.backward()
                    actor_opt.step()
                if due or variant == "targets_every_step":
                    soft_update(n["actor_target"], n["actor"], config.tau)
                if due or variant in ("targets_every_step", "critic_targets_every_step"):
                    soft_update(n["critic_target_1"], n["critic_1"], config.tau)
                    soft_update(n["critic_target_2"], n["critic_2"], config.tau)
                trail.append({name: C.params(n[name]) for name in NETS})
            out[variant] = trail
        correct = out.pop("correct")
        assert all(C.max_diff(a[k], b[k]) < 1e-6 for a, b in zip(correct, steps) for k in NETS), "variants drifted"
        out = {name: trail[-1:] for name, trail in out.items()}  # the last update tells them apart
        return {"weights": weights, "batches": batches, "seeds": seeds}, {"steps": steps, "variants": out}

    def run(m, given):
        return run_td3_updates(m, given, CONFIG.replace(target_policy_noise=0.0))

    def judge(got, given, expected):
        judge_td3(got, expected, "td3_update with target_policy_noise = 0")


@graded(EX, 1, "td3_update with target policy smoothing on matches the reference (same torch seed)",
        hint="With smoothing on, the target action is mu'(s') plus clipped Gaussian noise, drawn once per update "
             "from torch's global generator, like the reference's.",
        code_hint="If the update with smoothing off matches but this one does not, look at how the noise is drawn: "
                  "one standard normal per element of the target actions, in a single call shaped like them.")
class test_td3_update_with_smoothing:
    def reference():
        return test_td3_update_matches_reference.reference(_weights(25), ref_batches(seed=1, count=4), SMOOTHING,
                                                           [111, 112, 113, 114])

    def run(m, given):
        return run_td3_updates(m, given, SMOOTHING)

    def judge(got, given, expected):
        judge_td3(got, expected, "td3_update with target_policy_noise = 0.2, target_noise_clip = 0.3",
                  " (if the update with smoothing off passes, compare how your noise is drawn with the reference's: "
                  "one draw shaped like the target actions per update)")


@graded(EX, 1, "with policy_delay = 2 the actor and targets move only every second update",
        hint="The critics learn at every update; the actor and the three targets wait until policy_delay critic "
             "updates are done, then move together.",
        code_hint="agent.updates counts critic updates (this one included when the delay is checked).")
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
                   "agent.updates is a multiple of policy_delay")
        if not got["updates"].is_number or got["updates"].value != 2:
            C.fail(f"after two td3_update calls agent.updates is {C.fmt(got['updates'])}; expected 2")


QUESTION_UPDATES = ((10, 2), (7, 2), (9, 3), (1, 2))
QUESTION_SHIFTS = ((0.5, -2.0, 2.0), (0.5, -1.0, 3.0), (0.2, 0.0, 1.0))


@graded(EX, 1, "questions: how often does TD3's actor move, and how far can smoothing move a target action?",
        hint="The actor (and the targets) move on the updates whose count is a multiple of policy_delay. The "
             "smoothing noise is clipped in normalised units, and a normalised unit is half the action range.",
        code_hint="An integer count of multiples; a clip times a half-range.")
class test_questions:
    def reference():
        return None, {"updates": [u // d for u, d in QUESTION_UPDATES],
                      "shifts": [c * (h - lo) / 2 for c, lo, h in QUESTION_SHIFTS]}

    def run(m, given):
        return {"updates": C.answers(m, "question_actor_updates", QUESTION_UPDATES),
                "shifts": C.answers(m, "question_max_target_shift", QUESTION_SHIFTS)}

    def judge(got, given, expected):
        for (updates, delay), mine, want in zip(QUESTION_UPDATES, got["updates"], expected["updates"]):
            value = C.number(mine, "question_actor_updates")
            if value != want:
                C.fail(f"question_actor_updates({updates}, {delay}) is {value:g}: that is not how many of {updates} "
                       f"updates have a count (1, 2, ...) that is a multiple of {delay}")
        for (clip, low, high), mine, want in zip(QUESTION_SHIFTS, got["shifts"], expected["shifts"]):
            value = C.number(mine, "question_max_target_shift")
            if abs(value - want) > 1e-9:
                C.fail(f"question_max_target_shift({clip}, {low}, {high}) is {value:g}: noise_clip is in normalised "
                       "units; how many of the env's units is one normalised unit for these bounds?")


@graded(EX, 1, "your TD3 trains in your ex07 loop: train(..., agent=make_td3_agent(...), update=td3_update)",
        hint="TD3 is not a new loop: exercise 7's train() runs it with the TD3 agent and its update swapped in. "
             "This test needs your exercise 7 loop pieces too.",
        code_hint="ex07's select_action reads the agent's bounds whether they are arrays or tensors; td3_update "
                  "takes (agent, batch, config), the signature train() calls its update with.",
        timeout=30.0)
class test_td3_in_the_ddpg_loop:
    def reference():
        return None, sum(step + 1 >= LOOP.learning_starts and step + 1 >= LOOP.batch_size for step in range(LOOP_STEPS))

    def run(m, given):
        ex07 = C.sibling(m, "ex07_ddpg")
        agent = m.make_td3_agent(3, 1, [-2.0], [2.0], LOOP, seed=0)
        start = C.params(agent.actor)
        out = ex07.train(LOOP, env_id="Pendulum-v1", steps=LOOP_STEPS, seed=0, agent=agent, update=m.td3_update)
        return {"same": out.agent is agent, "updates": C.seen(agent.updates),
                "moved": C.max_diff(start, C.params(agent.actor)), "stored": len(out.buffer)}

    def judge(got, given, expected):
        if not got["same"]:
            C.fail("train(..., agent=...) did not train the agent it was given")
        want = expected
        if not got["updates"].is_number or got["updates"].value != want:
            C.fail(f"after train(steps={LOOP_STEPS}, learning_starts={LOOP.learning_starts}) with td3_update the TD3 "
                   f"agent counts {C.fmt(got['updates'])} updates; the loop calls the update {want} times")
        if got["moved"] == 0:
            C.fail("after the run the TD3 actor has not moved")
