"""Step-by-step records of a training loop, for the graded tests of exercises 7 and 8.

A test runs the student's train() (or evaluate()) on instruments of the grader's own and records what happens, and
when, on one clock (the number of env steps done so far in that trace):

    TraceEnv         Pendulum's dynamics with its own time limit (EPISODE_STEPS) and one scheduled termination
                     (episode TERMINATING_EPISODE ends `terminated` after TERMINATING_STEP steps); records every reset
                     (its seed, the observation) and every step (the action the env received, what it returned)
    RecordingNoise   a noise object whose k-th draw is a fixed value; records each draw and each reset
    RecordingBuffer  a replay buffer that records every add and every sample (it samples the newest rows)
    recording_update an update function that records each call (the batch size) and changes nothing

The same instruments run the reference's loop in the grading process, so the two traces can be compared event by
event (autograder.graded.ex07_ddpg). `Trace.by_step()` groups a trace per clock value, so that the order of events
within one step (the noise reset before or after the env reset, say) does not matter.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium.envs.classic_control.pendulum import PendulumEnv

ENV_ID = "autograder/TracePendulum-v0"
EPISODE_STEPS = 60  # the trace env's time limit (truncated = True after this many steps)
TERMINATING_EPISODE = 1  # the trace's second episode (counted over all its envs) ends terminated ...
TERMINATING_STEP = 25  # ... after this many steps
LOW, HIGH = -1.0, 2.0  # the trace env's action bounds (asymmetric on purpose)

_current: list = []  # the Trace that envs made now record into


class Trace:
    """The events of one run, each a dict with "kind" and "c" (env steps done when it happened)."""

    def __init__(self):
        self.clock = 0
        self.episodes = 0  # episodes started, over every env of this trace
        self.envs = 0
        self.events: list[dict] = []

    def record(self, kind: str, **values) -> None:
        self.events.append({"kind": kind, "c": self.clock, **values})

    def __enter__(self) -> Trace:
        register()
        _current.append(self)
        return self

    def __exit__(self, *exc) -> None:
        _current.remove(self)


def by_step(events: list[dict], steps: int) -> list[dict]:
    """Events grouped per clock value c = 0 .. steps: {kind: [events]} for each (order within a step dropped)."""
    out: list[dict] = [{} for _ in range(steps + 1)]
    for e in events:
        c = int(e["c"])
        if 0 <= c <= steps:
            out[c].setdefault(e["kind"], []).append(e)
    return out


def _floats(x) -> list[float]:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return [float(v) for v in np.asarray(x, dtype=np.float64).reshape(-1)]


class TraceEnv(gym.Env):
    """Pendulum's dynamics, bounds [LOW, HIGH], truncated after EPISODE_STEPS, one scheduled termination."""

    metadata = {"render_modes": []}

    def __init__(self):
        self.inner = PendulumEnv()
        self.observation_space = self.inner.observation_space
        self.action_space = gym.spaces.Box(LOW, HIGH, shape=(1,), dtype=np.float32)
        self.trace: Trace = _current[-1]
        self.index = self.trace.envs
        self.trace.envs += 1
        self.t = 0
        self.episode = -1
        self.running = False

    def reset(self, *, seed=None, options=None):
        obs, info = self.inner.reset(seed=seed, options=options)
        self.episode = self.trace.episodes
        self.trace.episodes += 1
        self.t, self.running = 0, True
        self.trace.record("reset", env=self.index, seed=seed, obs=_floats(obs), episode=self.episode)
        return obs, info

    def step(self, action):
        executed = _floats(action)
        obs, reward, _, _, info = self.inner.step(np.asarray(action, dtype=np.float32))
        self.t += 1
        terminated = self.episode == TERMINATING_EPISODE and self.t == TERMINATING_STEP
        truncated = not terminated and self.t >= EPISODE_STEPS
        self.trace.record("step", env=self.index, action=executed, next_obs=_floats(obs), reward=_floats(reward)[0],
                          terminated=terminated, truncated=truncated, episode=self.episode, t=self.t,
                          after_end=not self.running)
        if terminated or truncated:
            self.running = False
        self.trace.clock += 1
        return obs, _floats(reward)[0], terminated, truncated, info


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point=TraceEnv, disable_env_checker=True)


class RecordingNoise:
    """A noise object (noise() -> (act_dim,), reset()) whose k-th draw is values[k]; records draws and resets."""

    def __init__(self, trace: Trace, act_dim: int = 1, seed: int = 0, n: int = 4096, sigma: float = 0.6):
        self.trace = trace
        self.values = np.random.default_rng(seed).normal(0.0, sigma, size=(n, act_dim))
        self.k = 0

    def __call__(self) -> np.ndarray:
        value = self.values[self.k % len(self.values)].copy()
        self.trace.record("noise", k=self.k, value=_floats(value))
        self.k += 1
        return value

    def reset(self) -> None:
        self.trace.record("noise_reset")


class RecordingBuffer:
    """A replay buffer that records every add; sample(n) returns the newest n rows as a Batch of float32 tensors."""

    def __init__(self, trace: Trace, batch_type=None):
        self.trace = trace
        self.rows: list[tuple] = []
        self.batch_type = batch_type

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, obs, action, reward, next_obs, terminated) -> None:
        row = (_floats(obs), _floats(action), _floats(reward), _floats(next_obs), _floats(terminated))
        self.rows.append(row)
        self.trace.record("add", obs=row[0], action=row[1], reward=row[2], next_obs=row[3], terminated=row[4])

    def sample(self, batch_size: int):
        self.trace.record("sample", batch_size=int(batch_size), size=len(self.rows))
        rows = self.rows[-int(batch_size):]
        columns = [torch.tensor([r[i] for r in rows], dtype=torch.float32) for i in range(5)]
        columns[2], columns[4] = columns[2].reshape(-1), columns[4].reshape(-1)
        return self.batch_type(*columns) if self.batch_type else tuple(columns)


def recording_update(trace: Trace):
    """An update(agent, batch, config) that records its call and the batch's size, and learns nothing."""

    def update(agent, batch, config):
        trace.record("update", rows=int(len(batch[0])))
        return {}

    return update
