"""ddpg_ref: a tested reference implementation of DDPG (with TD3 as flags) for the DDPG-from-scratch course.

The pieces, each in its own small module:
    envs/pendulum.py  PymunkPendulumEnv ("ddpg_ref/PymunkPendulum-v0")
    envs/drawing.py   draw_pendulum(): a frame of the rod and its torque
    buffer.py         ReplayBuffer, Batch
    networks.py       Actor, Critic
    noise.py          GaussianNoise, OrnsteinUhlenbeckNoise
    targets.py        soft_update, hard_update
    losses.py         td_target, critic_loss, actor_loss
    config.py         DDPGConfig, preset(), with_algo(), ALGORITHMS (TD3 as DDPG's config plus three differences)
    agent.py          DDPGAgent, ddpg_update(), td3_update()
    train.py          train(), train_seeds(), evaluate(): the training loop, once, for one seed or many
    engines.py        the two engines the loop runs: "plain" (agent.py, autograd) and "stacked" (stacked.py)
    stacked.py        StackedDDPG: N seeds' networks as stacked tensors, gradients by hand (the fast engine)
    speed.py          the only calls of private torch APIs, each with a public fallback
    rollout.py        play_episodes(): the one episode loop (evaluation, animations, benchmarks)
    checkpoint.py     TrainState, save(), load(), load_agent(): versioned checkpoints
    metrics.py        metrics.csv: its columns, writer and reader
    plots.py          learning curves, GIFs, Q-value maps
"""

import ddpg_ref.envs  # noqa: F401  (registers the Pymunk pendulum with gymnasium)
from ddpg_ref.agent import DDPGAgent
from ddpg_ref.buffer import Batch, ReplayBuffer
from ddpg_ref.checkpoint import CheckpointError, load_agent
from ddpg_ref.config import PRESETS, DDPGConfig, preset, with_algo
from ddpg_ref.losses import actor_loss, critic_loss, td_target
from ddpg_ref.networks import Actor, Critic
from ddpg_ref.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_ref.targets import hard_update, soft_update
from ddpg_ref.train import TrainResult, evaluate, train, train_seeds

__all__ = [
    "Actor",
    "Batch",
    "CheckpointError",
    "Critic",
    "DDPGAgent",
    "DDPGConfig",
    "GaussianNoise",
    "OrnsteinUhlenbeckNoise",
    "PRESETS",
    "ReplayBuffer",
    "TrainResult",
    "actor_loss",
    "critic_loss",
    "evaluate",
    "hard_update",
    "load_agent",
    "preset",
    "soft_update",
    "td_target",
    "train",
    "train_seeds",
    "with_algo",
]
__version__ = "0.1.0"
