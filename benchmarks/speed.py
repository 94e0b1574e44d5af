"""Benchmark: how fast is one DDPG update, against this machine's own matmul rate, measured in the same run.

    python -m benchmarks.speed                 # 1 and 2 torch threads, all variants (a few minutes)
    python -m benchmarks.speed --threads 1 --no-compile

What it prints (and writes to benchmarks/results/speed.md):
1. Throughput at batch 256 with 256-256 networks (obs 3, action 1: Pendulum's sizes): the time of one update,
   its FLOP rate, and the fraction of the matmul rate that torch.mm reaches on the update's dominant shape,
   (256 x 256) @ (256 x 256), measured in the same run with the same thread count.
2. Per-update overhead at small batches: the time of one update at batch 1 (and 16), where the arithmetic is
   negligible, for 64-64 networks (the "pendulum" preset) and 256-256 networks.
3. What each speed measure bought: the update before this work ("textbook"), then each measure added on top.

How FLOPs are counted (only what the update needs; elementwise ops, biases and Adam are not counted):
    a Linear layer in -> out costs 2 * in * out FLOPs per sample forward; its weight gradient 2 * in * out; its input
    gradient 2 * in * out, counted only where it is needed (never for a layer whose input is data; for the
    critic's first layer in the actor step, only for the action's columns). One DDPG update is then
      target:  actor_target forward + critic_target forward
      critic:  forward + weight gradients + input gradients of the hidden layers
      actor:   actor forward + critic forward + critic input gradients (to the action; no critic weight gradients,
               they are not needed) + actor weight gradients + actor input gradients of the hidden layers.
    The critic weight gradients in the actor step, which the textbook update computes and throws away, are not
    counted as work for any variant.

Timing: variants are run round-robin (so a burst of load from other processes hits all of them alike), each
repeat is the mean over many updates, and the table gives the median over repeats. CPU time is printed next to
wall time: where wall time is well above CPU time, other processes were taking the cores.
"""

from __future__ import annotations

import argparse
import contextlib
import os

os.environ.setdefault("TORCHINDUCTOR_COMPILE_THREADS", "1")  # no pool of compile workers left running while timing
import platform
import statistics
import time
from pathlib import Path
from unittest import mock

import numpy as np
import torch

from benchmarks import write_table
from ddpg_ref import Batch, DDPGAgent, ReplayBuffer, preset, train
from ddpg_ref.losses import actor_loss, critic_loss, td_target
from ddpg_ref.stacked import StackedDDPG
from ddpg_ref.targets import soft_update

OBS_DIM, ACT_DIM = 3, 1


# ----- FLOP count ------------------------------------------------------------------------------------------------


def layer_sizes(n_in: int, hidden: tuple[int, ...], n_out: int) -> list[tuple[int, int]]:
    sizes = [n_in, *hidden, n_out]
    return list(zip(sizes[:-1], sizes[1:]))


def update_flops(hidden: tuple[int, ...], batch: int, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM) -> int:
    """FLOPs one DDPG update needs, counted as the module docstring says."""
    actor = layer_sizes(obs_dim, hidden, act_dim)
    critic = layer_sizes(obs_dim + act_dim, hidden, 1)

    def forward(layers):
        return sum(2 * i * o for i, o in layers)

    def weight_grads(layers):
        return sum(2 * i * o for i, o in layers)

    def hidden_input_grads(layers):  # input gradients of every layer but the first
        return sum(2 * i * o for i, o in layers[1:])

    target = forward(actor) + forward(critic)
    critic_step = forward(critic) + weight_grads(critic) + hidden_input_grads(critic)
    to_action = hidden_input_grads(critic) + 2 * act_dim * critic[0][1]  # dQ/da: only the action's columns
    actor_step = forward(actor) + forward(critic) + to_action + weight_grads(actor) + hidden_input_grads(actor)
    return batch * (target + critic_step + actor_step)


def naive_update_flops(hidden: tuple[int, ...], batch: int, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM) -> int:
    """The rough count: forward F per network pass, backward 2F; 4 actor passes' worth and 7 critic passes' worth
    (target: F_a + F_c; critic step: 3 F_c; actor step: 3 F_a + 3 F_c)."""
    f_actor = batch * sum(2 * i * o for i, o in layer_sizes(obs_dim, hidden, act_dim))
    f_critic = batch * sum(2 * i * o for i, o in layer_sizes(obs_dim + act_dim, hidden, 1))
    return 4 * f_actor + 7 * f_critic


# ----- the variants ----------------------------------------------------------------------------------------------


def textbook_update(agent: DDPGAgent, batch: Batch) -> None:
    """DDPGAgent.update as it was before this speed work (DDPG only): autograd, and the critic not frozen in the
    actor step, so backward() also computes the critic's weight gradients and they are thrown away."""
    cfg = agent.config
    obs, actions, rewards, next_obs, terminated = batch
    with torch.no_grad():
        y = td_target(rewards, terminated, agent.critic_targets[0](next_obs, agent.actor_target(next_obs)), cfg.gamma)
    loss_q = critic_loss(agent.critic(obs, actions), y)
    agent.critic_optimizer.zero_grad(set_to_none=True)
    loss_q.backward()
    agent.critic_optimizer.step()
    loss_pi = actor_loss(agent.critic(obs, agent.actor(obs)))
    agent.actor_optimizer.zero_grad(set_to_none=True)
    loss_pi.backward()
    agent.actor_optimizer.step()
    soft_update(agent.actor_target, agent.actor, cfg.tau)
    soft_update(agent.critic_targets[0], agent.critic, cfg.tau)


def foreach_adam(agent: DDPGAgent) -> DDPGAgent:
    """The optimisers the agent had before this work: Adam with foreach=True instead of fused=True."""
    cfg = agent.config
    agent.actor_optimizer = torch.optim.Adam(agent.actor.parameters(), lr=cfg.actor_lr, foreach=True)
    agent.critic_optimizer = torch.optim.Adam(agent.critic.parameters(), lr=cfg.critic_lr, foreach=True)
    return agent


def filled_buffer(batch: int, seed: int = 0) -> ReplayBuffer:
    buffer = ReplayBuffer(10_000, OBS_DIM, ACT_DIM, seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(max(2_000, batch)):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, 1), -rng.uniform(0, 16), rng.normal(size=3), False)
    return buffer


def make_variants(hidden, batch, compile_too: bool) -> dict:
    """name -> (function of one batch index, batches). Each variant has its own agent and pre-sampled batches."""
    config = preset("pendulum", hidden=hidden, batch_size=batch)
    buffer = filled_buffer(batch)
    batches = [buffer.sample(batch) for _ in range(16)]
    stacked_batches = [Batch(*(t.unsqueeze(0) for t in b)) for b in batches]

    def agent() -> DDPGAgent:
        return DDPGAgent(OBS_DIM, ACT_DIM, [-2.0], [2.0], config, seed=0)

    a0, a1, a2 = foreach_adam(agent()), foreach_adam(agent()), agent()
    stacked = StackedDDPG([agent()])
    variants = {
        "textbook: autograd, foreach Adam, critic grads computed in the actor step": (
            lambda i: textbook_update(a0, batches[i % 16])
        ),
        "+ critic frozen in the actor step": lambda i: a1.update(batches[i % 16]),
        "+ fused Adam = DDPGAgent.update (--engine plain)": lambda i: a2.update(batches[i % 16]),
        "StackedDDPG, N=1: hand-written backward, flat storage, direct fused Adam (--engine stacked)": (
            lambda i: stacked.update(stacked_batches[i % 16])
        ),
    }
    if compile_too:
        a3 = agent()
        compiled = torch.compile(a3.update)
        started = time.perf_counter()
        for i in range(3):
            compiled(batches[i])
        compile_s = time.perf_counter() - started
        variants[f"torch.compile(DDPGAgent.update) (compile: {compile_s:.0f} s)"] = lambda i: compiled(batches[i % 16])
    return variants


def matmul_variant(size: int = 256):
    a, b, out = torch.randn(size, size), torch.randn(size, size), torch.empty(size, size)
    return lambda i: torch.mm(a, b, out=out)


def update_matmuls_variant(hidden: tuple[int, ...], batch: int):
    """Every matmul of one StackedDDPG update (N=1), at its shape, back to back, and nothing else.

    The time this takes is a floor for the update: what is left once every elementwise op, the optimisers, the soft
    updates and Python cost nothing. The last layer's input gradients, which the update does as a broadcast multiply,
    are left out (a few microseconds).
    """
    actor = layer_sizes(OBS_DIM, hidden, ACT_DIM)
    critic = layer_sizes(OBS_DIM + ACT_DIM, hidden, 1)
    shapes = []  # (m, k, n) of each (m x k) @ (k x n)
    for layers in (actor, critic, critic, actor, critic):  # forwards: targets, critic step, actor step (2)
        shapes += [(batch, i, o) for i, o in layers]
    for layers in (critic, actor):  # the two backwards with weight gradients
        shapes += [(o, batch, i) for i, o in layers]  # dW = d^T x
        shapes += [(batch, o, i) for i, o in layers[1:-1]]  # dX of the hidden layers (the last one: a multiply)
    shapes += [(batch, o, i) for i, o in critic[1:-1]] + [(batch, critic[0][1], ACT_DIM)]  # the critic, to dQ/da
    operands = [(torch.randn(1, m, k), torch.randn(1, k, n), torch.empty(1, m, n)) for m, k, n in shapes]

    def run(i):
        for a, b, out in operands:
            torch.bmm(a, b, out=out)

    return run


def sample_variants(batch: int) -> dict:
    """Replay sampling: NumPy storage (ReplayBuffer) against the same storage as torch tensors."""
    buffer = filled_buffer(batch)
    storage = [torch.from_numpy(a) for a in (buffer.obs, buffer.actions, buffer.rewards, buffer.next_obs)]
    generator = torch.Generator().manual_seed(0)

    def torch_sample(i):
        idx = torch.randint(0, len(buffer), (batch,), generator=generator)
        return [t.index_select(0, idx) for t in storage]

    return {"ReplayBuffer.sample (NumPy storage)": lambda i: buffer.sample(batch), "torch storage": torch_sample}


def time_round_robin(variants: dict, repeats: int, target_s: float = 0.15) -> dict[str, tuple[float, float]]:
    """name -> (median wall ms, median CPU ms) per call, variants interleaved repeat by repeat."""
    counts = {}
    for name, f in variants.items():  # warm up, and pick a call count per repeat of about target_s
        for i in range(5):
            f(i)
        t = time.perf_counter()
        for i in range(5):
            f(i)
        counts[name] = max(5, int(target_s / max((time.perf_counter() - t) / 5, 1e-6)))
    wall = {name: [] for name in variants}
    cpu = {name: [] for name in variants}
    for _ in range(repeats):
        for name, f in variants.items():
            n = counts[name]
            t, c = time.perf_counter(), time.process_time()
            for i in range(n):
                f(i)
            wall[name].append((time.perf_counter() - t) / n * 1e3)
            cpu[name].append((time.process_time() - c) / n * 1e3)
    return {name: (statistics.median(wall[name]), statistics.median(cpu[name])) for name in variants}


def flush_denormal_runs(repeats: int) -> list[str]:
    """Whole train() runs with denormal flushing off and on (train() turns it on; 'off' patches that out)."""
    lines = [
        "## Denormal floats flushed to zero (train() does this), whole train() runs, 1 thread",
        "",
        "Weights whose gradient has died out (a dead ReLU, a saturated tanh) have Adam moments that decay into the "
        "denormal range (below 1.2e-38), where the CPU is many times slower.",
        "",
        "| run | flush denormals | wall (s) | CPU (s) | final eval |",
        "|---|---|---:|---:|---:|",
    ]
    torch.set_num_threads(1)
    for hidden, batch, steps in (((64, 64), 128, 5_000), ((256, 256), 256, 2_000)):
        config = preset("pendulum", hidden=hidden, batch_size=batch, eval_every=0, checkpoint_every=0)
        wall, cpu, final = {False: [], True: []}, {False: [], True: []}, {}
        for _ in range(repeats):
            for flush in (False, True):
                torch.set_flush_denormal(flush)
                keep = contextlib.nullcontext() if flush else mock.patch("torch.set_flush_denormal")
                t, c = time.perf_counter(), time.process_time()
                with keep:
                    run = train(config, "Pendulum-v1", steps=steps, seed=0, progress=False, engine="plain")
                    final[flush] = run.final_mean
                wall[flush].append(time.perf_counter() - t)
                cpu[flush].append(time.process_time() - c)
        for flush in (False, True):
            lines.append(
                f"| {hidden[0]}-{hidden[1]} nets, batch {batch}, {steps} steps | {'on' if flush else 'off'} | "
                f"{statistics.median(wall[flush]):.1f} | {statistics.median(cpu[flush]):.1f} | {final[flush]:.1f} |"
            )
    torch.set_flush_denormal(True)
    return lines + [""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--no-compile", action="store_true", help="skip the torch.compile variant (slow to build)")
    parser.add_argument("--no-train-runs", action="store_true", help="skip the whole-run denormal comparison")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "speed.md"))
    args = parser.parse_args()
    torch.set_flush_denormal(True)  # as train() does (see the last table)

    lines = [
        "# DDPG update speed",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}. "
        f"Load average at start: {os.getloadavg()[0]:.2f} (other engineers' jobs share these cores).",
        "Times are the median over repeats of the mean per call; CPU time is the process's. FLOPs as counted in "
        "benchmarks/speed.py's docstring (only the matmul work the update needs).",
        "",
    ]
    flops_256 = update_flops((256, 256), 256)
    naive = naive_update_flops((256, 256), 256)
    lines += [
        f"FLOPs of one DDPG update, batch 256, 256-256 networks: {flops_256 / 1e6:.1f} MFLOP as counted here. "
        f"(The rougher count 'every backward costs 2x its forward, critic weight gradients in the actor step "
        f"included' gives {naive / 1e6:.1f} MFLOP, {naive / flops_256 - 1:.0%} more; the fractions below use "
        "the smaller, stricter count.)",
        "",
    ]
    for threads in args.threads:
        torch.set_num_threads(threads)
        print(f"--- {threads} thread(s): batch 256, 256-256 networks", flush=True)
        variants = make_variants((256, 256), 256, compile_too=not args.no_compile)
        variants["its matmuls alone, back to back (a floor: no elementwise work, no Adam, no Python)"] = (
            update_matmuls_variant((256, 256), 256)
        )
        variants["matmul (256x256)@(256x256)"] = matmul_variant(256)
        variants["matmul (1024x1024)@(1024x1024)"] = matmul_variant(1024)
        times = time_round_robin(variants, args.repeats)
        mm_wall, mm_cpu = times.pop("matmul (256x256)@(256x256)")
        mm_rate, mm_cpu_rate = 2 * 256**3 / (mm_wall / 1e3), 2 * 256**3 / (mm_cpu / 1e3)
        big_rate = 2 * 1024**3 / (times.pop("matmul (1024x1024)@(1024x1024)")[0] / 1e3)
        lines += [
            f"## {threads} torch thread(s): throughput at batch 256, 256-256 networks",
            "",
            f"Matmul rate measured in this run: {mm_rate / 1e9:.1f} GFLOP/s on (256x256)@(256x256) (the reference), "
            f"{big_rate / 1e9:.1f} GFLOP/s on (1024x1024)@(1024x1024).",
            "",
            "The fraction is the update's FLOP rate over the matmul's, both from wall time (the target); the last "
            "column takes both from CPU time instead (less disturbed by other processes; with 2 threads CPU time "
            "counts both cores, idle spinning included).",
            "",
            "| variant | ms per update | CPU ms | GFLOP/s | fraction of the matmul rate | same, from CPU times |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for name, (wall, cpu) in times.items():
            rate, cpu_rate = flops_256 / (wall / 1e3), flops_256 / (cpu / 1e3)
            lines.append(
                f"| {name} | {wall:.2f} | {cpu:.2f} | {rate / 1e9:.1f} | {rate / mm_rate:.0%} | "
                f"{cpu_rate / mm_cpu_rate:.0%} |"
            )
        lines.append("")
        print("\n".join(lines[-len(times) - 9 :]), flush=True)

        print(f"--- {threads} thread(s): small batches", flush=True)
        lines += [
            f"## {threads} torch thread(s): per-update time at small batches (the overhead)",
            "",
            "At batch 1 the arithmetic is a few microseconds, so the time is the per-update overhead.",
            "",
            "| networks | batch | variant | ms per update | CPU ms |",
            "|---|---:|---|---:|---:|",
        ]
        for hidden in ((64, 64), (256, 256)):
            for batch in (1, 16):
                times = time_round_robin(make_variants(hidden, batch, compile_too=False), args.repeats)
                for name, (wall, cpu) in times.items():
                    lines.append(f"| {hidden[0]}-{hidden[1]} | {batch} | {name} | {wall:.3f} | {cpu:.3f} |")
        lines.append("")
        print("\n".join(lines[-14:]), flush=True)

    torch.set_num_threads(1)
    lines += ["## Replay sampling (1 thread), per batch", "", "| batch | storage | ms | CPU ms |"]
    lines += ["|---:|---|---:|---:|"]
    for batch in (128, 256):
        for name, (wall, cpu) in time_round_robin(sample_variants(batch), args.repeats).items():
            lines.append(f"| {batch} | {name} | {wall:.4f} | {cpu:.4f} |")
    lines.append("")
    if not args.no_train_runs:
        print("--- whole train() runs, denormals flushed or not", flush=True)
        lines += flush_denormal_runs(max(1, min(args.repeats, 2)))
    lines += [f"Load average at the end: {os.getloadavg()[0]:.2f}.", ""]
    write_table("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
