"""Exercise 7: the DDPG update (compared step by step with ddpg_ref.DDPGAgent.update) and the training loop.

The update is checked on the grader's probe networks (autograder.probes), so that it does not depend on exercise 3:
the grading process runs ddpg_ref's own DDPGAgent.update on the same probes, weights and batches.
"""

from __future__ import annotations

import numpy as np
import torch

from autograder import checks as C
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded
from ddpg_ref.buffer import Batch
from ddpg_ref.config import DDPGConfig

EX = "ex07"
CONFIG = DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=0.95, tau=0.05, batch_size=16,
                    buffer_size=1000, device="cpu")
LOOP = DDPGConfig(hidden=(16, 16), batch_size=32, buffer_size=1000, learning_starts=100, device="cpu")
LOOP_STEPS = 450  # two full 200-step episodes (both truncated) and part of a third
LOOP_TIMEOUT = 60.0
FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated")
NETS = ("critic", "actor", "critic_target", "actor_target")


def ref_batches(seed: int = 0, n: int = 64, batch: int = 16, count: int = 3) -> list[dict]:
    """`count` minibatches sampled by ddpg_ref's ReplayBuffer from n random transitions, as arrays."""
    from ddpg_ref.buffer import ReplayBuffer

    rng = np.random.default_rng(seed)
    buffer = ReplayBuffer(n, 3, 1, seed=seed)
    for _ in range(n):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, size=1), rng.normal(), rng.normal(size=3), rng.random() < 0.2)
    return [{f: getattr(b, f).numpy() for f in FIELDS} for b in (buffer.sample(batch) for _ in range(count))]


def as_batch(arrays: dict) -> Batch:
    return Batch(*(torch.as_tensor(np.asarray(arrays[f], dtype=np.float32)) for f in FIELDS))


def probe_nets(weights: dict) -> dict:
    """The four probe networks of an update test, from their weights (targets frozen)."""
    return {
        "actor": loaded(ProbeActor(3, 1, [-2.0], [2.0]), weights["actor"]),
        "critic": loaded(ProbeCritic(3, 1), weights["critic"]),
        "actor_target": loaded(ProbeActor(3, 1, [-2.0], [2.0]), weights["actor_target"]).requires_grad_(False),
        "critic_target": loaded(ProbeCritic(3, 1), weights["critic_target"]).requires_grad_(False),
    }


def probe_weight_set(seed: int) -> dict:
    return {"actor": probe_weights(ProbeActor(), seed), "critic": probe_weights(ProbeCritic(), seed + 1),
            "actor_target": probe_weights(ProbeActor(), seed + 2), "critic_target": probe_weights(ProbeCritic(),
                                                                                                   seed + 3)}


def bare_ref_agent(config: DDPGConfig):
    """A ddpg_ref DDPGAgent whose networks and optimisers the caller replaces (its own fused Adams, slow to make the
    first time in a process, are not built)."""
    from ddpg_ref import agent

    make_adam = getattr(agent, "make_adam", None)
    if make_adam is not None:
        agent.make_adam = lambda *args, **kwargs: None
    try:
        return agent.DDPGAgent(3, 1, [-2.0], [2.0], config, seed=0)
    finally:
        if make_adam is not None:
            agent.make_adam = make_adam


def ref_agent(weights: dict, config: DDPGConfig = CONFIG):
    """ddpg_ref's DDPGAgent holding the probe networks, with plain Adam optimisers (as the student's get)."""
    ref = bare_ref_agent(config)
    nets = probe_nets(weights)
    ref.actor, ref.critics = nets["actor"], [nets["critic"]]
    ref.actor_target, ref.critic_targets = nets["actor_target"], [nets["critic_target"]]
    ref.actor_optimizer = torch.optim.Adam(ref.actor.parameters(), lr=config.actor_lr)
    ref.critic_optimizer = torch.optim.Adam(ref.critics[0].parameters(), lr=config.critic_lr)
    return ref


def student_agent(m, weights: dict):
    """The submission's Agent holding the probe networks, with fresh Adam optimisers."""
    nets = probe_nets(weights)
    return m.Agent(
        actor=nets["actor"], critic=nets["critic"], actor_target=nets["actor_target"],
        critic_target=nets["critic_target"],
        actor_optimizer=torch.optim.Adam(nets["actor"].parameters(), lr=CONFIG.actor_lr),
        critic_optimizer=torch.optim.Adam(nets["critic"].parameters(), lr=CONFIG.critic_lr),
        action_low=np.array([-2.0], dtype=np.float32), action_high=np.array([2.0], dtype=np.float32),
    )


_runs: dict = {}


def _run(m, noise=None, seed: int = 0, cache: bool = True):
    key = (m.__name__, seed)
    if noise is None and cache and key in _runs:
        return _runs[key]
    out = m.train(LOOP, env_id="Pendulum-v1", steps=LOOP_STEPS, seed=seed, noise=noise)
    for name in ("agent", "buffer", "episode_returns"):
        if not hasattr(out, name):
            C.fail(f"train() returned {type(out).__name__} without .{name}; return TrainOutput(agent, buffer, "
                   "episode_returns)")
    if noise is None and cache:
        _runs[key] = out
    return out


def _stored(buffer, name: str, n: int) -> np.ndarray:
    value = getattr(buffer, name, None)
    if value is None:
        C.fail(f"the replay buffer has no .{name} array (see exercise 2's ReplayBuffer attributes)")
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=np.float64)[:n]


@graded(EX, 2, "make_agent builds the agent from your own Actor, Critic and make_target, with one Adam each",
        hint="Actor and Critic from ex03_networks, targets from ex04_target_networks.make_target, "
             "torch.optim.Adam(actor.parameters(), lr=config.actor_lr) and Adam(critic.parameters(), "
             "lr=config.critic_lr, weight_decay=config.critic_weight_decay).")
class test_make_agent:
    def run(m, given):
        agent = m.make_agent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
        nets = C.sibling(m, "ex03_networks")
        classes = {"actor": nets.Actor, "critic": nets.Critic, "actor_target": nets.Actor,
                   "critic_target": nets.Critic}
        out = {"types": {}, "pairs": {}, "optimizers": {}}
        for name, cls in classes.items():
            net = getattr(agent, name)
            out["types"][name] = [isinstance(net, cls), f"{type(net).__module__}.{type(net).__name__}", cls.__name__]
        for net, target in (("actor", "actor_target"), ("critic", "critic_target")):
            a, b = getattr(agent, net), getattr(agent, target)
            out["pairs"][target] = {"same": a is b, "diff": C.max_diff(C.params(a), C.params(b)),
                                    "requires_grad": any(p.requires_grad for p in b.parameters())}
        for opt_name, net in (("actor_optimizer", "actor"), ("critic_optimizer", "critic")):
            opt = getattr(agent, opt_name)
            held = {id(p) for group in opt.param_groups for p in group["params"]}
            own = {id(p) for p in getattr(agent, net).parameters()}
            out["optimizers"][opt_name] = {"equal": held == own, "held": len(held), "own": len(held & own),
                                           "lrs": [float(g["lr"]) for g in opt.param_groups]}
        return out

    def judge(got, given, expected):
        for name, (ok, actual, cls) in got["types"].items():
            if not ok:
                C.fail(f"agent.{name} is a {actual}; build it from your own ex03_networks.{cls} (the loop is "
                       "assembled from your parts)")
        for target, pair in got["pairs"].items():
            net = target.removesuffix("_target")
            if pair["same"] or pair["diff"] > 0:
                C.fail(f"agent.{target} must start as a separate copy equal to agent.{net}")
            if pair["requires_grad"]:
                C.fail(f"agent.{target}'s parameters require grad: make it with make_target (requires_grad_(False))")
        for opt_name, lr in (("actor_optimizer", CONFIG.actor_lr), ("critic_optimizer", CONFIG.critic_lr)):
            opt, net = got["optimizers"][opt_name], opt_name.removesuffix("_optimizer")
            if not opt["equal"]:
                C.fail(f"agent.{opt_name} must hold exactly agent.{net}'s parameters (it holds {opt['held']} tensors, "
                       f"{opt['own']} of them the {net}'s): an optimiser holding another network would step it too")
            if any(abs(x - lr) > 1e-12 for x in opt["lrs"]):
                C.fail(f"agent.{opt_name} has lr {opt['lrs'][0]}; expected config.{net}_lr = {lr}")


class _Constant:
    def noise(self):
        return np.array([0.6])

    __call__ = noise

    def reset(self):
        pass


@graded(EX, 2, "select_action gives the actor's action for one observation, plus clipped noise when given",
        hint="with torch.no_grad(): a = agent.actor(torch.as_tensor(obs).unsqueeze(0))[0].numpy(); with noise, "
             "return explore(a, noise, agent.action_low, agent.action_high).")
class test_select_action:
    OBS = [0.6, -0.8, 1.5]

    def reference():
        weights = probe_weight_set(7)
        expected = ref_agent(weights).act(np.array(test_select_action.OBS, dtype=np.float32))
        return {"weights": weights}, {"action": expected, "noisy": np.clip(expected + 2 * 0.6, -2, 2)}

    def run(m, given):
        agent = student_agent(m, given["weights"])
        obs = np.array(test_select_action.OBS, dtype=np.float32)
        return {"action": C.seen(m.select_action(agent, obs)), "noisy": C.seen(m.select_action(agent, obs,
                                                                                                _Constant()))}

    def judge(got, given, expected):
        C.expect_array(got["action"], "select_action(agent, obs (3,))", shape=(1,), dtype=np.float32,
                       hint="Take row 0 of the actor's (1, act_dim) output and convert it with .numpy().")
        C.expect_close(got["action"], expected["action"], "select_action(agent, obs) without noise", atol=1e-6)
        C.expect_close(got["noisy"], expected["noisy"], "select_action(agent, obs, noise that returns 0.6)",
                       atol=1e-6, hint="Use explore() from your ex05: noise times (high - low) / 2, added, then "
                                       "clipped.")


@graded(EX, 4, "ddpg_update matches the reference update, step after step (critic, actor and both targets)",
        hint="1. under torch.no_grad(): y = td_target(r, terminated, critic_target(s', actor_target(s')), gamma); "
             "2. critic step on critic_loss(critic(s, a), y); 3. actor step on actor_loss(critic(s, actor(s))); "
             "4. soft_update both targets with tau.")
class test_update_matches_reference:
    def reference():
        weights, batches = probe_weight_set(10), ref_batches()
        ref = ref_agent(weights)
        steps = []
        for b in batches:
            ref.update(as_batch(b))
            nets = {"critic": ref.critics[0], "actor": ref.actor, "critic_target": ref.critic_targets[0],
                    "actor_target": ref.actor_target}
            steps.append({name: C.params(net) for name, net in nets.items()})
        return {"weights": weights, "batches": batches}, steps

    def run(m, given):
        agent = student_agent(m, given["weights"])
        out = []
        for b in given["batches"]:
            info = m.ddpg_update(agent, as_batch(b), CONFIG.gamma, CONFIG.tau)
            out.append({"info": C.seen(info), **{name: C.params(getattr(agent, name)) for name in NETS}})
        return out

    def judge(got, given, expected):
        for step, (mine, want) in enumerate(zip(got, expected), start=1):
            info = mine["info"]
            if info.kind != "mapping" or not {"critic_loss", "actor_loss"} <= set(info.keys or []):
                C.fail(f"ddpg_update returned {C.fmt(info)}; return {{'critic_loss': float, 'actor_loss': float}}")
            diffs = {name: C.max_diff(mine[name], want[name]) for name in NETS}
            if diffs["critic"] > 1e-5:
                C.fail(f"after update {step} the critic differs from the reference's by up to {diffs['critic']:.3g}: "
                       "the target must come from the TARGET actor and critic on next_obs, through your td_target "
                       "with gamma and (1 - terminated); then one critic_optimizer step on critic_loss (zero_grad "
                       "first)")
            if diffs["actor"] > 1e-5:
                C.fail(f"after update {step} the critic is right but the actor differs by up to {diffs['actor']:.3g}: "
                       "the actor's loss is actor_loss(critic(obs, actor(obs))) with the critic just updated; zero "
                       "the actor's gradients first and step only actor_optimizer")
            for name in ("critic_target", "actor_target"):
                if diffs[name] > 1e-5:
                    C.fail(f"after update {step} agent.{name} differs from the reference's by up to "
                           f"{diffs[name]:.3g}: soft-update both targets with tau, after the critic and actor steps")


@graded(EX, 2, "train() stores every step in order and moves on: next_obs of step t is obs of step t + 1",
        hint="After storing the transition, obs = next_obs; on an episode end, obs comes from env.reset() instead.",
        timeout=LOOP_TIMEOUT)
class test_loop_chains_observations:
    def run(m, given):
        out = _run(m)
        return {"stored": len(out.buffer), "episodes": len(out.episode_returns),
                "obs": _stored(out.buffer, "obs", LOOP_STEPS), "next_obs": _stored(out.buffer, "next_obs", LOOP_STEPS)}

    def judge(got, given, expected):
        if got["stored"] != LOOP_STEPS:
            C.fail(f"after train(steps={LOOP_STEPS}) the buffer holds {got['stored']} transitions; expected one per "
                   f"step, {LOOP_STEPS}")
        if got["episodes"] != 2:
            C.fail(f"{LOOP_STEPS} steps of Pendulum-v1 end two 200-step episodes; train() returned "
                   f"{got['episodes']} episode returns")
        obs, next_obs = np.asarray(got["obs"]), np.asarray(got["next_obs"])
        if obs.shape != (LOOP_STEPS, 3) or next_obs.shape != (LOOP_STEPS, 3):
            C.fail(f"the buffer's obs and next_obs should be ({LOOP_STEPS}, 3) after the run; got {obs.shape} and "
                   f"{next_obs.shape}")
        for t in range(LOOP_STEPS - 1):
            if t % 200 == 199:
                continue  # the episode ended: the next obs comes from reset()
            if not np.allclose(next_obs[t], obs[t + 1]):
                C.fail(f"the buffer's next_obs of step {t} is {C.fmt(next_obs[t])} but the obs stored at step {t + 1} "
                       f"is {C.fmt(obs[t + 1])}: after each step set obs = next_obs (the agent must act on the newest "
                       "observation)")


@graded(EX, 2, "train() stores the time limit as NOT terminal (terminated, not terminated or truncated)",
        hint="buffer.add(obs, action, reward, next_obs, terminated): a truncated episode still bootstraps.",
        timeout=LOOP_TIMEOUT)
class test_truncation_is_not_terminal:
    def run(m, given):
        out = _run(m)
        return _stored(out.buffer, "terminated", len(out.buffer))

    def judge(got, given, expected):
        flags = np.asarray(got).reshape(-1)
        if flags.size == 0:
            C.fail("train() stored no transitions")
        if flags.any():
            steps = np.flatnonzero(flags)[:4].tolist()
            C.fail(f"Pendulum-v1 never terminates, but the buffer holds terminated=1 at steps {steps}: the time limit "
                   "(truncated) was stored as terminal, so the TD target stops bootstrapping there. Store "
                   "`terminated` only")


@graded(EX, 1, "train() uses the noise after the warm-up and resets it at every episode end",
        hint="After an episode ends: obs, _ = env.reset(); noise.reset().", timeout=LOOP_TIMEOUT)
class test_loop_resets_noise:
    def run(m, given):
        counts = {"calls": 0, "resets": 0}

        class Spy:
            def noise(self):
                counts["calls"] += 1
                return np.zeros(1)

            __call__ = noise

            def reset(self):
                counts["resets"] += 1

        _run(m, noise=Spy())
        return counts

    def judge(got, given, expected):
        if got["calls"] < LOOP_STEPS - LOOP.learning_starts - 5:
            C.fail(f"the noise was drawn {got['calls']} times in {LOOP_STEPS} steps with learning_starts="
                   f"{LOOP.learning_starts}; after the warm-up every action should be select_action(agent, obs, noise)")
        if got["resets"] < 2:
            C.fail(f"noise.reset() was called {got['resets']} time(s) while 2 episodes ended: reset the noise whenever "
                   "an episode ends (OU noise would carry its drift into the next episode)")


@graded(EX, 1, "train() learns (the actor moves) and is reproducible for a seed",
        hint="Seed everything from `seed`: make_agent(..., seed=seed), the buffer, the noise, env.reset(seed=seed) "
             "once at the start and env.action_space.seed(seed); update once per step after the warm-up.",
        timeout=LOOP_TIMEOUT)
class test_loop_learns_reproducibly:
    def run(m, given):
        first, second = _run(m), _run(m, cache=False)
        return {"returns": [[float(r) for r in first.episode_returns], [float(r) for r in second.episode_returns]],
                "actor": [C.params(first.agent.actor), C.params(second.agent.actor)],
                "actor_target": C.params(first.agent.actor_target)}

    def judge(got, given, expected):
        first, second = got["returns"]
        if first != second:
            C.fail(f"two train() runs with seed 0 gave episode returns {first} and {second}: the run is not "
                   "reproducible")
        if C.max_diff(got["actor"][0], got["actor_target"]) == 0:
            C.fail("after train() the actor still equals its target (both at their initial weights): call "
                   "ddpg_update once per step once learning has started")
        if C.max_diff(got["actor"][0], got["actor"][1]) > 0:
            C.fail("two train() runs with seed 0 end with different actor weights: the run is not reproducible")

