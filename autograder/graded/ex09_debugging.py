"""Exercise 9: the fixed versions of the buggy listing's pieces, each checked against ddpg_ref's behaviour."""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from autograder import checks as C
from autograder.graded.ex02_replay_buffer import fill, ref_buffer
from autograder.graded.ex05_noise import _increments, _uniform_or_gaussian
from autograder.graded.ex07_ddpg import FIELDS, as_batch
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded

EX = "ex09"
GAMMA = 0.9


def _ref_batch(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    buffer = ref_buffer(32, 3, 1, seed=seed)
    for i in range(32):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, size=1), rng.normal(), rng.normal(size=3), i % 4 == 0)
    batch = buffer.sample(8)
    return {f: getattr(batch, f).numpy() for f in FIELDS}


def _weights() -> dict:
    return {"critic": probe_weights(ProbeCritic(), 6), "critic_target": probe_weights(ProbeCritic(), 7),
            "actor_target": probe_weights(ProbeActor(), 5, std=0.3)}


def _networks(weights: dict):
    """(critic, critic_target, actor_target): the critics return (B, 1), like the listing's BuggyCritic."""
    return (loaded(ProbeCritic(keepdim=True), weights["critic"]),
            loaded(ProbeCritic(keepdim=True), weights["critic_target"]),
            loaded(ProbeActor(3, 1, [-2.0], [2.0]), weights["actor_target"]))


def _expected_target(critic_target, actor_target, batch):
    from ddpg_ref.losses import td_target

    with torch.no_grad():
        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs)).squeeze(-1)
    return td_target(batch.rewards, batch.terminated, next_q, GAMMA)


@graded(EX, 2, "FixedReplayBuffer is preallocated (no deque), a ring, and samples like the reference",
        hint="Arrays of capacity rows made in __init__, a ring index, and self.rng.integers(0, size, size=B) to pick "
             "rows: then sampling costs O(B) whatever the buffer holds, unlike random.sample on a deque (O(n)).")
class test_fixed_buffer_preallocated:
    def reference():
        ref = fill(ref_buffer(1000, 3, 1, seed=0), 50)
        return {}, [{f: getattr(b, f).numpy() for f in FIELDS} for b in (ref.sample(16) for _ in range(2))]

    def run(m, given):
        capacity = 1000
        buffer = m.FixedReplayBuffer(capacity, 3, 1, seed=0)
        containers = {name: type(v).__name__ for name, v in vars(buffer).items() if isinstance(v, deque | list)}
        if containers:
            return {"containers": containers}
        arrays = {name: v for name, v in vars(buffer).items()
                  if isinstance(v, np.ndarray | torch.Tensor) and v.ndim >= 1 and v.shape[0] == capacity}
        fill(buffer, 50)
        replaced = [name for name, value in arrays.items() if getattr(buffer, name) is not value]
        draws = []
        for _ in range(2):
            batch = buffer.sample(16)
            draws.append({f: C.seen(getattr(batch, f, None)) for f in FIELDS})
        small = fill(m.FixedReplayBuffer(5, 3, 1, seed=1), 8)
        rewards = sorted({int(r) for _ in range(10) for r in np.asarray(small.sample(5).rewards).reshape(-1)})
        return {"containers": {}, "arrays": sorted(arrays), "replaced": replaced, "draws": draws,
                "small_len": C.seen(len(small)), "small_rewards": rewards}

    def judge(got, given, expected):
        for name, kind in got["containers"].items():
            C.fail(f"FixedReplayBuffer keeps self.{name}, a {kind}: random.sample on a deque indexes it O(n) per draw "
                   "(a list grows by appending); preallocate NumPy arrays with capacity rows instead")
        if not got["arrays"]:
            C.fail("right after FixedReplayBuffer(1000, 3, 1) there is no array with 1000 rows: the storage must be "
                   "preallocated in __init__, once")
        for name in got["replaced"]:
            C.fail(f"self.{name} was replaced by a new array during add(): write into the preallocated rows")
        for k, (mine, want) in enumerate(zip(got["draws"], expected)):
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} (seed 0)", atol=1e-6,
                               hint="Draw rows with self.rng.integers(0, self.size, size=batch_size).")
        length = got["small_len"]
        if not set(got["small_rewards"]) <= {3, 4, 5, 6, 7} or not length.is_number or length.value != 5:
            C.fail(f"after adding transitions 0..7 to capacity 5 the buffer holds {C.fmt(length)} and samples "
                   f"{got['small_rewards']}; the oldest must be overwritten (a ring), leaving 3..7")


_RANGES = (([-2.0], [2.0]), ([0.0], [1.0]))


def _obs256() -> torch.Tensor:
    return C.grid_batch(256, 3, seed=9)


@graded(EX, 2, "FixedActor's actions span the whole action range (not just [-1, 1])",
        hint="Scale the tanh output by (high - low) / 2 and shift it by (high + low) / 2, as registered buffers.")
class test_fixed_actor_range:
    def reference():
        from ddpg_ref.networks import Actor

        weights, expected = [], []
        for low, high in _RANGES:
            ref = C.saturating(Actor(3, 1, low, high, hidden=(16, 16)), seed=8)
            weights.append(C.params(ref))
            with torch.no_grad():
                expected.append(ref(_obs256()))
        return {"weights": weights}, expected

    def run(m, given):
        out = []
        for (low, high), weights in zip(_RANGES, given["weights"]):
            actor = m.FixedActor(3, 1, low, high, hidden=(16, 16))
            C.set_params(actor, weights, "FixedActor(3, 1, hidden=(16, 16))")
            with torch.no_grad():
                out.append(C.seen(actor(_obs256())))
        return out

    def judge(got, given, expected):
        for (low, high), mine, want in zip(_RANGES, got, expected):
            a = C.to_numpy(mine)
            if a.size and a.min() >= -1 - 1e-6 and a.max() <= 1 + 1e-6 and not C.close(mine, want):
                C.fail(f"with bounds [{low[0]:g}, {high[0]:g}] FixedActor's actions stay in [-1, 1] (they range over "
                       f"{a.min():.3g}..{a.max():.3g}): the tanh output is not scaled to the action bounds, so the "
                       "agent can never use the full torque")
            C.expect_close(mine, want, f"FixedActor with bounds [{low[0]:g}, {high[0]:g}]", atol=1e-5)


@graded(EX, 2, "FixedOUNoise has Gaussian increments and matches the reference OU process",
        hint="sigma * sqrt(dt) * self.rng.standard_normal(self.act_dim): the listing's rng.random is uniform on "
             "[0, 1), with mean 0.5, so its noise drifts to one side.")
class test_fixed_ou_gaussian:
    ARGS = {"theta": 0.15, "sigma": 1.0, "dt": 1.0, "mu": 0.0}

    def reference():
        from ddpg_ref.noise import OrnsteinUhlenbeckNoise

        ref = OrnsteinUhlenbeckNoise(1, seed=0, **test_fixed_ou_gaussian.ARGS)
        return {}, np.array([ref.noise()[0] for _ in range(50)])

    def run(m, given):
        noise = m.FixedOUNoise(1, seed=0, **test_fixed_ou_gaussian.ARGS)
        return np.array([np.asarray(noise.noise(), dtype=np.float64).reshape(-1)[0] for _ in range(3000)])

    def judge(got, given, expected):
        values = np.asarray(got, dtype=np.float64).reshape(-1)
        _uniform_or_gaussian(_increments(values, **test_fixed_ou_gaussian.ARGS), "FixedOUNoise(1, sigma=1, dt=1)")
        C.expect_close(values[:50], expected, "the first 50 values of FixedOUNoise(1, seed=0)", atol=1e-9)


@graded(EX, 2, "fixed_done_flag: a time limit (truncated) is not terminal",
        hint="Store `terminated` only. Pendulum's episodes are all cut by its 200-step time limit; the state after "
             "the cut still has a value, so the target must keep bootstrapping.")
class test_truncation_bootstraps:
    CASES = ((False, True), (True, False), (True, True), (False, False))

    def run(m, given):
        return [C.seen(m.fixed_done_flag(terminated, truncated)) for terminated, truncated in
                test_truncation_bootstraps.CASES]

    def judge(got, given, expected):
        for (terminated, truncated), flag in zip(test_truncation_bootstraps.CASES, got):
            if flag.value is None or bool(flag.value) != terminated:
                extra = (": a time limit (truncated) is not a terminal state, so the flag must be False and the TD "
                         "target must still bootstrap" if truncated and not terminated else "")
                C.fail(f"fixed_done_flag(terminated={terminated}, truncated={truncated}) returned {C.fmt(flag)}; "
                       f"expected {terminated}{extra}")


@graded(EX, 2, "fixed_td_target has shape (B,) even with a (B, 1) critic, and equals the reference target",
        hint="next_q = critic_target(s', actor_target(s')).squeeze(-1) (or .reshape(-1)); otherwise (B,) rewards plus "
             "(B, 1) next_q broadcast to (B, B).")
class test_fixed_td_target_shape:
    def reference():
        weights, batch = _weights(), _ref_batch()
        _, critic_target, actor_target = _networks(weights)
        return {"weights": weights, "batch": batch}, _expected_target(critic_target, actor_target, as_batch(batch))

    def run(m, given):
        _, critic_target, actor_target = _networks(given["weights"])
        return C.seen(m.fixed_td_target(critic_target, actor_target, as_batch(given["batch"]), GAMMA))

    def judge(got, given, expected):
        if C.shape_of(got) == (8, 8):
            C.fail("fixed_td_target returned shape (8, 8) for a batch of 8: the (B, 1) next_q broadcast against the "
                   "(B,) rewards. Squeeze next_q to (B,) first")
        C.expect_tensor(got, "fixed_td_target on a batch of 8", shape=(8,))
        C.expect_close(got, expected, "fixed_td_target", atol=1e-5, hint="y = r + gamma * (1 - terminated) * next_q.")


@graded(EX, 2, "fixed_critic_update steps only the critic: no gradient reaches the target networks",
        hint="Compute the target under torch.no_grad() (fixed_td_target); the critic's q must be (B,) too.")
class test_fixed_update_leaves_target_alone:
    def reference():
        from ddpg_ref.losses import critic_loss

        weights, batch_arrays = _weights(), _ref_batch(1)
        critic, critic_target, actor_target = _networks(weights)
        batch = as_batch(batch_arrays)
        opt = torch.optim.Adam(critic.parameters(), lr=1e-2)
        y = _expected_target(critic_target, actor_target, batch)
        loss = critic_loss(critic(batch.obs, batch.actions).squeeze(-1), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        return {"weights": weights, "batch": batch_arrays}, C.params(critic)

    def run(m, given):
        critic, critic_target, actor_target = _networks(given["weights"])
        m.fixed_critic_update(critic, critic_target, actor_target, torch.optim.Adam(critic.parameters(), lr=1e-2),
                              as_batch(given["batch"]), GAMMA)
        with_grad = [f"{label}.{name}" for label, net in (("critic_target", critic_target),
                                                          ("actor_target", actor_target))
                     for name, p in net.named_parameters() if p.grad is not None]
        return {"with_grad": with_grad, "critic": C.params(critic), "critic_target": C.params(critic_target),
                "actor_target": C.params(actor_target)}

    def judge(got, given, expected):
        with_grad = got["with_grad"]
        if with_grad:
            C.fail(f"after fixed_critic_update the target networks have gradients ({with_grad[0]} and "
                   f"{len(with_grad) - 1} more): the TD target was built with autograd on, so loss.backward() flowed "
                   "into them. Compute it under torch.no_grad()")
        for label in ("critic_target", "actor_target"):
            if C.max_diff(got[label], given["weights"][label]) > 0:
                C.fail(f"fixed_critic_update changed {label}: only the critic may be stepped")
        diff = C.max_diff(got["critic"], expected)
        if diff > 1e-5:
            C.fail(f"after one fixed_critic_update the critic differs from one Adam step on mean((Q(s, a) - y)^2) by "
                   f"up to {diff:.3g}: is q squeezed to (B,) before subtracting y? A (B, 1) q minus a (B,) y is "
                   "(B, B)")
