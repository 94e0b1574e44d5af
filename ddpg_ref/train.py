"""The training loop, once, for one seed or many: train(), train_seeds() and evaluate().

The loop (Lillicrap et al., 2016, Algorithm 1, with the modern warm-up of uniform random actions), for each of N
seeds side by side (N = 1 is the ordinary run):

    for each env step:
        a = uniform random action               (first learning_starts steps)
          = clip(mu(s) + noise, low, high)      (afterwards)
        s', r, terminated, truncated = env.step(a)
        store (s, a, r, s', terminated)         (truncated is NOT stored: a time limit is not a terminal state)
        s = s'; on episode end: reset env and noise
        sample a batch, update critic(s), actor and targets
        every eval_every steps: evaluate the deterministic policy on fixed seeds

What learns is an engine (ddpg_ref/engines.py): "plain", the autograd DDPGAgent of the notebooks, or "stacked", the
same N learners as stacked tensors with hand-written gradients ("auto", the default, picks it where it applies).
Bookkeeping sits in small helpers below the loop: the per-seed Run, LossMeans, checkpoints, Ctrl-C.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0)
from ddpg_ref import checkpoint
from ddpg_ref.buffer import Batch, ReplayBuffer
from ddpg_ref.checkpoint import CheckpointError, TrainState, load_agent
from ddpg_ref.config import DDPGConfig, preset
from ddpg_ref.engines import Agent, Engine, make_agent, make_engine, resolve_engine
from ddpg_ref.metrics import UPDATE_MEANS, append_metrics, rows_to_columns, write_metrics
from ddpg_ref.progress import Progress, in_notebook
from ddpg_ref.rollout import EVAL_SEED, make_env, play_episodes

__all__ = ["CheckpointError", "EVAL_SEED", "TrainResult", "evaluate", "load_agent", "make_env", "train", "train_seeds"]


@dataclass
class TrainResult:
    """What train() returns (train_seeds: one per seed)."""

    agent: Agent
    metrics: list[dict] = field(repr=False)  # the rows of metrics.csv
    final_returns: list[float]  # per-episode returns of the final evaluation
    steps: int  # env steps done
    wall_time: float  # seconds of this call (train_seeds: of the whole call, all seeds)
    out_dir: Path | None = None
    interrupted: bool = False  # True when stopped by Ctrl-C (a checkpoint was saved)
    engine: str = "plain"  # which engine ran: "plain" or "stacked"

    @property
    def final_mean(self) -> float:
        return float(np.mean(self.final_returns)) if self.final_returns else math.nan


def evaluate(
    agent_or_checkpoint: Agent | str | Path,
    env_id: str | None = None,
    episodes: int = 20,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
) -> list[float]:
    """Returns of `episodes` episodes of the deterministic policy mu(s) (no noise); episode i uses seed + i."""
    if not isinstance(agent_or_checkpoint, str | Path):
        agent = agent_or_checkpoint
        if env_id is None:
            raise ValueError("evaluate: pass env_id when evaluating an agent object")
    else:
        agent, meta = load_agent(agent_or_checkpoint)
        env_id = env_id or meta["env_id"]
        env_kwargs = meta["env_kwargs"] if env_kwargs is None else env_kwargs
    return play_episodes(env_id, [seed + i for i in range(episodes)], agent.act, env_kwargs).returns.tolist()


def train(
    config: DDPGConfig | str | None = None,
    env_id: str = "Pendulum-v1",
    steps: int = 20_000,
    seed: int = 0,
    out_dir: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    env_kwargs: dict | None = None,
    engine: str = "auto",
) -> TrainResult:
    """Train DDPG (or TD3, per the config) for `steps` env steps: the training loop with one seed.

    With out_dir, writes out_dir/metrics.csv as it goes and out_dir/checkpoint.pt every checkpoint_every steps,
    at the end, and on Ctrl-C. resume=True continues exactly from out_dir/checkpoint.pt (same numbers as an
    uninterrupted run). engine: "auto", "plain" or "stacked" (see ddpg_ref/engines.py). Returns a TrainResult.
    """
    out_dirs = [Path(out_dir) if out_dir is not None else None]
    return training_loop(config, env_id, steps, [seed], out_dirs, resume, progress, env_kwargs, engine)[0]


def train_seeds(
    config: DDPGConfig | str | None = None,
    env_id: str = "Pendulum-v1",
    steps: int = 20_000,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    out_dir: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    env_kwargs: dict | None = None,
    engine: str = "auto",
) -> list[TrainResult]:
    """The training loop with several seeds side by side, in one process; one TrainResult per seed, in order.

    With out_dir, seed s writes out_dir/seed_<s>/metrics.csv and checkpoint.pt, the same files train() writes (so
    one of them can be evaluated, plotted, or resumed alone with train(seed=s, out_dir=out_dir/seed_<s>)).
    resume=True continues every seed exactly from its checkpoint.
    """
    seeds = [int(s) for s in seeds]
    out_dirs = [Path(out_dir) / f"seed_{s}" if out_dir is not None else None for s in seeds]
    return training_loop(config, env_id, steps, seeds, out_dirs, resume, progress, env_kwargs, engine)


def training_loop(
    config: DDPGConfig | str | None,
    env_id: str,
    steps: int,
    seeds: Sequence[int],
    out_dirs: Sequence[Path | None],
    resume: bool = False,
    progress: bool = True,
    env_kwargs: dict | None = None,
    engine: str = "auto",
) -> list[TrainResult]:
    """THE loop: N seeds, each with its own env, buffer, noise and learner, advanced one env step at a time."""
    config = preset(config) if isinstance(config, str) else (config or preset("pendulum"))
    env_kwargs = dict(env_kwargs or {})
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"train needs distinct seeds, got {list(seeds)}")
    engine_name = resolve_engine(engine, config)
    torch.set_num_threads(config.torch_threads)
    # Adam's moments for weights whose gradient has died out decay below 1e-38 (denormals), where CPU arithmetic is
    # many times slower; flushing them to zero changes no result we report (benchmarks/speed.py, last table).
    torch.set_flush_denormal(True)
    started = time.perf_counter()

    runs = [start_run(seed, config, env_id, env_kwargs, d) for seed, d in zip(seeds, out_dirs, strict=True)]
    if resume:
        resume_runs(runs, config, env_id, env_kwargs)
    for run in runs:
        if run.out_dir:
            run.out_dir.mkdir(parents=True, exist_ok=True)
            write_metrics(run.out_dir / "metrics.csv", run.metrics)
    learner = make_engine(engine_name, [run.agent for run in runs])
    losses = LossMeans(len(runs), runs[0].agent.device)
    first_step, t0 = runs[0].step, time.perf_counter() - runs[0].elapsed
    final_returns: list[list[float]] = [[] for _ in runs]
    bar = progress_bar(config, env_id, seeds, engine_name, steps, first_step, progress)
    stop = StopOnCtrlC()
    with stop:
        for step in range(first_step, steps):
            # 1. Act: uniform random while warming up, then the policies plus exploration noise.
            if step < config.learning_starts:
                actions = [run.env.action_space.sample() for run in runs]
            else:
                actions = list(learner.act(np.stack([run.obs for run in runs])[:, None, :], explore=True)[:, 0])
                check_finite(actions, step)
            # 2. Step and store, seed by seed.
            rows: list[dict] = [{} for _ in runs]
            for run, action, row in zip(runs, actions, rows):
                next_obs, reward, terminated, truncated, _ = run.env.step(action)
                # Pitfall: only `terminated` ends the bootstrap; a time-limit truncation is not terminal,
                #    and next_obs is the real next observation even on the last step of an episode.
                run.buffer.add(run.obs, action, reward, next_obs, terminated)
                run.episode_return += float(reward)
                run.obs = next_obs  # Pitfall: easy to forget; without it the agent keeps acting on the first obs.
                if terminated or truncated:
                    row["episode_return"] = run.end_episode()
            # 3. Learn: each seed's own batch, stacked (N, B, ...), one update of all N learners.
            if step + 1 >= config.learning_starts and len(runs[0].buffer) >= config.batch_size:
                for _ in range(config.updates_per_step):
                    samples = [run.buffer.sample(config.batch_size) for run in runs]
                    losses.add(learner.update(Batch(*(torch.stack(field) for field in zip(*samples)))))
            for run in runs:
                run.step = step + 1
            # 4. Evaluate, log, checkpoint.
            if (config.eval_every and (step + 1) % config.eval_every == 0) or step + 1 == steps:
                final_returns = evaluate_engine(learner, len(runs), env_id, config.eval_episodes, env_kwargs)
                for row, returns in zip(rows, final_returns):
                    row.update(eval_mean=float(np.mean(returns)), eval_std=float(np.std(returns)),
                               eval_min=float(np.min(returns)), eval_max=float(np.max(returns)))
            log_rows(runs, rows, losses, time.perf_counter() - t0, bar)
            bar.step()
            if stop.requested:
                break
            if config.checkpoint_every and (step + 1) % config.checkpoint_every == 0 and step + 1 < steps:
                save_checkpoints(runs, learner, config, env_id, env_kwargs, time.perf_counter() - t0)
    bar.close()
    save_checkpoints(runs, learner, config, env_id, env_kwargs, time.perf_counter() - t0)
    learner.sync()  # the agents returned hold the trained state
    for run in runs:
        run.env.close()
    done = runs[0].step
    if done < steps:  # stopped early: no final evaluation
        final_returns = [[] for _ in runs]
    if stop.requested:
        saved = out_dirs[0] if len(runs) == 1 else out_dirs[0] and out_dirs[0].parent
        print(f"\nInterrupted at step {done}"
              + (f": checkpoint and metrics saved in {saved}; continue with --resume." if saved else "."))
    wall = time.perf_counter() - started
    return [TrainResult(run.agent, run.metrics, final_returns[i], done, wall, run.out_dir, stop.requested, engine_name)
            for i, run in enumerate(runs)]  # fmt: skip


# ----- one seed's side of the loop --------------------------------------------------------------------------------


@dataclass
class Run:
    """One seed's env, learner, replay buffer and counters."""

    seed: int
    env: gym.Env
    agent: Agent
    buffer: ReplayBuffer
    obs: np.ndarray
    out_dir: Path | None
    step: int = 0  # env steps done
    episode: int = 0  # episodes finished
    episode_return: float = 0.0  # of the episode in progress
    elapsed: float = 0.0  # training seconds before this call (resume)
    metrics: list[dict] = field(default_factory=list)  # the rows of metrics.csv

    def end_episode(self) -> float:
        """Start the next episode; returns the return of the one that ended."""
        finished, self.episode, self.episode_return = self.episode_return, self.episode + 1, 0.0
        self.obs, _ = self.env.reset()
        self.agent.start_episode()  # Pitfall: OU noise carries state; start every episode from mu.
        return finished

    def checkpoint_path(self) -> Path:
        return self.out_dir / "checkpoint.pt"


def start_run(seed: int, config: DDPGConfig, env_id: str, env_kwargs: dict, out_dir: Path | None) -> Run:
    """Seed everything: torch (the weights), a NumPy Generator each for the buffer and the noise, the env and its
    action sampler, and the seed's own torch Generator for TD3's target noise (it goes on from where torch's global
    RNG stands after the weights, so one seed here gives the numbers torch's global RNG would)."""
    torch.manual_seed(seed)
    buffer_seed, noise_seed = np.random.SeedSequence(seed).generate_state(2)
    env = make_env(env_id, **env_kwargs)
    env.action_space.seed(seed)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = make_agent(obs_dim, act_dim, env.action_space.low, env.action_space.high, config, seed=int(noise_seed))
    agent.generator = torch.Generator(device=agent.device)
    if agent.device.type == "cpu":
        agent.generator.set_state(torch.get_rng_state())
    else:
        agent.generator.manual_seed(seed)
    buffer = ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=int(buffer_seed), device=str(agent.device))
    return Run(seed, env, agent, buffer, env.reset(seed=seed)[0], out_dir)


def resume_runs(runs: list[Run], config: DDPGConfig, env_id: str, env_kwargs: dict) -> None:
    """Put each run's checkpoint back into it; all must stand at the same step."""
    for run in runs:
        path = run.checkpoint_path() if run.out_dir else None
        if path is None or not path.exists():
            raise FileNotFoundError(f"resume: no checkpoint at {path}; train without --resume first")
        state = checkpoint.load(path)
        checkpoint.check_fits(state, config, env_id, env_kwargs, path)
        run.env, run.obs = checkpoint.restore(state, run.agent, run.buffer, run.env, run.agent.generator, path)
        run.step, run.episode, run.episode_return = state.step, state.episode, state.episode_return
        run.elapsed, run.metrics = state.elapsed, list(state.metrics)
    if len({run.step for run in runs}) > 1:
        raise CheckpointError("resume: the seeds' checkpoints stand at different steps "
                              f"({', '.join(f'seed {r.seed}: {r.step}' for r in runs)}); resume them one at a time")


def save_checkpoints(
    runs: list[Run], learner: Engine, config: DDPGConfig, env_id: str, env_kwargs: dict, elapsed: float
) -> None:
    """Each run's TrainState to its out_dir/checkpoint.pt (runs without an out_dir are not saved)."""
    if not any(run.out_dir for run in runs):
        return
    for run, agent in zip(runs, learner.sync()):
        if run.out_dir:
            checkpoint.save(run.checkpoint_path(), TrainState(
                env_id=env_id, env_kwargs=env_kwargs, config=config.to_dict(), obs_dim=agent.obs_dim,
                act_dim=agent.act_dim, action_low=agent.action_low, action_high=agent.action_high,
                agent=agent.state_dict(), buffer=run.buffer.state_dict(), torch_rng=agent.generator.get_state(),
                env_state=checkpoint.pickle_env(run.env), obs=run.obs, step=run.step, episode=run.episode,
                episode_return=run.episode_return, elapsed=elapsed, metrics=list(run.metrics),
            ))  # fmt: skip


# ----- bookkeeping -------------------------------------------------------------------------------------------------


class LossMeans:
    """Per seed, the sum and count of each loss since that seed's last metrics row. NaN values (the actor loss on
    TD3's steps without an actor update) are not counted."""

    KEYS = UPDATE_MEANS

    def __init__(self, n: int, device: torch.device):
        self.sums = {key: torch.zeros(n, device=device) for key in self.KEYS}
        self.counts = {key: torch.zeros(n, dtype=torch.long, device=device) for key in self.KEYS}

    def add(self, info: dict[str, torch.Tensor]) -> None:
        """info: each loss per seed, (N,)."""
        for key, value in info.items():
            ok = ~torch.isnan(value)
            self.sums[key] += torch.where(ok, value, 0.0)
            self.counts[key] += ok

    def take(self, i: int) -> dict[str, float]:
        """Seed i's means since its last row (losses with no value are left out), and start again from zero."""
        means = {}
        for key in self.KEYS:
            if self.counts[key][i]:
                means[key] = float(self.sums[key][i] / self.counts[key][i])
            self.sums[key][i], self.counts[key][i] = 0.0, 0
        return means


def log_rows(runs: list[Run], rows: list[dict], losses: LossMeans, elapsed: float, bar: Progress) -> None:
    """Complete every non-empty row (an episode ended and/or an evaluation ran), append it to metrics.csv, and show
    the progress (the mean over the seeds of the returns that just ended and of the evaluation)."""
    for i, (run, row) in enumerate(zip(runs, rows)):
        if not row:
            continue
        row.update(step=run.step, episode=run.episode, time_s=round(elapsed, 3), **losses.take(i))
        run.metrics.append(row)
        if run.out_dir:
            append_metrics(run.out_dir / "metrics.csv", row)
    ended = [row["episode_return"] for row in rows if "episode_return" in row]
    if ended:
        evals = [row.get("eval_mean") for row in reversed(runs[0].metrics) if "eval_mean" in row]
        bar.episode_ended(float(np.mean(ended)), evals[0] if evals else None)
    if "eval_mean" in rows[0]:
        means = [row["eval_mean"] for row in rows]
        spread = rows[0]["eval_std"] if len(rows) == 1 else float(np.std(means))
        bar.evaluated(runs[0].step, runs[0].episode, float(np.mean(means)), spread, elapsed)


def evaluate_engine(learner: Engine, n: int, env_id: str, episodes: int, env_kwargs: dict) -> list[list[float]]:
    """evaluate() for the engine's N policies at once: each plays the same `episodes` fixed episodes (episode j
    reset with EVAL_SEED + j), all N * episodes of them side by side. Returns one list of returns per seed."""

    def policy(obs: np.ndarray) -> np.ndarray:  # (N * episodes, obs_dim) -> one forward for every episode
        return learner.act(obs.reshape(n, episodes, -1)).reshape(n * episodes, -1)

    seeds = [EVAL_SEED + j for _ in range(n) for j in range(episodes)]
    return play_episodes(env_id, seeds, policy, env_kwargs).returns.reshape(n, episodes).tolist()


def check_finite(actions: list[np.ndarray], step: int) -> None:
    bad = [a for a in actions if not np.all(np.isfinite(a))]
    if bad:
        raise ValueError(f"step {step}: the actor produced a non-finite action {bad[0]}: training has diverged "
                         "(try lower learning rates); the last checkpoint and metrics are kept")


def progress_bar(config: DDPGConfig, env_id: str, seeds: Sequence[int], engine: str, steps: int, first: int,
                 progress: bool) -> Progress:  # fmt: skip
    """A bar in a terminal or notebook, a line per evaluation in a log (ddpg_ref/progress.py); nothing if not
    progress. With several seeds the evaluation shown is their mean, +- the spread across seeds."""
    which = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {','.join(map(str, seeds))}"
    return Progress(steps, first, f"{config.algo} {env_id} {which} ({engine} engine)", enabled=progress)


class StopOnCtrlC:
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


# ----- the notebooks' reference runs (ddpg_ref.studies) -----------------------------------------------------------


def start_values(agent: Agent, env_id: str, episodes: int, env_kwargs: dict | None = None) -> dict[str, float]:
    """The greedy policy from `episodes` fixed start states s0 (the evaluation's seeds): its mean return, the mean of
    the (first) critic's Q(s0, mu(s0)), and the mean measured discounted return G0 = sum_t gamma^t r_t."""
    seeds = [EVAL_SEED + i for i in range(episodes)]
    played = play_episodes(env_id, seeds, agent.act, env_kwargs, gamma=agent.config.gamma, record=True)
    with torch.no_grad():
        s0 = torch.as_tensor(np.stack([o[0] for o in played.observations]), device=agent.device)  # (E, obs_dim)
        q0 = agent.critic(s0, agent.actor(s0)).reshape(-1).cpu().numpy()  # (E,)
    return {"eval_mean": float(played.returns.mean()), "q0": float(q0.mean()), "g0": float(played.discounted.mean())}


def train_study(name: str, settings: dict):
    """ddpg_ref.studies.seed_runs' runs, trained here: the default engine with `settings` (studies.settings_of),
    and each seed's final greedy return, Q(s0, mu(s0)) and discounted return measured by start_values."""
    from ddpg_ref.studies import SeedRuns

    config = DDPGConfig.from_dict(settings["config"])
    started = time.perf_counter()
    results = train_seeds(config, env_id=settings["env"], steps=settings["steps"], seeds=settings["seeds"],
                          progress=in_notebook(), env_kwargs=settings["env_kwargs"])  # fmt: skip
    curves = {seed: rows_to_columns(r.metrics) for seed, r in zip(settings["seeds"], results)}
    finals = {seed: start_values(r.agent, settings["env"], config.eval_episodes, settings["env_kwargs"])
              for seed, r in zip(settings["seeds"], results)}  # fmt: skip
    seconds = time.perf_counter() - started
    source = (f"{name}: {len(settings['seeds'])} seeds x {settings['steps']} steps of the reference ({config.algo}, "
              f"{results[0].engine} engine), trained here in {seconds:.0f} s")
    return SeedRuns(name, settings, curves, finals, source)
