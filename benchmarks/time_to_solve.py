"""Benchmark: wall time and env steps until Pendulum-v1 is solved (deterministic eval mean >= -200).

    python -m benchmarks.time_to_solve                 # DDPG, seeds 0-4, 10k steps, the "pendulum" preset
    python -m benchmarks.time_to_solve --no-sb3        # skip Stable-Baselines3 even if it is installed
    python -m benchmarks.time_to_solve --algo sac --steps 20000 --no-side-by-side   # SAC (plain engine) against SB3's

"Solved at" is the first evaluation (every --eval-every steps, 20 fixed episodes, deterministic policy: the
train loop's own evaluation) whose mean return is >= -200; its time is the training loop's clock at that row, so
the evaluations before it count. Set-up (making the env and the networks, well under a second) does not.

Measured in one run, one configuration after the other (so each has the machine to itself, up to other users):
- plain, one seed at a time:     train(engine="plain"), the loop with the autograd agent the notebooks teach.
- stacked, one seed at a time:   train(engine="stacked"), the same loop with the hand-differentiated engine, N=1.
- plain / stacked, all seeds side by side: train_seeds(engine=...), one process; per seed the shared clock when
                                 it got there, and the wall time of all seeds together.
- SB3 DDPG:                      if stable-baselines3 is importable, its DDPG with the same hyperparameters (nets,
                                 lr, gamma, tau, batch, buffer, learning_starts, Gaussian noise 0.1 in [-1, 1]
                                 action units, one update per step, same torch thread count), one seed at a time,
                                 evaluated the same way (ddpg_ref.rollout.play_episodes on the same 20 episodes).
                                 It is not a dependency of this project: install it in a separate environment.
Prints Markdown tables and writes benchmarks/results/time_to_solve.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from benchmarks import write_table
from ddpg_ref import preset, train, train_seeds
from ddpg_ref.engines import STACKED_ALGOS
from ddpg_ref.rollout import EVAL_SEED, play_episodes

SOLVED = -200.0


def solved_at(metrics: list[dict], threshold: float = SOLVED) -> tuple[int | None, float | None]:
    """(env step, loop seconds) of the first evaluation row with eval_mean >= threshold, or (None, None)."""
    row = next((r for r in metrics if r.get("eval_mean", -np.inf) >= threshold), None)
    return (row["step"], row["time_s"]) if row else (None, None)


def evaluate_fn(act, env_id: str, episodes: int, seed: int = EVAL_SEED) -> list[float]:
    """train()'s evaluation for any act(obs batch) -> action batch: episode i reset with seed + i."""
    return play_episodes(env_id, [seed + i for i in range(episodes)], act).returns.tolist()


def run_sb3(config, env_id: str, steps: int, seed: int, eval_every: int) -> dict:
    """SB3's DDPG, TD3 or SAC (config.algo) with our hyperparameters; evaluated every eval_every steps like train()."""
    import stable_baselines3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    env = gym.make(env_id)
    act_dim = env.action_space.shape[0]

    class EvalEvery(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows: list[dict] = []
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every == 0:
                returns = evaluate_fn(
                    lambda o: self.model.predict(o, deterministic=True)[0], env_id, config.eval_episodes
                )
                self.rows.append(
                    {"step": self.num_timesteps, "eval_mean": float(np.mean(returns)),
                     "time_s": time.perf_counter() - self.t0}
                )  # fmt: skip
            return True

    common = dict(
        learning_rate=config.actor_lr,  # every net (and SAC's temperature); our preset has one rate for all
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=1,
        gradient_steps=config.updates_per_step,
        policy_kwargs={"net_arch": list(config.hidden)},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    noise = NormalActionNoise(np.zeros(act_dim), config.noise_sigma * np.ones(act_dim))
    if config.algo == "sac":  # explores by sampling; alpha from 1.0, tuned towards -dim(A) at the same rate
        model = stable_baselines3.SAC("MlpPolicy", env, ent_coef=f"auto_{config.init_alpha}", **common)
    elif config.algo == "td3":
        model = stable_baselines3.TD3("MlpPolicy", env, action_noise=noise, policy_delay=config.policy_delay,
                                      target_policy_noise=config.target_policy_noise,
                                      target_noise_clip=config.target_noise_clip, **common)  # fmt: skip
    else:
        model = stable_baselines3.DDPG("MlpPolicy", env, action_noise=noise, **common)
    callback = EvalEvery()
    callback.t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=callback)
    wall = time.perf_counter() - callback.t0
    step, t = solved_at(callback.rows)
    return {"seed": seed, "solved_step": step, "solved_s": t, "final": callback.rows[-1]["eval_mean"], "wall": wall}


def fmt(x, spec=".1f", missing="not solved"):
    return missing if x is None else format(x, spec)


def table(title: str, rows: list[dict], steps: int, n_runs: int = 1) -> tuple[list[str], float | None, float | None]:
    """A Markdown table of rows, and the medians; n_runs: how many seeds' env steps each row's wall time covers."""
    lines = [
        f"### {title}",
        "",
        "| seed | solved at env step | solved at (s) | final eval (20 ep.) | whole run (s) | env steps/s |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {fmt(r['solved_step'], 'd')} | {fmt(r['solved_s'])} | {r['final']:.1f} | "
            f"{r['wall']:.1f} | {n_runs * steps / r['wall']:.0f} |"
        )
    solved = [r for r in rows if r["solved_s"] is not None]
    # A seed that never got there counts as +infinity, so the median is honest about failures.
    med_s = statistics.median([r["solved_s"] if r["solved_s"] is not None else np.inf for r in rows])
    med_step = statistics.median([r["solved_step"] if r["solved_step"] is not None else np.inf for r in rows])
    med_s = None if not np.isfinite(med_s) else med_s
    med_step = None if not np.isfinite(med_step) else med_step
    lines += [
        f"| **median** | **{fmt(med_step, '.0f')}** | **{fmt(med_s)}** | "
        f"{statistics.median(r['final'] for r in rows):.1f} | {statistics.median(r['wall'] for r in rows):.1f} | "
        f"{statistics.median(n_runs * steps / r['wall'] for r in rows):.0f} |",
        "",
        f"{len(solved)}/{len(rows)} seeds reached {SOLVED:.0f} within {steps} steps.",
        "",
    ]
    return lines, med_s, med_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--preset", default="pendulum")
    parser.add_argument("--eval-every", type=int, default=500)
    parser.add_argument("--algo", default="ddpg", choices=["ddpg", "td3", "sac"])
    parser.add_argument("--no-sb3", action="store_true")
    parser.add_argument("--no-side-by-side", action="store_true", help="skip train_seeds (all seeds in one process)")
    parser.add_argument("--out", default=None, help="default: results/time_to_solve.md (DDPG), _<algo>.md otherwise")
    args = parser.parse_args()
    suffix = "" if args.algo == "ddpg" else f"_{args.algo}"
    args.out = args.out or str(Path(__file__).parent / "results" / f"time_to_solve{suffix}.md")

    config = preset(args.preset, args.algo, eval_every=args.eval_every, eval_episodes=20, checkpoint_every=0)
    engines = [e for e in ("plain", "stacked") if e == "plain" or config.algo in STACKED_ALGOS]
    load_start = os.getloadavg()[0]
    results: dict[str, list[dict]] = {}  # configuration -> one row per seed
    walls: dict[str, float] = {}  # configuration -> wall seconds for all seeds
    for engine in engines:
        name = f"{engine} engine, one seed at a time"
        results[name] = []
        for seed in args.seeds:
            started = time.perf_counter()
            r = train(config, args.env, steps=args.steps, seed=seed, progress=False, engine=engine)
            step, t = solved_at(r.metrics)
            results[name].append(
                {"seed": seed, "solved_step": step, "solved_s": t, "final": r.final_mean,
                 "wall": time.perf_counter() - started}
            )  # fmt: skip
            print(f"{name} seed {seed}: solved at step {step} after {fmt(t)} s; final {r.final_mean:.1f}", flush=True)
        walls[name] = sum(row["wall"] for row in results[name])
    for engine in [] if args.no_side_by_side else engines:
        name = f"{engine} engine, {len(args.seeds)} seeds side by side (shared clock)"
        started = time.perf_counter()
        together = train_seeds(config, args.env, steps=args.steps, seeds=args.seeds, progress=False, engine=engine)
        walls[name] = time.perf_counter() - started
        results[name] = []
        for seed, r in zip(args.seeds, together):
            step, t = solved_at(r.metrics)
            results[name].append(
                {"seed": seed, "solved_step": step, "solved_s": t, "final": r.final_mean, "wall": walls[name]}
            )
        print(f"{name}: {walls[name]:.1f} s", flush=True)

    sb3_version = None
    if not args.no_sb3:
        try:
            import stable_baselines3

            sb3_version = stable_baselines3.__version__
        except ImportError:
            print("stable-baselines3 is not installed: no side-by-side (pip install it in another environment)")
        if sb3_version:
            torch.set_num_threads(config.torch_threads)
            name = f"Stable-Baselines3 {sb3_version} {config.algo.upper()}, one seed at a time"
            results[name] = []
            for seed in args.seeds:
                row = run_sb3(config, args.env, args.steps, seed, args.eval_every)
                results[name].append(row)
                print(f"SB3 seed {seed}: solved at {row['solved_step']} after {fmt(row['solved_s'])} s", flush=True)
            walls[name] = sum(row["wall"] for row in results[name])

    lines = [
        f"# {config.algo.upper()}: time to solve {args.env} (deterministic eval mean >= {SOLVED:.0f})",
        "",
        f"Preset '{args.preset}' (hidden {config.hidden}, batch {config.batch_size}, lr {config.actor_lr:g}, gamma "
        f"{config.gamma}, tau {config.tau}, learning_starts {config.learning_starts}, "
        + (f"temperature from {config.init_alpha} tuned towards -dim(A) at lr {config.alpha_lr:g}" if
           config.algo == "sac" else f"Gaussian noise {config.noise_sigma}")
        + f"), {args.steps} steps, evaluation every {args.eval_every} steps on 20 fixed episodes "
        f"(its time counts). {config.torch_threads} torch thread(s). Machine: {platform.processor() or 'CPU'}, "
        f"{os.cpu_count()} cores, torch {torch.__version__}. Load average {load_start:.2f} at start, "
        f"{os.getloadavg()[0]:.2f} at the end (other engineers' jobs share these cores).",
        "",
        "## Summary",
        "",
        f"| configuration | median env steps to {SOLVED:.0f} | median seconds to {SOLVED:.0f} | seeds solved | "
        f"median final eval at {args.steps} steps | wall time, all {len(args.seeds)} seeds (s) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    blocks = []
    for name, rows in results.items():
        side_by_side = "side by side" in name
        block, med_s, med_step = table(name, rows, args.steps, len(rows) if side_by_side else 1)
        blocks += block
        solved = sum(r["solved_step"] is not None for r in rows)
        final = statistics.median(r["final"] for r in rows)
        lines.append(f"| {name} | {fmt(med_step, '.0f')} | {fmt(med_s)} | {solved}/{len(rows)} | {final:.1f} | "
                     f"{walls[name]:.1f} |")  # fmt: skip
    lines += ["", "## Per seed", ""] + blocks
    write_table("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
