"""Exercise 2: the replay buffer, compared with ddpg_ref.ReplayBuffer (same seed, same transitions)."""

from __future__ import annotations

from collections import deque

import numpy as np

from autograder import checks as C
from autograder.registry import graded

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


def ref_buffer(*args, **kwargs):
    from ddpg_ref.buffer import ReplayBuffer

    return ReplayBuffer(*args, **kwargs)


def batch_fields(batch, what: str) -> dict:
    """The five fields of a batch the student's sample() returned, each described with C.seen."""
    missing = [f for f in FIELDS if not hasattr(batch, f)]
    if missing:
        C.fail(f"{what} returned {type(batch).__name__} without the field(s) {missing}; return a Batch(obs, actions, "
               "rewards, next_obs, terminated)")
    return {f: C.seen(getattr(batch, f)) for f in FIELDS}


def ref_draws(buffer, n: int, batch_size: int) -> list[dict]:
    return [{f: getattr(b, f).numpy() for f in FIELDS} for b in (buffer.sample(batch_size) for _ in range(n))]


@graded(EX, 2, "the storage is preallocated: five float32 arrays with capacity rows, made once in __init__",
        hint="In __init__: self.obs = np.zeros((capacity, obs_dim), dtype=np.float32), and the same for actions, "
             "rewards (capacity,), next_obs and terminated (capacity,). add() writes into a row; it never appends.")
class test_storage_preallocated:
    CAPACITY = 1000
    SHAPES = {"obs": (1000, 3), "actions": (1000, 2), "rewards": (1000,), "next_obs": (1000, 3),
              "terminated": (1000,)}

    def run(m, given):
        buffer = m.ReplayBuffer(test_storage_preallocated.CAPACITY, 3, 2, seed=0)
        containers = {name: type(v).__name__ for name, v in vars(buffer).items() if isinstance(v, deque | list)}
        before = {name: getattr(buffer, name, None) for name in test_storage_preallocated.SHAPES}
        arrays = {name: C.seen(v) for name, v in before.items()}
        fill(buffer, 10, 3, 2)
        same = {name: getattr(buffer, name, None) is v for name, v in before.items() if v is not None}
        obs = getattr(buffer, "obs", None)
        return {"containers": containers, "arrays": arrays, "same_after_add": same,
                "first_obs": C.seen(np.asarray(obs)[:10] if obs is not None else None)}

    def judge(got, given, expected):
        for name, kind in got["containers"].items():
            C.fail(f"self.{name} is a {kind}: transitions must go into NumPy arrays preallocated with capacity rows "
                   "(a deque's random.sample is O(n) per draw; a list grows and is slow to index)")
        capacity = test_storage_preallocated.CAPACITY
        for name, shape in test_storage_preallocated.SHAPES.items():
            value = got["arrays"][name]
            if value.kind == "none":
                C.fail(f"after ReplayBuffer({capacity}, obs_dim=3, act_dim=2) there is no self.{name}: preallocate it "
                       f"in __init__ with shape {shape}")
            C.expect_array(value, f"self.{name} right after __init__", shape=shape, dtype=np.float32)
        for name, same in got["same_after_add"].items():
            if not same:
                C.fail(f"self.{name} is a new array after add(): write into the preallocated rows (self.{name}[i] = "
                       "...) instead of building a new array each time (np.append copies everything: O(n) per add)")
        want = np.stack([transition(i, 3, 2)[0] for i in range(10)])
        if not C.close(got["first_obs"], want, atol=1e-6):
            C.fail(f"after 10 adds, self.obs[:10] should hold the 10 observations in order; got "
                   f"{C.fmt(got['first_obs'])}")


@graded(EX, 1, "len(buffer) counts the stored transitions, up to the capacity",
        hint="size starts at 0, grows by one per add, and stops at capacity: self.size = min(self.size + 1, capacity).")
class test_len:
    ADDS = (0, 3, 4, 10)

    def run(m, given):
        buffer, out, added = m.ReplayBuffer(5, 3, 1, seed=0), [], 0
        for n in test_len.ADDS:
            fill(buffer, n, start=added)
            added += n
            out.append(C.seen(len(buffer)))
        return out

    def judge(got, given, expected):
        added = 0
        for n, length in zip(test_len.ADDS, got):
            added += n
            if not length.is_number or length.value != min(added, 5):
                C.fail(f"after {added} adds into a buffer of capacity 5, len(buffer) is {C.fmt(length)}; expected "
                       f"{min(added, 5)}")


@graded(EX, 2, "sample(B) returns float32 tensors: obs (B, obs_dim), actions (B, act_dim), rewards and terminated (B,)",
        hint="Gather rows with an index array (self.obs[idx]) and convert with torch.from_numpy; rewards and "
             "terminated are 1-D arrays, so their rows give (B,), not (B, 1).")
class test_sample_shapes:
    def run(m, given):
        return batch_fields(fill(m.ReplayBuffer(100, 3, 2, seed=0), 20, 3, 2).sample(8), "sample(8)")

    def judge(got, given, expected):
        shapes = {"obs": (8, 3), "actions": (8, 2), "rewards": (8,), "next_obs": (8, 3), "terminated": (8,)}
        for name, shape in shapes.items():
            hint = ("Rewards and terminated flags are (B,) in this course: a (B, 1) reward broadcasts against a (B,) "
                    "Q." if len(shape) == 1 else "")
            C.expect_tensor(got[name], f"batch.{name} of sample(8) (obs_dim=3, act_dim=2)", shape=shape, hint=hint)


@graded(EX, 2, "sample draws the same batches as the reference for the same seed",
        hint="self.rng = np.random.default_rng(seed) in __init__ and idx = self.rng.integers(0, self.size, "
             "size=batch_size) in sample; do not use np.random or random directly.")
class test_sample_matches_reference:
    def reference():
        return {}, ref_draws(fill(ref_buffer(50, 3, 1, seed=7), 20), 3, 8)

    def run(m, given):
        mine = fill(m.ReplayBuffer(50, 3, 1, seed=7), 20)
        return [batch_fields(mine.sample(8), "sample(8)") for _ in range(3)]

    def judge(got, given, expected):
        stored = {float(transition(i)[2]) for i in range(20)}
        for k, (mine, want) in enumerate(zip(got, expected)):
            if not {float(r) for r in C.to_numpy(mine["rewards"]).reshape(-1)} <= stored:
                C.fail(f"sample(8) returned rewards {C.fmt(mine['rewards'])}, which were never added (0..19): check "
                       "that add() writes every field to row self.index")
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} with seed 7", atol=1e-6,
                               hint="Your batch holds stored transitions but not the ones the reference draws: use "
                                    "self.rng.integers(0, self.size, size=batch_size).")


@graded(EX, 2, "when full, the buffer overwrites the oldest transitions (a ring)",
        hint="After writing row self.index, move it on with self.index = (self.index + 1) % self.capacity, so the "
             "next add overwrites the oldest row.")
class test_ring_overwrites_oldest:
    def reference():
        return {}, ref_draws(fill(ref_buffer(5, 3, 1, seed=3), 8), 3, 4)

    def run(m, given):
        mine = fill(m.ReplayBuffer(5, 3, 1, seed=3), 8)
        seen = [batch_fields(mine.sample(5), "sample(5)")["rewards"] for _ in range(20)]
        mine = fill(m.ReplayBuffer(5, 3, 1, seed=3), 8)
        return {"rewards": seen, "draws": [batch_fields(mine.sample(4), "sample(4)") for _ in range(3)]}

    def judge(got, given, expected):
        seen = {int(r) for rewards in got["rewards"] for r in C.to_numpy(rewards).reshape(-1)}
        if 7 not in seen:
            C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, the newest ones never come out of "
                   f"sample() (seen: {sorted(seen)}): the buffer never overwrites; wrap the index round with "
                   "% capacity and keep writing")
        if seen - {3, 4, 5, 6, 7}:
            C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, sample() still returns transitions "
                   f"{sorted(seen - {3, 4, 5, 6, 7})}: when the buffer is full the oldest must be overwritten, so only "
                   "3..7 remain")
        for k, (mine, want) in enumerate(zip(got["draws"], expected)):
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} after the buffer wrapped round",
                               atol=1e-6)


@graded(EX, 1, "sample raises a ValueError when fewer than batch_size transitions are stored",
        hint="if batch_size > self.size: raise ValueError(...) with a message saying how many are stored.")
class test_sample_refuses_too_few:
    def run(m, given):
        buffer = fill(m.ReplayBuffer(100, 3, 1, seed=0), 3)
        try:
            batch = buffer.sample(8)
        except ValueError:
            return {"raised": "ValueError"}
        except NotImplementedError:
            raise
        except Exception as e:  # noqa: BLE001
            return {"raised": type(e).__name__, "message": str(e)[:300]}
        return {"raised": None, "rewards": C.seen(getattr(batch, "rewards", batch))}

    def judge(got, given, expected):
        if got["raised"] == "ValueError":
            return
        if got["raised"]:
            C.fail(f"sample(8) with 3 transitions stored raised {got['raised']}: {got.get('message', '')}; expected "
                   "a ValueError that says only 3 are stored")
        C.fail(f"sample(8) with only 3 transitions stored returned a batch (rewards {C.fmt(got['rewards'])}): raise "
               "a ValueError instead (a batch of rows that were never written is garbage)")
