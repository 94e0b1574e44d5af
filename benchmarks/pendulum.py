"""Benchmark: train the reference on Pendulum-v1 (or another env) for several seeds and tabulate the results.

    python -m benchmarks.pendulum                      # 5 seeds x 20k steps on Pendulum-v1, default preset
    python -m benchmarks.pendulum --env ddpg_ref/PymunkPendulum-v0
    python -m benchmarks.pendulum --seeds 0 1 --steps 5000 --algo td3

Per seed: the final evaluation (20 fixed episodes, deterministic policy), the first env step at which the
evaluation mean reached -200, wall time and env steps per second (updates and evaluations included).
Prints a Markdown table and writes it to benchmarks/results/<name>.md. Runs are sequential, so the timings
are those of one training process on this machine.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks import write_table
from ddpg_ref import preset, train

SOLVED = -200.0


def first_step_reaching(metrics: list[dict], threshold: float) -> int | None:
    return next((r["step"] for r in metrics if r.get("eval_mean", -np.inf) >= threshold), None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--preset", default="pendulum")
    parser.add_argument("--algo", default="ddpg", choices=["ddpg", "td3"])
    parser.add_argument("--eval-every", type=int, default=500)
    parser.add_argument("--name", default=None, help="results file name (default: from env and algo)")
    args = parser.parse_args()

    config = preset(args.preset, args.algo, eval_every=args.eval_every, eval_episodes=20)
    rows = []
    for seed in args.seeds:
        t0 = time.perf_counter()
        result = train(config, args.env, steps=args.steps, seed=seed, progress=False)
        wall = time.perf_counter() - t0
        row = {
            "seed": seed,
            "final": result.final_mean,
            "final_std": float(np.std(result.final_returns)),
            "solved_step": first_step_reaching(result.metrics, SOLVED),
            "wall": wall,
            "sps": args.steps / wall,
        }
        rows.append(row)
        print(f"seed {seed}: final {row['final']:.1f} +- {row['final_std']:.1f}, reached {SOLVED:.0f} at step "
              f"{row['solved_step']}, {wall:.1f} s, {row['sps']:.0f} steps/s", flush=True)

    solved = [r["solved_step"] for r in rows if r["solved_step"] is not None]
    finals = [r["final"] for r in rows]
    lines = [
        f"# {args.algo.upper()} on {args.env}, preset '{args.preset}', {args.steps} steps",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch thread(s), "
        f"torch {torch.__version__}; evaluation every {args.eval_every} steps on 20 fixed episodes.",
        "",
        "| seed | final eval return (20 ep.) | first step with eval mean >= -200 | wall time (s) | env steps/s |",
        "|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['final']:.1f} ± {r['final_std']:.1f} | {r['solved_step'] or 'never'} | "
                     f"{r['wall']:.1f} | {r['sps']:.0f} |")
    median_solved = statistics.median(solved) if len(solved) == len(rows) else None
    lines += [
        f"| **median** | **{statistics.median(finals):.1f}** (range {min(finals):.1f} to {max(finals):.1f}) | "
        f"**{median_solved if median_solved is not None else f'{len(solved)}/{len(rows)} solved'}** | "
        f"{statistics.median(r['wall'] for r in rows):.1f} | {statistics.median(r['sps'] for r in rows):.0f} |",
        "",
    ]
    name = args.name or f"{args.env.split('/')[-1].lower().replace('-', '_')}_{args.algo}"
    if name == "pendulum_v1_ddpg":
        name = "pendulum"
    write_table("\n".join(lines), Path(__file__).parent / "results" / f"{name}.md")


if __name__ == "__main__":
    main()
