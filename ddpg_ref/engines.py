"""The two engines behind the training loop: what learns, for N seeds at once, behind one small interface.

    "plain"    PlainEngine: N agents, each updated by its autograd update (agent.py's DDPG and TD3 as the notebooks
               teach them, and what the grader compares against; sac.py's SAC)
    "stacked"  stacked.StackedDDPG: the same N learners as stacked tensors with hand-written gradients, one
               batched update for all seeds (faster; equal to the plain engine up to float rounding)
    "auto"     the stacked engine for the algorithms it implements (STACKED_ALGOS: DDPG and TD3, with every
               option of DDPGConfig), else the plain one

The interface (Engine), with N seeds, M observations and B transitions per seed:
    act(obs, explore)  (N, M, obs_dim) -> (N, M, act_dim), seed i's policy on row i: deterministic, or with
                  explore=True as it acts while training (DDPG and TD3: mu(s) plus the seed's exploration noise)
    update(batch) a Batch whose fields are (N, B, ...) -> per-seed detached losses, each (N,)
    sync()        the N DDPGAgents holding the current state (to checkpoint, evaluate or return them)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
import torch

from ddpg_ref.agent import DDPGAgent
from ddpg_ref.buffer import Batch
from ddpg_ref.config import DDPGConfig
from ddpg_ref.sac import SACAgent

Agent = DDPGAgent | SACAgent  # one seed's learner: DDPG and TD3 (agent.py), SAC (sac.py)

ENGINES = ("auto", "plain", "stacked")
STACKED_ALGOS = ("ddpg", "td3")  # the updates stacked.StackedDDPG writes out by hand


class Engine(Protocol):
    name: str

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray: ...

    def update(self, batch: Batch) -> dict[str, torch.Tensor]: ...

    def sync(self) -> list[Agent]: ...


class PlainEngine:
    """N agents (DDPGAgent or SACAgent) side by side: act and update call each in turn (N = 1: the ordinary run)."""

    name = "plain"

    def __init__(self, agents: Sequence[Agent]):
        self.agents = list(agents)

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """(N, M, obs_dim) -> (N, M, act_dim): agent i's policy on row i."""
        return np.stack([agent.act(rows, explore) for agent, rows in zip(self.agents, obs, strict=True)])

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """Fields (N, B, ...) -> losses (N,): agent i updates on its own batch, row i."""
        infos = [agent.update(Batch(*(field[i] for field in batch))) for i, agent in enumerate(self.agents)]
        return {key: torch.stack([info[key] for info in infos]) for key in infos[0]}

    def sync(self) -> list[Agent]:
        return self.agents


def resolve_engine(name: str, config: DDPGConfig) -> str:
    """ "auto" -> "stacked" for the algorithms it implements, else "plain"; an impossible choice is an error."""
    if name not in ENGINES:
        raise ValueError(f"unknown engine {name!r}; valid engines: {', '.join(ENGINES)}")
    if name == "auto":
        return "stacked" if config.algo in STACKED_ALGOS else "plain"
    if name == "stacked" and config.algo not in STACKED_ALGOS:
        raise ValueError(f"the stacked engine does not implement {config.algo}; use engine='plain'")
    return name


def make_agent(
    obs_dim: int, act_dim: int, action_low, action_high, config: DDPGConfig, seed: int | None = None
) -> Agent:
    """The learner the config's algorithm needs: SACAgent for SAC, DDPGAgent for DDPG and TD3."""
    kind = SACAgent if config.algo == "sac" else DDPGAgent
    return kind(obs_dim, act_dim, action_low, action_high, config, seed=seed)


def make_engine(name: str, agents: Sequence[Agent]) -> Engine:
    """The engine `name` ("plain" or "stacked", after resolve_engine) over these agents, starting from their state."""
    if name == "stacked":
        from ddpg_ref.stacked import StackedDDPG

        return StackedDDPG(agents)
    return PlainEngine(agents)
