"""Command line: python -m ddpg_ref train | evaluate | plot  (run with -h for the options of each)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ddpg_ref.config import ALGORITHMS, PRESETS, DDPGConfig, preset


def parse_value(text: str):
    """'64,64' -> (64, 64); '1e-3' -> 0.001; 'true' -> True; anything else stays a string."""
    if "," in text:
        return tuple(parse_value(t) for t in text.split(",") if t)
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_pairs(pairs: list[str], what: str) -> dict:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"error: {what} expects KEY=VALUE, got {pair!r}")
        out[key] = parse_value(value)
    return out


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0, 1, 2, 3, 4]; '0,2,5' -> [0, 2, 5]; '0-2,7' -> [0, 1, 2, 7]."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        first, dash, last = part.partition("-")
        try:
            seeds += list(range(int(first), int(last) + 1)) if dash and first else [int(part)]
        except ValueError:
            raise ValueError(f"--seeds expects a list like 0-4 or 0,2,5 of integers >= 0, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds must name at least one seed, each once and >= 0, got {text!r}")
    return seeds


def build_config(args: argparse.Namespace) -> DDPGConfig:
    overrides = parse_pairs(args.set, "--set")
    if "hidden" in overrides and isinstance(overrides["hidden"], int):
        overrides["hidden"] = (overrides["hidden"],)
    return preset(args.preset, args.algo, **overrides)


def cmd_train(args: argparse.Namespace) -> int:
    from ddpg_ref.plots import save_learning_curves
    from ddpg_ref.train import train_seeds, training_loop

    config = build_config(args)
    out = Path(args.out)
    env_kwargs = parse_pairs(args.env_kwarg, "--env-kwarg")
    if args.seeds is None:  # one seed: OUT/ holds its files
        seeds, what = [args.seed], f"seed {args.seed}"
        results = training_loop(config, args.env, args.steps, seeds, [out], args.resume, not args.no_progress,
                                env_kwargs, args.engine)  # fmt: skip
    else:  # several: OUT/seed_<s>/ each
        seeds, what = parse_seeds(args.seeds), f"{len(parse_seeds(args.seeds))} seeds ({args.seeds})"
        results = train_seeds(config, args.env, args.steps, seeds, out, args.resume, not args.no_progress,
                              env_kwargs, args.engine)  # fmt: skip
    save_learning_curves([r.out_dir for r in results], out / "learning_curve.png",
                         title=f"{config.algo.upper()} on {args.env}, {what}")  # fmt: skip
    if any(r.interrupted for r in results):
        return 130
    for seed, result in zip(seeds, results):
        returns = np.asarray(result.final_returns)
        print(f"{'seed ' + str(seed) + ': ' if len(seeds) > 1 else ''}Final evaluation ({len(returns)} episodes, "
              f"deterministic policy): {returns.mean():.1f} +- {returns.std():.1f}")
    if len(seeds) > 1:
        means = np.array([r.final_mean for r in results])
        print(f"Mean over {len(seeds)} seeds: {means.mean():.1f} (std across seeds {means.std():.1f})")
    files = "metrics.csv, checkpoint.pt" if len(seeds) == 1 else "seed_<s>/metrics.csv and checkpoint.pt"
    print(f"{results[0].steps} steps x {len(seeds)} seed(s) in {results[0].wall_time:.1f} s with the "
          f"{results[0].engine} engine; wrote {out}/{files}, {out}/learning_curve.png")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from ddpg_ref.train import evaluate, load_agent

    agent, meta = load_agent(args.checkpoint)
    env_id = args.env or meta["env_id"]
    returns = evaluate(agent, env_id, episodes=args.episodes, seed=args.seed, env_kwargs=meta["env_kwargs"])
    if args.gif:
        from ddpg_ref.plots import animate_policy

        animate_policy(agent.act, env_id=env_id, seed=args.seed, path=args.gif)
    summary = {
        "checkpoint": str(args.checkpoint),
        "env_id": env_id,
        "episodes": args.episodes,
        "seed": args.seed,
        "mean": float(np.mean(returns)),
        "std": float(np.std(returns)),
        "returns": returns,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"{env_id}: {summary['mean']:.1f} +- {summary['std']:.1f} over {args.episodes} episodes (seeds "
            f"{args.seed}..{args.seed + args.episodes - 1})" + (f"; animation in {args.gif}" if args.gif else "")
        )
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from ddpg_ref.plots import save_learning_curves

    out = Path(args.out) if args.out else Path(args.runs[0]) / "learning_curve.png"
    save_learning_curves([Path(r) for r in args.runs], out, title=args.title, solved_at=args.solved_at)
    print(f"wrote {out}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ddpg_ref", description="Train, evaluate and plot DDPG / TD3 agents."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser(
        "train",
        help="train an agent and write metrics.csv, checkpoint.pt and learning_curve.png",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--env", default="Pendulum-v1", help="any gymnasium env id with a continuous (Box) action space")
    p.add_argument("--steps", type=int, default=20_000, help="env steps to train for")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--seed", type=int, default=0, help="seeds the weights, noise, buffer and env")
    which.add_argument(
        "--seeds",
        default=None,
        metavar="LIST",
        help="train several seeds at once, e.g. 0-4 or 0,2,5 (one process, side by side); "
        "writes OUT/seed_<s>/ per seed and OUT/learning_curve.png with the mean and the spread",
    )
    p.add_argument(
        "--engine",
        default="auto",
        choices=["auto", "plain", "stacked"],
        help="what learns: plain (autograd, as the notebooks build it) or stacked (all seeds' networks as one set "
        "of tensors, gradients written out by hand: faster, the same numbers up to float rounding); auto: stacked "
        "where it applies",
    )
    p.add_argument("--out", default="runs/latest", help="output directory")
    p.add_argument("--preset", default="pendulum", choices=sorted(PRESETS), help="hyperparameter preset")
    p.add_argument(
        "--algo",
        default="ddpg",
        choices=list(ALGORITHMS),
        help="td3 adds twin critics, target smoothing and delayed actor updates; sac learns a stochastic policy "
        "that maximises reward plus entropy, with twin critics (ddpg_ref/sac.py)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a config field, e.g. --set batch_size=64 --set hidden=256,256 (repeatable)",
    )
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="passed to gymnasium.make, e.g. --env-kwarg integrator=gym (repeatable)",
    )
    p.add_argument(
        "--resume", action="store_true", help="continue exactly from OUT/checkpoint.pt (--seeds: OUT/seed_<s>/)"
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "evaluate",
        help="evaluate a checkpoint's deterministic policy",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("checkpoint", help="a checkpoint.pt written by train")
    p.add_argument("--episodes", type=int, default=20, help="number of episodes (seeds SEED, SEED+1, ...)")
    p.add_argument("--seed", type=int, default=1_000_000, help="seed of the first episode")
    p.add_argument("--env", default=None, help="env id (default: the one the checkpoint was trained on)")
    p.add_argument("--gif", default=None, metavar="PATH", help="also write an animation of the first episode")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("plot", help="plot learning curves of one or more runs (several: mean and spread)")
    p.add_argument("runs", nargs="+", help="run directories containing metrics.csv")
    p.add_argument("--out", default=None, help="PNG path (default: FIRST_RUN/learning_curve.png)")
    p.add_argument("--title", default=None)
    p.add_argument("--solved-at", type=float, default=None, help="draw a dashed line at this return, e.g. -200")
    p.set_defaults(func=cmd_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    import gymnasium

    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, gymnasium.error.Error) as e:  # bad input: one clear line, no traceback
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
