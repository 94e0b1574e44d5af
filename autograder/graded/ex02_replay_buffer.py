"""Exercise 2: the replay buffer, compared with ddpg_ref.ReplayBuffer (same seed, same transitions)."""

from __future__ import annotations

from collections import deque

import numpy as np

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.buffer import ReplayBuffer as RefBuffer

EX = "ex02"
FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated")


def transition(i: int, obs_dim: int = 3, act_dim: int = 1):
    """Transition number i, easy to recognise: obs = [i, i + 0.25, ...], reward = i, terminated every 3rd."""
    obs = np.arange(obs_dim, dtype=np.float32) * 0.25 + i
    return obs, np.full(act_dim, -0.5 * i, dtype=np.float32), float(i), obs + 100.0, i % 3 == 2


def fill(buffer, n: int, obs_dim: int = 3, act_dim: int = 1, start: int = 0):
    for i in range(start, start + n):
        buffer.add(*transition(i, obs_dim, act_dim))
    return buffer


def _batch_fields(batch, what: str) -> dict:
    missing = [f for f in FIELDS if not hasattr(batch, f)]
    if missing:
        C.fail(f"{what} returned {type(batch).__name__} without the field(s) {missing}; return a Batch(obs, actions, "
               "rewards, next_obs, terminated)")
    return {f: getattr(batch, f) for f in FIELDS}


@graded(EX, 2, "the storage is preallocated: five float32 arrays with capacity rows, made once in __init__",
        hint="In __init__: self.obs = np.zeros((capacity, obs_dim), dtype=np.float32), and the same for actions, "
             "rewards (capacity,), next_obs and terminated (capacity,). add() writes into a row; it never appends.")
def test_storage_preallocated(m):
    capacity = 1000
    buffer = m.ReplayBuffer(capacity, 3, 2, seed=0)
    for name, value in vars(buffer).items():
        if isinstance(value, deque | list):
            C.fail(f"self.{name} is a {type(value).__name__}: transitions must go into NumPy arrays preallocated with "
                   "capacity rows (a deque's random.sample is O(n) per draw; a list grows and is slow to index)")
    shapes = {"obs": (capacity, 3), "actions": (capacity, 2), "rewards": (capacity,), "next_obs": (capacity, 3),
              "terminated": (capacity,)}
    arrays = {}
    for name, shape in shapes.items():
        value = getattr(buffer, name, None)
        if value is None:
            C.fail(f"after ReplayBuffer({capacity}, obs_dim=3, act_dim=2) there is no self.{name}: preallocate it in "
                   f"__init__ with shape {shape}")
        C.expect_array(value, f"self.{name} right after __init__", shape=shape, dtype=np.float32)
        arrays[name] = value
    fill(buffer, 10, 3, 2)
    for name, value in arrays.items():
        if getattr(buffer, name) is not value:
            C.fail(f"self.{name} is a new array after add(): write into the preallocated rows (self.{name}[i] = ...) "
                   "instead of building a new array each time (np.append copies everything: O(n) per add)")
    if not np.allclose(buffer.obs[:10], np.stack([transition(i, 3, 2)[0] for i in range(10)])):
        C.fail(f"after 10 adds, self.obs[:10] should hold the 10 observations in order; got {C.fmt(buffer.obs[:10])}")


@graded(EX, 1, "len(buffer) counts the stored transitions, up to the capacity",
        hint="size starts at 0, grows by one per add, and stops at capacity: self.size = min(self.size + 1, capacity).")
def test_len(m):
    buffer = m.ReplayBuffer(5, 3, 1, seed=0)
    added = 0
    for n in (0, 3, 4, 10):
        fill(buffer, n, start=added)
        added += n
        if len(buffer) != min(added, 5):
            C.fail(f"after {added} adds into a buffer of capacity 5, len(buffer) is {len(buffer)}; expected "
                   f"{min(added, 5)}")


@graded(EX, 2, "sample(B) returns float32 tensors: obs (B, obs_dim), actions (B, act_dim), rewards and terminated (B,)",
        hint="Gather rows with an index array (self.obs[idx]) and convert with torch.from_numpy; rewards and "
             "terminated are 1-D arrays, so their rows give (B,), not (B, 1).")
def test_sample_shapes(m):
    buffer = fill(m.ReplayBuffer(100, 3, 2, seed=0), 20, 3, 2)
    fields = _batch_fields(buffer.sample(8), "sample(8)")
    shapes = {"obs": (8, 3), "actions": (8, 2), "rewards": (8,), "next_obs": (8, 3), "terminated": (8,)}
    for name, shape in shapes.items():
        hint = ("Rewards and terminated flags are (B,) in this course: a (B, 1) reward broadcasts against a (B,) Q."
                if len(shape) == 1 else "")
        C.expect_tensor(fields[name], f"batch.{name} of sample(8) (obs_dim=3, act_dim=2)", shape=shape, hint=hint)


@graded(EX, 2, "sample draws the same batches as the reference for the same seed",
        hint="self.rng = np.random.default_rng(seed) in __init__ and idx = self.rng.integers(0, self.size, "
             "size=batch_size) in sample; do not use np.random or random directly.")
def test_sample_matches_reference(m):
    mine, ref = fill(m.ReplayBuffer(50, 3, 1, seed=7), 20), fill(RefBuffer(50, 3, 1, seed=7), 20)
    stored = {float(transition(i)[2]) for i in range(20)}
    for k in range(3):
        got, expected = _batch_fields(mine.sample(8), "sample(8)"), ref.sample(8)
        if not {float(r) for r in C.to_numpy(got["rewards"])} <= stored:
            C.fail(f"sample(8) returned rewards {C.fmt(got['rewards'])}, which were never added (0..19): check that "
                   "add() writes every field to row self.index")
        for name in FIELDS:
            C.expect_close(got[name], getattr(expected, name), f"batch.{name} of draw {k + 1} with seed 7", atol=1e-6,
                           hint="Your batch holds stored transitions but not the ones the reference draws: use "
                                "self.rng.integers(0, self.size, size=batch_size).")


@graded(EX, 2, "when full, the buffer overwrites the oldest transitions (a ring)",
        hint="After writing row self.index, move it on with self.index = (self.index + 1) % self.capacity, so the "
             "next add overwrites the oldest row.")
def test_ring_overwrites_oldest(m):
    mine, ref = fill(m.ReplayBuffer(5, 3, 1, seed=3), 8), fill(RefBuffer(5, 3, 1, seed=3), 8)
    seen = set()
    for _ in range(20):
        seen |= {int(r) for r in C.to_numpy(_batch_fields(mine.sample(5), "sample(5)")["rewards"])}
    if 7 not in seen:
        C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, the newest ones never come out of sample() "
               f"(seen: {sorted(seen)}): the buffer never overwrites; wrap the index round with % capacity and keep "
               "writing")
    if seen - {3, 4, 5, 6, 7}:
        C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, sample() still returns transitions "
               f"{sorted(seen - {3, 4, 5, 6, 7})}: when the buffer is full the oldest must be overwritten, so only "
               "3..7 remain")
    mine, ref = fill(m.ReplayBuffer(5, 3, 1, seed=3), 8), fill(RefBuffer(5, 3, 1, seed=3), 8)
    for k in range(3):
        got, expected = _batch_fields(mine.sample(4), "sample(4)"), ref.sample(4)
        for name in FIELDS:
            C.expect_close(got[name], getattr(expected, name), f"batch.{name} of draw {k + 1} after the buffer "
                           "wrapped round", atol=1e-6)


@graded(EX, 1, "sample raises a ValueError when fewer than batch_size transitions are stored",
        hint="if batch_size > self.size: raise ValueError(...) with a message saying how many are stored.")
def test_sample_refuses_too_few(m):
    buffer = fill(m.ReplayBuffer(100, 3, 1, seed=0), 3)
    try:
        batch = buffer.sample(8)
    except ValueError:
        return
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001
        C.fail(f"sample(8) with 3 transitions stored raised {type(e).__name__}: {e}; expected a ValueError that says "
               "only 3 are stored")
    rewards = C.fmt(getattr(batch, "rewards", batch))
    C.fail(f"sample(8) with only 3 transitions stored returned a batch (rewards {rewards}): raise a ValueError "
           "instead (a batch of rows that were never written is garbage)")

