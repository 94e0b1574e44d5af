"""train() and evaluate(): the DDPG loop, top to bottom, with evaluation, metrics, checkpoints and exact resume.

The loop (Lillicrap et al., 2016, Algorithm 1, with the modern warm-up of uniform random actions):

    for each env step:
        a = uniform random action               (first learning_starts steps)
          = clip(mu(s) + noise, low, high)      (afterwards)
        s', r, terminated, truncated = env.step(a)
        store (s, a, r, s', terminated)         (truncated is NOT stored: a time limit is not a terminal state)
        s = s'; on episode end: reset env and noise
        sample a batch, update critic(s), actor and targets
        every eval_every steps: evaluate the deterministic policy on fixed seeds
"""

from __future__ import annotations

import csv
import io
import math
import os
import pickle
import signal
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm  # the plain bar: tqdm.auto wants ipywidgets in notebooks

import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0)
from ddpg_ref.agent import DDPGAgent
from ddpg_ref.buffer import ReplayBuffer
from ddpg_ref.config import DDPGConfig, preset

METRIC_FIELDS = (
    "step",
    "episode",
    "episode_return",
    "eval_mean",
    "eval_std",
    "critic_loss",
    "actor_loss",
    "mean_q",
    "time_s",
)
CHECKPOINT_FORMAT = "ddpg_ref-checkpoint"
CHECKPOINT_VERSION = 1
EVAL_SEED = 1_000_000  # evaluation episode i is reset with seed EVAL_SEED + i, whatever the training seed


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used: corrupt, not ours, or from another env or config."""


@dataclass
class TrainResult:
    """What train() returns."""

    agent: DDPGAgent
    metrics: list[dict] = field(repr=False)  # the rows of metrics.csv
    final_returns: list[float]  # per-episode returns of the final evaluation
    steps: int  # env steps done
    wall_time: float  # seconds of this call
    out_dir: Path | None = None
    interrupted: bool = False  # True when stopped by Ctrl-C (a checkpoint was saved)

    @property
    def final_mean(self) -> float:
        return float(np.mean(self.final_returns)) if self.final_returns else math.nan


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


def evaluate(
    agent_or_checkpoint: DDPGAgent | str | Path,
    env_id: str | None = None,
    episodes: int = 20,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
) -> list[float]:
    """Returns of `episodes` episodes of the deterministic policy mu(s) (no noise); episode i uses seed + i.

    All episodes run side by side in lockstep, so the actor is called once per time step on a batch (N, obs_dim).
    """
    if isinstance(agent_or_checkpoint, DDPGAgent):
        agent = agent_or_checkpoint
        if env_id is None:
            raise ValueError("evaluate: pass env_id when evaluating an agent object")
    else:
        agent, meta = load_agent(agent_or_checkpoint)
        env_id = env_id or meta["env_id"]
        env_kwargs = meta["env_kwargs"] if env_kwargs is None else env_kwargs
    envs = [make_env(env_id, **(env_kwargs or {})) for _ in range(episodes)]
    return lockstep_returns(envs, [seed + i for i in range(episodes)], agent.act).tolist()


def lockstep_returns(envs: list[gym.Env], seeds: list[int], policy) -> np.ndarray:
    """Play one episode in each env (env i reset with seeds[i]) side by side; returns their returns, shape (M,).

    policy maps the observations of all M envs, (M, obs_dim), to their actions, (M, act_dim); it is called once per
    time step, also for envs whose episode has ended (their actions are ignored). The envs are closed at the end.
    """
    obs = np.stack([env.reset(seed=s)[0] for env, s in zip(envs, seeds)])
    returns = np.zeros(len(envs))
    running = np.ones(len(envs), dtype=bool)
    while running.any():
        actions = policy(obs)
        for i in np.flatnonzero(running):
            obs[i], reward, terminated, truncated, _ = envs[i].step(actions[i])
            returns[i] += reward
            running[i] = not (terminated or truncated)
    for env in envs:
        env.close()
    return returns


def train(
    config: DDPGConfig | str | None = None,
    env_id: str = "Pendulum-v1",
    steps: int = 20_000,
    seed: int = 0,
    out_dir: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    env_kwargs: dict | None = None,
) -> TrainResult:
    """Train DDPG (or TD3, per the config) for `steps` env steps.

    With out_dir, writes out_dir/metrics.csv as it goes and out_dir/checkpoint.pt every checkpoint_every steps,
    at the end, and on Ctrl-C. resume=True continues exactly from out_dir/checkpoint.pt (same numbers as an
    uninterrupted run). Returns a TrainResult.
    """
    config = preset(config) if isinstance(config, str) else (config or preset("pendulum"))
    env_kwargs = dict(env_kwargs or {})
    out_dir = Path(out_dir) if out_dir is not None else None
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    torch.set_num_threads(config.torch_threads)
    # Adam's moments for weights whose gradient has died out decay below 1e-38 (denormals), where CPU arithmetic is
    # many times slower; flushing them to zero changes no result we report (benchmarks/speed.py, last table).
    torch.set_flush_denormal(True)
    started = time.perf_counter()

    # Seeding: torch (weights, TD3 noise), a NumPy Generator each for the buffer and the noise, the env, its actions.
    torch.manual_seed(seed)
    buffer_seed, noise_seed = np.random.SeedSequence(seed).generate_state(2)
    env = make_env(env_id, **env_kwargs)
    env.action_space.seed(seed)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = DDPGAgent(obs_dim, act_dim, env.action_space.low, env.action_space.high, config, seed=int(noise_seed))
    buffer = ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=int(buffer_seed), device=str(agent.device))
    obs, _ = env.reset(seed=seed)
    loop = {"step": 0, "episode": 0, "episode_return": 0.0, "elapsed": 0.0}
    metrics: list[dict] = []
    checkpoint = out_dir / "checkpoint.pt" if out_dir else None
    if resume:
        if checkpoint is None or not checkpoint.exists():
            raise FileNotFoundError(f"resume: no checkpoint at {checkpoint}; train without --resume first")
        env, obs, loop, metrics = _restore(checkpoint, agent, buffer, env, config, env_id, env_kwargs)
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
        _write_metrics(out_dir / "metrics.csv", metrics)

    def save() -> None:
        if checkpoint:
            _save_checkpoint(checkpoint, agent, buffer, env, obs, loop, metrics, config, env_id, env_kwargs)

    sums = {"critic_loss": 0.0, "actor_loss": 0.0, "mean_q": 0.0}  # summed since the last metrics row
    counts = {"critic_loss": 0, "actor_loss": 0, "mean_q": 0}
    first_step, t0 = loop["step"], time.perf_counter() - loop["elapsed"]
    final_returns: list[float] = []
    bar = tqdm(
        total=steps,
        initial=first_step,
        disable=not progress,
        unit="step",
        dynamic_ncols=True,
        desc=f"{config.algo} {env_id} seed {seed}",
    )
    stop = _StopOnCtrlC()
    with stop:
        for step in range(first_step, steps):
            # 1. Act: uniform random while warming up, then the policy plus exploration noise.
            if step < config.learning_starts:
                action = env.action_space.sample()
            else:
                action = agent.act(obs, explore=True)
                if not np.all(np.isfinite(action)):
                    raise ValueError(f"step {step}: the actor produced a non-finite action {action}: training has "
                                     "diverged (try lower learning rates); the last checkpoint and metrics are kept")
            next_obs, reward, terminated, truncated, _ = env.step(action)
            # 2. Store. Pitfall: only `terminated` ends the bootstrap; a time-limit truncation is not terminal,
            #    and next_obs is the real next observation even on the last step of an episode.
            buffer.add(obs, action, reward, next_obs, terminated)
            loop["episode_return"] += float(reward)
            obs = next_obs  # Pitfall: easy to forget; without it the agent keeps acting on the first observation.
            row: dict = {}
            if terminated or truncated:
                loop["episode"] += 1
                row["episode_return"] = loop["episode_return"]
                bar.set_postfix_str(f"return {loop['episode_return']:.0f}" + _eval_note(metrics))
                obs, _ = env.reset()
                agent.noise.reset()  # Pitfall: OU noise carries state; start every episode from mu.
                loop["episode_return"] = 0.0
            # 3. Learn.
            if step + 1 >= config.learning_starts and len(buffer) >= config.batch_size:
                for _ in range(config.updates_per_step):
                    info = agent.update(buffer.sample(config.batch_size))
                    for key, value in info.items():
                        if not torch.isnan(value):
                            sums[key] += value
                            counts[key] += 1
            loop["step"] = step + 1
            # 4. Evaluate, log, checkpoint.
            if (config.eval_every and loop["step"] % config.eval_every == 0) or loop["step"] == steps:
                final_returns = evaluate(agent, env_id, config.eval_episodes, env_kwargs=env_kwargs)
                row["eval_mean"], row["eval_std"] = float(np.mean(final_returns)), float(np.std(final_returns))
            if row:
                loop["elapsed"] = time.perf_counter() - t0
                row.update(step=loop["step"], episode=loop["episode"], time_s=round(loop["elapsed"], 3))
                for key in sums:
                    if counts[key]:
                        row[key] = float(sums[key] / counts[key])
                    sums[key], counts[key] = 0.0, 0
                metrics.append(row)
                if out_dir:
                    _append_metrics(out_dir / "metrics.csv", row)
            bar.update(1)
            if stop.requested:
                break
            if config.checkpoint_every and loop["step"] % config.checkpoint_every == 0 and loop["step"] < steps:
                loop["elapsed"] = time.perf_counter() - t0
                save()
    bar.close()
    loop["elapsed"] = time.perf_counter() - t0
    save()
    env.close()
    if loop["step"] < steps:  # stopped early: no final evaluation
        final_returns = []
    if stop.requested:
        print(
            f"\nInterrupted at step {loop['step']}: checkpoint and metrics saved in {out_dir}; continue with --resume."
            if out_dir
            else f"\nInterrupted at step {loop['step']}."
        )
    return TrainResult(
        agent, metrics, final_returns, loop["step"], time.perf_counter() - started, out_dir, stop.requested
    )


def _eval_note(metrics: list[dict]) -> str:
    last = next((r for r in reversed(metrics) if "eval_mean" in r), None)
    return f", eval {last['eval_mean']:.0f}" if last else ""


class _StopOnCtrlC:
    """The first Ctrl-C asks the loop to stop after the current step (so a checkpoint is consistent);
    a second one interrupts at once. Only active in the main thread."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def _handler(self, signum, frame):
        self.requested = True
        signal.signal(signal.SIGINT, self._previous or signal.default_int_handler)

    def __enter__(self):
        try:
            self._previous = signal.signal(signal.SIGINT, self._handler)
        except ValueError:  # not the main thread: leave Ctrl-C alone
            self._previous = None
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


# ----- metrics.csv -----------------------------------------------------------------------------------------------


def _write_metrics(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, METRIC_FIELDS)
        writer.writeheader()
        writer.writerows(rows)


def _append_metrics(path: Path, row: dict) -> None:
    with open(path, "a", newline="") as f:
        csv.DictWriter(f, METRIC_FIELDS).writerow(row)


# ----- checkpoints -----------------------------------------------------------------------------------------------


def _save_checkpoint(
    path: Path,
    agent: DDPGAgent,
    buffer: ReplayBuffer,
    env: gym.Env,
    obs: np.ndarray,
    loop: dict,
    metrics: list[dict],
    config: DDPGConfig,
    env_id: str,
    env_kwargs: dict,
    torch_rng: torch.Tensor | None = None,
) -> None:
    """Write atomically (temp file, then rename) so an interrupted save never leaves a corrupt checkpoint.

    torch_rng: the torch RNG state to store (default: the global one; multiseed.py passes each seed's own)."""
    try:
        env_state = pickle.dumps(env)  # the env mid-episode (its state and RNG), for an exact resume
    except Exception:  # some envs cannot be pickled; resume then starts a fresh episode
        env_state = None
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "config": config.to_dict(),
        "obs_dim": agent.obs_dim,
        "act_dim": agent.act_dim,
        "action_low": agent.action_low,
        "action_high": agent.action_high,
        "agent": agent.state_dict(),
        "buffer": buffer.state_dict(),
        "torch_rng": torch.get_rng_state() if torch_rng is None else torch_rng,
        "env_state": env_state,
        "obs": obs,
        "loop": dict(loop),
        "metrics": list(metrics),
    }
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def read_checkpoint(path: str | Path) -> dict:
    """Load a checkpoint file, with a clear CheckpointError if it is missing, corrupt or not ours.

    Checkpoints hold pickled Python objects: only load files you made or trust.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint file at {path}")
    try:
        with open(path, "rb") as f:
            payload = torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=False)
    except Exception as e:
        raise CheckpointError(f"{path} is corrupt or not a ddpg_ref checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a ddpg_ref checkpoint (no '{CHECKPOINT_FORMAT}' marker)")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint version {payload.get('version')}, this code reads version {CHECKPOINT_VERSION}"
        )
    return payload


def load_agent(path: str | Path, device: str = "auto") -> tuple[DDPGAgent, dict]:
    """The trained agent in a checkpoint, ready to act, and the checkpoint's metadata (env_id, config, ...)."""
    payload = read_checkpoint(path)
    try:
        config = DDPGConfig.from_dict(payload["config"]).replace(device=device)
        agent = DDPGAgent(payload["obs_dim"], payload["act_dim"], payload["action_low"], payload["action_high"], config)
        agent.load_state_dict(payload["agent"], weights_only=True)
    except (KeyError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"{path}: the saved agent does not load ({type(e).__name__}: {e})") from None
    meta = {k: payload[k] for k in ("env_id", "env_kwargs", "config", "loop")}
    return agent, meta


def _restore(
    path: Path, agent: DDPGAgent, buffer: ReplayBuffer, env: gym.Env, config: DDPGConfig, env_id: str, env_kwargs: dict
):
    """Put the saved state back into freshly built objects; refuse a checkpoint from another env or config."""
    payload = read_checkpoint(path)
    if payload["env_id"] != env_id or payload["env_kwargs"] != env_kwargs:
        raise CheckpointError(
            f"{path} was trained on {payload['env_id']} {payload['env_kwargs'] or ''}, "
            f"not on {env_id} {env_kwargs or ''}; use another --out directory"
        )
    saved = DDPGConfig.from_dict(payload["config"])
    if saved != config:
        diff = {
            k: (v, getattr(config, k))
            for k, v in saved.to_dict().items()
            if k != "name" and getattr(config, k) != getattr(saved, k)
        }
        raise CheckpointError(
            f"{path} was trained with a different config (saved vs now: {diff}); "
            "resume with the same preset and options"
        )
    try:
        agent.load_state_dict(payload["agent"])
        buffer.load_state_dict(payload["buffer"])
    except (KeyError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"{path}: the saved agent does not fit this env ({type(e).__name__}: {e})") from None
    torch.set_rng_state(payload["torch_rng"])
    obs = payload["obs"]
    if payload["env_state"] is not None:
        env.close()
        env = pickle.loads(payload["env_state"])
    else:
        warnings.warn(f"{env_id} could not be saved mid-episode; the resumed run starts a new episode", stacklevel=3)
        obs, _ = env.reset()
        agent.noise.reset()
    return env, obs, dict(payload["loop"]), list(payload["metrics"])
