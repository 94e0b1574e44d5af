"""Checkpoints: everything one seed's run needs to continue exactly, in one versioned file.

    TrainState                     what a checkpoint holds (a dataclass)
    save(path, state)              write it atomically (temp file, then rename): an interrupted save loses nothing
    load(path)                     read it back, with a CheckpointError if it is missing, corrupt or not ours
    check_fits(state, ...)         refuse a checkpoint from another env or config, naming the difference
    restore(state, agent, buffer, env, generator) -> (env, obs)   put the saved state into freshly built objects
    load_agent(path)               the trained agent in a checkpoint, ready to act

Checkpoints hold pickled Python objects (the env mid-episode): only load files you made or trust.
"""

from __future__ import annotations

import dataclasses
import io
import os
import pickle
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from ddpg_ref.buffer import ReplayBuffer
from ddpg_ref.config import DDPGConfig
from ddpg_ref.engines import Agent, make_agent

FORMAT = "ddpg_ref-checkpoint"
VERSION = 2  # 2: the TrainState fields at the top level; 1 kept the loop counters in a dict "loop" (still read)


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used: corrupt, not ours, or from another env or config."""


@dataclass
class TrainState:
    """One seed's run at the end of an env step: the learner, its data, the env, and the loop's counters."""

    env_id: str
    env_kwargs: dict
    config: dict  # DDPGConfig.to_dict()
    obs_dim: int
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    agent: dict  # the agent's state_dict(): weights, targets, optimiser moments, noise, update count
    buffer: dict  # ReplayBuffer.state_dict()
    torch_rng: torch.Tensor  # the seed's torch generator (TD3's target noise), for an exact resume
    env_state: bytes | None  # the env pickled mid-episode; None if it cannot be (resume starts a new episode)
    obs: np.ndarray  # the observation the next step acts on
    step: int = 0  # env steps done
    episode: int = 0  # episodes finished
    episode_return: float = 0.0  # return of the episode in progress so far
    elapsed: float = 0.0  # seconds of training so far (the clock of metrics.csv's time_s)
    metrics: list[dict] = field(default_factory=list)  # the rows of metrics.csv so far


def pickle_env(env: gym.Env) -> bytes | None:
    """The env mid-episode (its state and RNG), or None for an env that cannot be pickled."""
    try:
        return pickle.dumps(env)
    except Exception:
        return None


def save(path: str | Path, state: TrainState) -> None:
    """Write atomically (temp file, then rename) so an interrupted save never leaves a corrupt checkpoint."""
    path = Path(path)
    payload = {"format": FORMAT, "version": VERSION, **dataclasses.asdict(state)}
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load(path: str | Path) -> TrainState:
    """Read a checkpoint, with a clear CheckpointError if it is missing, corrupt, not ours or of an unknown version."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint file at {path}")
    try:
        with open(path, "rb") as f:
            payload = torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=False)
    except Exception as e:
        raise CheckpointError(f"{path} is corrupt or not a ddpg_ref checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a ddpg_ref checkpoint (no '{FORMAT}' marker)")
    version = payload.pop("version", None)
    if version == 1:
        payload.update(payload.pop("loop"))  # step, episode, episode_return, elapsed
    elif version != VERSION:
        raise CheckpointError(f"{path} has checkpoint version {version}, this code reads versions 1 and {VERSION}")
    payload.pop("format")
    names = {f.name for f in dataclasses.fields(TrainState)}
    try:
        return TrainState(**{k: v for k, v in payload.items() if k in names})
    except TypeError as e:
        raise CheckpointError(f"{path} lacks part of a training state ({e})") from None


def check_fits(state: TrainState, config: DDPGConfig, env_id: str, env_kwargs: dict, path: str | Path) -> None:
    """Raise a CheckpointError naming the difference if the run in `state` was not this env and config."""
    if state.env_id != env_id or state.env_kwargs != env_kwargs:
        raise CheckpointError(
            f"{path} was trained on {state.env_id} {state.env_kwargs or ''}, "
            f"not on {env_id} {env_kwargs or ''}; use another --out directory"
        )
    saved = DDPGConfig.from_dict(state.config)
    if saved != config:
        diff = {k: (v, getattr(config, k)) for k, v in saved.to_dict().items()
                if k != "name" and getattr(config, k) != getattr(saved, k)}  # fmt: skip
        raise CheckpointError(
            f"{path} was trained with a different config (saved vs now: {diff}); "
            "resume with the same preset and options"
        )


def restore(
    state: TrainState, agent: Agent, buffer: ReplayBuffer, env: gym.Env, generator: torch.Generator, path: Path
) -> tuple[gym.Env, np.ndarray]:
    """Load the saved agent, buffer and torch generator into freshly built ones; returns the env and observation
    to go on with (the saved env mid-episode, or, for an env that could not be pickled, a fresh episode)."""
    try:
        agent.load_state_dict(state.agent)
        buffer.load_state_dict(state.buffer)
    except (KeyError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"{path}: the saved agent does not fit this env ({type(e).__name__}: {e})") from None
    generator.set_state(state.torch_rng)
    if state.env_state is None:
        warnings.warn(f"{state.env_id} could not be saved mid-episode; the resumed run starts a new episode",
                      stacklevel=3)  # fmt: skip
        agent.start_episode()
        return env, env.reset()[0]
    env.close()
    return pickle.loads(state.env_state), state.obs


def load_agent(path: str | Path, device: str = "auto") -> tuple[Agent, dict]:
    """The trained agent in a checkpoint, ready to act, and the checkpoint's metadata (env_id, env_kwargs, config,
    step)."""
    state = load(path)
    try:
        config = DDPGConfig.from_dict(state.config).replace(device=device)
        agent = make_agent(state.obs_dim, state.act_dim, state.action_low, state.action_high, config)
        agent.load_state_dict(state.agent, weights_only=True)
    except (KeyError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"{path}: the saved agent does not load ({type(e).__name__}: {e})") from None
    meta = {"env_id": state.env_id, "env_kwargs": state.env_kwargs, "config": state.config, "step": state.step}
    return agent, meta
