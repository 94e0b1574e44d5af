"""Playing whole episodes of a policy: the one episode loop that every evaluation, animation and benchmark uses.

    make_env(env_id)                           gym.make, with a clear error for spaces DDPG cannot handle
    play_episodes(env_id, seeds, policy)       one episode per seed, all side by side -> Episodes
    EVAL_SEED                                  the evaluation's episode i starts from env.reset(seed=EVAL_SEED + i)

The episodes run in lockstep, so the policy is called once per time step on the observations of all of them,
(M, obs_dim) -> (M, act_dim): one forward pass of a network for M episodes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

EVAL_SEED = 1_000_000  # evaluation episode i is reset with seed EVAL_SEED + i, whatever the training seed

Policy = Callable[[np.ndarray], np.ndarray]  # observations (M, obs_dim) -> actions (M, act_dim)


def make_env(env_id: str, **env_kwargs) -> gym.Env:
    """gym.make with a clear error for action spaces DDPG cannot handle."""
    env = gym.make(env_id, **env_kwargs)
    if not isinstance(env.action_space, gym.spaces.Box) or len(env.action_space.shape) != 1:
        env.close()
        raise ValueError(f"{env_id}: DDPG needs a continuous (Box) 1-D action space, got {env.action_space}")
    if not isinstance(env.observation_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
        env.close()
        raise ValueError(
            f"{env_id}: this implementation needs a flat Box observation space, got {env.observation_space}"
        )
    return env


@dataclass
class Episodes:
    """What play_episodes saw, one entry per episode (M of them)."""

    returns: np.ndarray  # (M,) the undiscounted return sum_t r_t
    discounted: np.ndarray  # (M,) the discounted return sum_t gamma^t r_t
    lengths: np.ndarray  # (M,) steps until terminated or truncated (or max_steps)
    observations: list[np.ndarray] = field(default_factory=list, repr=False)  # with record=True: (T_i, obs_dim) each
    actions: list[np.ndarray] = field(default_factory=list, repr=False)  # with record=True: (T_i, act_dim) each
    frames: list[list[np.ndarray]] = field(default_factory=list, repr=False)  # with render: T_i images each


def play_episodes(
    env_id: str,
    seeds: Sequence[int],
    policy: Policy,
    env_kwargs: dict | None = None,
    gamma: float = 1.0,
    max_steps: int | None = None,
    record: bool = False,
    render: Callable[[gym.Env], np.ndarray] | None = None,
) -> Episodes:
    """Play one episode per seed (episode i starts from env.reset(seed=seeds[i])), all side by side.

    policy maps the observations of all M episodes, (M, obs_dim), to their actions, (M, act_dim); it is called once
    per time step, also for episodes that have ended (their actions are ignored). An episode ends when the env says
    terminated or truncated, or after max_steps steps. record=True keeps every observation seen and action taken.
    render: a function env -> image, called before every step to keep a frame (the envs are then made with
    render_mode="rgb_array"), e.g. lambda env: env.render().
    The envs are closed at the end, whatever happens.
    """
    kwargs = dict(env_kwargs or {}, **({"render_mode": "rgb_array"} if render is not None else {}))
    envs = [make_env(env_id, **kwargs) for _ in seeds]
    m = len(envs)
    returns, discounted, discount = np.zeros(m), np.zeros(m), np.ones(m)
    lengths, running = np.zeros(m, dtype=int), np.ones(m, dtype=bool)
    observations: list[list[np.ndarray]] = [[] for _ in envs]
    actions_taken: list[list[np.ndarray]] = [[] for _ in envs]
    frames: list[list[np.ndarray]] = [[] for _ in envs]
    try:
        obs = np.stack([env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])
        while running.any():
            actions = np.asarray(policy(obs))
            for i in np.flatnonzero(running):
                if render is not None:
                    frames[i].append(render(envs[i]))
                if record:
                    observations[i].append(obs[i].copy())
                    actions_taken[i].append(np.asarray(actions[i]).copy())
                obs[i], reward, terminated, truncated, _ = envs[i].step(actions[i])
                returns[i] += reward
                discounted[i] += discount[i] * reward
                discount[i] *= gamma
                lengths[i] += 1
                running[i] = not (terminated or truncated or lengths[i] == max_steps)
    finally:
        for env in envs:
            env.close()
    return Episodes(
        returns,
        discounted,
        lengths,
        [np.stack(o) for o in observations] if record else [],
        [np.stack(a) for a in actions_taken] if record else [],
        frames if render is not None else [],
    )
