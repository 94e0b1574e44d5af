"""Benchmark: N seeds in one process, stacked engine (ddpg_ref/stacked.py), against one plain seed of train().

    python -m benchmarks.multiseed                    # 10k steps, "pendulum" preset, N = 1, 5 and 10, 3 repeats
    python -m benchmarks.multiseed --steps 3000 --repeats 1 --n 5

Each repeat runs, one after the other: train() for seed 0 (the plain engine), train_seeds([0]) (stacked), and
train_seeds for seeds 0..N-1. The table gives the median wall time over repeats (and CPU time: where wall is well
above CPU, other processes were taking the cores) and the ratio to one train() run. The target: 5 seeds in <= 2x
the time of one.
Evaluations (every eval_every steps, 20 episodes per seed) are part of the timed run. Writes
benchmarks/results/multiseed.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks import write_table
from ddpg_ref import preset, train, train_seeds


def timed(fn):
    t, c = time.perf_counter(), time.process_time()
    results = fn()
    return results, time.perf_counter() - t, time.process_time() - c


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--preset", default="pendulum")
    parser.add_argument("--eval-every", type=int, default=1_000)
    parser.add_argument("--n", type=int, nargs="+", default=[5, 10], help="numbers of stacked seeds to time")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "multiseed.md"))
    args = parser.parse_args()

    config = preset(args.preset).replace(eval_every=args.eval_every, checkpoint_every=0)
    load_start = os.getloadavg()[0]
    runs = {"train(), seed 0": lambda: [train(config, args.env, steps=args.steps, seed=0, progress=False,
                                              engine="plain")]}  # fmt: skip
    runs["train_seeds([0])"] = lambda: train_seeds(
        config, args.env, steps=args.steps, seeds=[0], progress=False, engine="stacked"
    )
    for n in args.n:
        runs[f"train_seeds(0..{n - 1})"] = lambda n=n: train_seeds(
            config, args.env, steps=args.steps, seeds=range(n), progress=False, engine="stacked"
        )
    walls = {name: [] for name in runs}
    cpus = {name: [] for name in runs}
    finals = {}
    for repeat in range(args.repeats):
        for name, fn in runs.items():
            results, wall, cpu = timed(fn)
            walls[name].append(wall)
            cpus[name].append(cpu)
            finals[name] = [r.final_mean for r in results]
            print(f"repeat {repeat}: {name}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)

    one = statistics.median(walls["train(), seed 0"])
    one_stacked = statistics.median(walls["train_seeds([0])"])
    lines = [
        f"# Many seeds at once: {args.env}, preset '{args.preset}', {args.steps} steps per seed",
        "",
        f"Evaluation every {args.eval_every} steps (20 episodes per seed) included. {config.torch_threads} torch "
        f"thread(s). Machine: {platform.processor() or 'CPU'}, {os.cpu_count()} cores, torch {torch.__version__}. "
        f"Median of {args.repeats} repeat(s), run round-robin. Load average {load_start:.2f} at start, "
        f"{os.getloadavg()[0]:.2f} at the end (other engineers' jobs share these cores).",
        "",
        "| run | seeds | wall time (s) | CPU time (s) | wall / one train() | wall / train_seeds([0]) "
        "| env steps/s, all seeds | final evals |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name in runs:
        wall, cpu = statistics.median(walls[name]), statistics.median(cpus[name])
        n = len(finals[name])
        finals_text = ", ".join(f"{f:.0f}" for f in finals[name])
        lines.append(
            f"| {name} | {n} | {wall:.1f} | {cpu:.1f} | {wall / one:.2f}x | {wall / one_stacked:.2f}x | "
            f"{n * args.steps / wall:.0f} | "
            f"{finals_text} |"
        )
    lines += [
        "",
        "All repeats (wall s): " + "; ".join(f"{k}: {', '.join(f'{w:.1f}' for w in v)}" for k, v in walls.items()),
        "",
        "Final evals: the last evaluation of each seed (20 fixed episodes, deterministic policy); mean over the "
        f"seeds of the largest N: {np.mean(finals[list(runs)[-1]]):.1f}.",
        "",
    ]
    write_table("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
