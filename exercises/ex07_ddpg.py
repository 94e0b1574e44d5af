# GENERATED from solutions/ex07_ddpg.py by `make exercises`. This is the file you edit: replace each
# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not
# overwrite a file you have changed (it stops and lists it) unless it is given --force.
# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only ex07_ddpg
# ruff: noqa: E501, F401, F841
# fingerprint: 043a0498e17d128c
"""Exercise 7: DDPG, assembled from your own parts (exercises 2 to 6).

One update step, on a minibatch (s, a, r, s', terminated) from the replay buffer:

    1. TD target, without gradients:   y = r + gamma * (1 - terminated) * Q'(s', mu'(s'))
    2. critic step:                    minimise mean (Q(s, a) - y)^2
    3. actor step:                     minimise -mean Q(s, mu(s))          (with the critic just updated)
    4. targets:                        theta' <- tau * theta + (1 - tau) * theta'   for the actor and the critic

The training loop (Lillicrap et al. 2016, Algorithm 1, with a warm-up of uniform random actions):

    for each env step:
        a = uniform random action (first learning_starts steps), else clip(mu(s) + noise, low, high)
        s', r, terminated, truncated = env.step(a)
        store (s, a, r, s', terminated)          a time limit (truncated) is NOT a terminal state
        s = s'; when the episode ends (terminated or truncated): reset the env and the noise
        once learning has started: sample a minibatch and do one update step

Everything comes from your modules: ReplayBuffer (ex02), Actor and Critic (ex03), make_target and soft_update (ex04),
the noises and explore (ex05), td_target, critic_loss and actor_loss (ex06).
Shapes: obs (B, obs_dim), actions (B, act_dim), rewards, terminated and Q-values (B,).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import ddpg_ref.envs  # noqa: F401  (registers "ddpg_ref/PymunkPendulum-v0" with gymnasium)
from ddpg_ref.config import DDPGConfig

from . import ex02_replay_buffer, ex03_networks, ex04_target_networks, ex05_noise, ex06_losses


@dataclass
class Agent:
    """Everything that learns in DDPG."""

    actor: nn.Module  # mu(s), your ex03 Actor
    critic: nn.Module  # Q(s, a), your ex03 Critic
    actor_target: nn.Module  # mu'(s), a copy of the actor made with make_target (ex04)
    critic_target: nn.Module  # Q'(s, a), a copy of the critic
    actor_optimizer: torch.optim.Optimizer  # Adam over the actor's parameters only
    critic_optimizer: torch.optim.Optimizer  # Adam over the critic's parameters only
    action_low: np.ndarray  # (act_dim,) float32
    action_high: np.ndarray  # (act_dim,) float32


def make_agent(obs_dim: int, act_dim: int, action_low, action_high, config: DDPGConfig,
               seed: int | None = None) -> Agent:
    """Build the actor, the critic (hidden sizes config.hidden), their targets and two Adam optimisers.

    Actor lr config.actor_lr; critic lr config.critic_lr with weight_decay config.critic_weight_decay.
    With a seed, call torch.manual_seed(seed) first so the initial weights are reproducible.
    """
    low = np.asarray(action_low, dtype=np.float32).reshape(act_dim)
    high = np.asarray(action_high, dtype=np.float32).reshape(act_dim)
    # Pitfall: one optimiser per network. An optimiser that also held the critic would step it with the actor's
    # loss; one that held a target network would train the target.
    raise NotImplementedError("Exercise 7.1: seed torch, build actor and critic (ex03), their targets (ex04), the two Adam optimisers")


def make_noise(config: DDPGConfig, act_dim: int, seed: int | None = None):
    """The exploration noise the config asks for (config.noise is "gaussian" or "ou"), from your ex05 classes."""
    if config.noise == "ou":
        return ex05_noise.OrnsteinUhlenbeckNoise(act_dim, theta=config.ou_theta, sigma=config.noise_sigma,
                                                 dt=config.ou_dt, seed=seed)
    return ex05_noise.GaussianNoise(act_dim, sigma=config.noise_sigma, seed=seed)


def select_action(agent: Agent, obs: np.ndarray, noise=None) -> np.ndarray:
    """The actor's action for one observation (obs_dim,) -> float32 (act_dim,), without gradients.

    With a noise object, return explore(action, noise, low, high) (ex05) instead: noisy, clipped to the bounds.
    """
    # Hint: the actor wants a batch: turn obs into a (1, obs_dim) float32 tensor, and take row 0 of the result.
    raise NotImplementedError("Exercise 7.2: run the actor under torch.no_grad() on a batch of one; add noise with explore() if given")


def ddpg_update(agent: Agent, batch, gamma: float, tau: float) -> dict[str, float]:
    """One DDPG update on a minibatch (a Batch from your replay buffer). Returns {"critic_loss", "actor_loss"}.

    Do the four steps of the module docstring in that order: target, critic step, actor step, soft updates.
    """
    # Pitfall: compute the target under torch.no_grad(): gradients must never reach the target networks.
    # Pitfall: zero each optimiser's gradients before its backward(); actor_loss.backward() also leaves gradients on
    # the critic, which critic_optimizer.zero_grad() clears before the next critic step.
    raise NotImplementedError("Exercise 7.3: TD target, critic step, actor step, soft update of both targets")


@dataclass
class TrainOutput:
    """What train() returns."""

    agent: Agent
    buffer: ex02_replay_buffer.ReplayBuffer  # every transition stored, in order (while fewer than its capacity)
    episode_returns: list[float]  # the undiscounted return of each finished episode


def train(config: DDPGConfig, env_id: str = "Pendulum-v1", steps: int = 10_000, seed: int = 0,
          noise=None) -> TrainOutput:
    """Train DDPG for `steps` env steps (the loop of the module docstring) and return the agent, buffer and returns.

    config gives the hyperparameters (hidden, actor_lr, critic_lr, gamma, tau, buffer_size, batch_size,
    learning_starts, noise, noise_sigma, ...); `noise` replaces the config's noise when given.
    Start updating once at least learning_starts steps are done and the buffer holds a batch.
    """
    env = gym.make(env_id)
    env.action_space.seed(seed)  # the warm-up's random actions
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = make_agent(obs_dim, act_dim, env.action_space.low, env.action_space.high, config, seed=seed)
    buffer = ex02_replay_buffer.ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=seed)
    if noise is None:
        noise = make_noise(config, act_dim, seed=seed)
    # Hint: obs, _ = env.reset(seed=seed) once, before the loop; warm-up actions are env.action_space.sample().
    # Pitfall: store `terminated`, never `terminated or truncated`: Pendulum never terminates, and the state after
    #   its time limit still has a value, so those transitions must bootstrap.
    # Pitfall: after storing, obs = next_obs. When an episode ends (terminated or truncated), record its return,
    #   then reset the env AND the noise (OU noise has memory).
    raise NotImplementedError("Exercise 7.4: the loop: act, step, store, move on, reset at episode ends, update")


def evaluate(agent: Agent, env_id: str = "Pendulum-v1", episodes: int = 10, seed: int = 1_000_000) -> list[float]:
    """Returns of `episodes` episodes of the deterministic policy (no noise); episode i is reset with seed + i."""
    env = gym.make(env_id)
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(select_action(agent, obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return returns
