"""Exercise 7: the DDPG update (compared step by step with ddpg_ref.DDPGAgent.update) and the training loop."""

from __future__ import annotations

import copy

import numpy as np
import torch

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.agent import DDPGAgent
from ddpg_ref.buffer import ReplayBuffer as RefBuffer
from ddpg_ref.config import DDPGConfig

EX = "ex07"
CONFIG = DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=0.95, tau=0.05, batch_size=16,
                    buffer_size=1000, device="cpu")
LOOP = DDPGConfig(hidden=(16, 16), batch_size=32, buffer_size=1000, learning_starts=100, device="cpu")
LOOP_STEPS = 450  # two full 200-step episodes (both truncated) and part of a third
LOOP_TIMEOUT = 60.0


def _ref_batch(seed: int = 0, n: int = 64, batch: int = 16):
    rng = np.random.default_rng(seed)
    buffer = RefBuffer(n, 3, 1, seed=seed)
    for _ in range(n):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, size=1), rng.normal(), rng.normal(size=3), rng.random() < 0.2)
    return buffer


def _agent_like_reference(m, ref: DDPGAgent):
    """The submission's Agent holding copies of the reference agent's networks, with fresh Adam optimisers."""
    actor, critic = copy.deepcopy(ref.actor), copy.deepcopy(ref.critics[0])
    return m.Agent(
        actor=actor, critic=critic,
        actor_target=copy.deepcopy(ref.actor_target), critic_target=copy.deepcopy(ref.critic_targets[0]),
        actor_optimizer=torch.optim.Adam(actor.parameters(), lr=CONFIG.actor_lr),
        critic_optimizer=torch.optim.Adam(critic.parameters(), lr=CONFIG.critic_lr),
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
    return C.to_numpy(value)[:n]


@graded(EX, 2, "make_agent builds the agent from your own Actor, Critic and make_target, with one Adam each",
        hint="Actor and Critic from ex03_networks, targets from ex04_target_networks.make_target, "
             "torch.optim.Adam(actor.parameters(), lr=config.actor_lr) and Adam(critic.parameters(), "
             "lr=config.critic_lr, weight_decay=config.critic_weight_decay).")
def test_make_agent(m):
    agent = m.make_agent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    nets = C.sibling(m, "ex03_networks")
    for name, cls in (("actor", nets.Actor), ("critic", nets.Critic), ("actor_target", nets.Actor),
                      ("critic_target", nets.Critic)):
        if not isinstance(getattr(agent, name), cls):
            C.fail(f"agent.{name} is a {type(getattr(agent, name)).__module__}.{type(getattr(agent, name)).__name__}; "
                   f"build it from your own ex03_networks.{cls.__name__} (the loop is assembled from your parts)")
    for net, target in (("actor", "actor_target"), ("critic", "critic_target")):
        a, b = getattr(agent, net), getattr(agent, target)
        if a is b or C.max_param_diff(a, b) > 0:
            C.fail(f"agent.{target} must start as a separate copy equal to agent.{net}")
        if any(p.requires_grad for p in b.parameters()):
            C.fail(f"agent.{target}'s parameters require grad: make it with make_target (requires_grad_(False))")
    for opt_name, net, lr in (("actor_optimizer", "actor", CONFIG.actor_lr), ("critic_optimizer", "critic",
                                                                                CONFIG.critic_lr)):
        opt = getattr(agent, opt_name)
        held = {id(p) for group in opt.param_groups for p in group["params"]}
        own = {id(p) for p in getattr(agent, net).parameters()}
        if held != own:
            C.fail(f"agent.{opt_name} must hold exactly agent.{net}'s parameters (it holds {len(held)} tensors, "
                   f"{len(held & own)} of them the {net}'s): an optimiser holding another network would step it too")
        if any(abs(group["lr"] - lr) > 1e-12 for group in opt.param_groups):
            C.fail(f"agent.{opt_name} has lr {opt.param_groups[0]['lr']}; expected config.{net}_lr = {lr}")


@graded(EX, 2, "select_action gives the actor's action for one observation, plus clipped noise when given",
        hint="with torch.no_grad(): a = agent.actor(torch.as_tensor(obs).unsqueeze(0))[0].numpy(); with noise, "
             "return explore(a, noise, agent.action_low, agent.action_high).")
def test_select_action(m):
    ref = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    C.randomize(ref.actor, seed=7)
    agent = _agent_like_reference(m, ref)
    obs = np.array([0.6, -0.8, 1.5], dtype=np.float32)
    got = m.select_action(agent, obs)
    C.expect_array(got, "select_action(agent, obs (3,))", shape=(1,), dtype=np.float32,
                   hint="Take row 0 of the actor's (1, act_dim) output and convert it with .numpy().")
    expected = ref.act(obs)
    C.expect_close(got, expected, "select_action(agent, obs) without noise", atol=1e-6)

    class Constant:
        def noise(self):
            return np.array([0.6])

        __call__ = noise

        def reset(self):
            pass

    noisy = m.select_action(agent, obs, Constant())
    C.expect_close(noisy, np.clip(expected + 2 * 0.6, -2, 2), "select_action(agent, obs, noise that returns 0.6)",
                   atol=1e-6, hint="Use explore() from your ex05: noise times (high - low) / 2, added, then clipped.")


@graded(EX, 4, "ddpg_update matches the reference update, step after step (critic, actor and both targets)",
        hint="1. under torch.no_grad(): y = td_target(r, terminated, critic_target(s', actor_target(s')), gamma); "
             "2. critic step on critic_loss(critic(s, a), y); 3. actor step on actor_loss(critic(s, actor(s))); "
             "4. soft_update both targets with tau.")
def test_update_matches_reference(m):
    ref = DDPGAgent(3, 1, [-2.0], [2.0], CONFIG, seed=0)
    agent = _agent_like_reference(m, ref)
    buffer = _ref_batch()
    names = (("critic", ref.critics[0]), ("actor", ref.actor), ("critic_target", ref.critic_targets[0]),
             ("actor_target", ref.actor_target))
    for step in range(1, 4):
        batch = buffer.sample(CONFIG.batch_size)
        ref.update(batch)
        info = m.ddpg_update(agent, batch, CONFIG.gamma, CONFIG.tau)
        if not isinstance(info, dict) or not {"critic_loss", "actor_loss"} <= set(info):
            C.fail(f"ddpg_update returned {C.fmt(info)}; return {{'critic_loss': float, 'actor_loss': float}}")
        diffs = {name: C.max_param_diff(getattr(agent, name), net) for name, net in names}
        if diffs["critic"] > 1e-5:
            C.fail(f"after update {step} the critic differs from the reference's by up to {diffs['critic']:.3g}: the "
                   "target must come from the TARGET actor and critic on next_obs, through your td_target with gamma "
                   "and (1 - terminated); then one critic_optimizer step on critic_loss (zero_grad first)")
        if diffs["actor"] > 1e-5:
            C.fail(f"after update {step} the critic is right but the actor differs by up to {diffs['actor']:.3g}: "
                   "the actor's loss is actor_loss(critic(obs, actor(obs))) with the critic just updated; zero the "
                   "actor's gradients first and step only actor_optimizer")
        for name in ("critic_target", "actor_target"):
            if diffs[name] > 1e-5:
                C.fail(f"after update {step} agent.{name} differs from the reference's by up to {diffs[name]:.3g}: "
                       "soft-update both targets with tau, after the critic and actor steps")


@graded(EX, 2, "train() stores every step in order and moves on: next_obs of step t is obs of step t + 1",
        hint="After storing the transition, obs = next_obs; on an episode end, obs comes from env.reset() instead.",
        timeout=LOOP_TIMEOUT)
def test_loop_chains_observations(m):
    out = _run(m)
    if len(out.buffer) != LOOP_STEPS:
        C.fail(f"after train(steps={LOOP_STEPS}) the buffer holds {len(out.buffer)} transitions; expected one per "
               f"step, {LOOP_STEPS}")
    if len(out.episode_returns) != 2:
        C.fail(f"{LOOP_STEPS} steps of Pendulum-v1 end two 200-step episodes; train() returned "
               f"{len(out.episode_returns)} episode returns")
    obs, next_obs = _stored(out.buffer, "obs", LOOP_STEPS), _stored(out.buffer, "next_obs", LOOP_STEPS)
    for t in range(LOOP_STEPS - 1):
        if t % 200 == 199:
            continue  # the episode ended: the next obs comes from reset()
        if not np.allclose(next_obs[t], obs[t + 1]):
            C.fail(f"the buffer's next_obs of step {t} is {C.fmt(next_obs[t])} but the obs stored at step {t + 1} is "
                   f"{C.fmt(obs[t + 1])}: after each step set obs = next_obs (the agent must act on the newest "
                   "observation)")


@graded(EX, 2, "train() stores the time limit as NOT terminal (terminated, not terminated or truncated)",
        hint="buffer.add(obs, action, reward, next_obs, terminated): a truncated episode still bootstraps.",
        timeout=LOOP_TIMEOUT)
def test_truncation_is_not_terminal(m):
    out = _run(m)
    flags = _stored(out.buffer, "terminated", len(out.buffer))
    if flags.any():
        steps = np.flatnonzero(flags)[:4].tolist()
        C.fail(f"Pendulum-v1 never terminates, but the buffer holds terminated=1 at steps {steps}: the time limit "
               "(truncated) was stored as terminal, so the TD target stops bootstrapping there. Store `terminated` "
               "only")


@graded(EX, 1, "train() uses the noise after the warm-up and resets it at every episode end",
        hint="After an episode ends: obs, _ = env.reset(); noise.reset().", timeout=LOOP_TIMEOUT)
def test_loop_resets_noise(m):
    class Spy:
        calls = resets = 0

        def noise(self):
            Spy.calls += 1
            return np.zeros(1)

        __call__ = noise

        def reset(self):
            Spy.resets += 1

    _run(m, noise=Spy())
    if Spy.calls < LOOP_STEPS - LOOP.learning_starts - 5:
        C.fail(f"the noise was drawn {Spy.calls} times in {LOOP_STEPS} steps with learning_starts="
               f"{LOOP.learning_starts}; after the warm-up every action should be select_action(agent, obs, noise)")
    if Spy.resets < 2:
        C.fail(f"noise.reset() was called {Spy.resets} time(s) while 2 episodes ended: reset the noise whenever an "
               "episode ends (OU noise would carry its drift into the next episode)")


@graded(EX, 1, "train() learns (the actor moves) and is reproducible for a seed",
        hint="Seed everything from `seed`: make_agent(..., seed=seed), the buffer, the noise, env.reset(seed=seed) "
             "once at the start and env.action_space.seed(seed); update once per step after the warm-up.",
        timeout=LOOP_TIMEOUT)
def test_loop_learns_reproducibly(m):
    first = _run(m)
    second = _run(m, cache=False)
    if list(map(float, first.episode_returns)) != list(map(float, second.episode_returns)):
        C.fail(f"two train() runs with seed 0 gave episode returns {first.episode_returns} and "
               f"{second.episode_returns}: the run is not reproducible")
    if C.max_param_diff(first.agent.actor, first.agent.actor_target) == 0:
        C.fail("after train() the actor still equals its target (both at their initial weights): call ddpg_update "
               "once per step once learning has started")
    if C.max_param_diff(first.agent.actor, second.agent.actor) > 0:
        C.fail("two train() runs with seed 0 end with different actor weights: the run is not reproducible")
