"""Exercise 2: the replay buffer: its storage and ring by behaviour, its sampling statistically and, for the same
seed, row for row against ddpg_ref.ReplayBuffer; two questions."""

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


def stacked_rows(batches: list, obs_dim: int, act_dim: int) -> np.ndarray:
    """The sampled rows of several batches as one (rows, 2 obs_dim + act_dim + 2) float64 array (student's process)."""
    rows = []
    for batch in batches:
        parts = [np.asarray(C.to_numpy(getattr(batch, f)), dtype=np.float64) for f in FIELDS]
        rows.append(np.concatenate([p.reshape(len(parts[0]), -1) for p in parts], axis=1))
    return np.concatenate(rows)


def row_problem(rows: np.ndarray, obs_dim: int, act_dim: int, added: range) -> str:
    """'' if every row is one whole transition of `added` (see transition()), else what is wrong, in words."""
    rewards, next_obs = rows[:, obs_dim + act_dim], rows[:, obs_dim + act_dim + 1:-1]
    unwritten = np.all(next_obs == 0.0, axis=1)
    if unwritten.any():
        return (f"{int(unwritten.sum())} of the {len(rows)} sampled rows are all zeros: rows that were never written "
                f"(the buffer holds {len(added)} transitions). Only the rows that hold a transition may be drawn")
    if not set(rewards.tolist()) <= {float(i) for i in added}:
        strange = sorted(set(rewards.tolist()) - {float(i) for i in added})[:5]
        return f"sampled rewards {strange} were never added (the transitions added had rewards {added.start}..." \
               f"{added.stop - 1}): check that add() writes every field to the row self.index"
    r = rewards[:, None]
    want_obs = r + 0.25 * np.arange(obs_dim)
    want = np.concatenate([want_obs, np.repeat(-0.5 * r, act_dim, axis=1), r, want_obs + 100.0,
                           (rewards.astype(int) % 3 == 2)[:, None]], axis=1)
    mixed = ~np.all(np.isclose(rows, want, atol=1e-6), axis=1)
    if mixed.any():
        return (f"{int(mixed.sum())} of the {len(rows)} sampled rows mix different transitions (e.g. the reward of "
                f"transition {int(rewards[mixed][0])} with an obs or an action of another): every field of a batch "
                "row must come from the same stored row")
    return ""


# ---- storage ---------------------------------------------------------------------------------------------------------

@graded(EX, 2, "the storage is preallocated: five float32 arrays with capacity rows, made once in __init__",
        hint="A replay buffer knows its capacity when it is made, so it reserves all its memory then, once. An add "
             "writes one row in place, and costs the same whether the buffer holds ten transitions or a million.",
        code_hint="__init__ makes self.obs, self.actions, self.rewards, self.next_obs and self.terminated with the "
                  "shapes and dtype of the class docstring; add() assigns into one row of each, it builds no array.")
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
        first = {name: C.seen(np.asarray(getattr(buffer, name))[:10]) for name in ("obs", "terminated")
                 if getattr(buffer, name, None) is not None}
        return {"containers": containers, "arrays": arrays, "same_after_add": same, "first": first}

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
            C.expect_array(value, f"self.{name} right after ReplayBuffer({capacity}, obs_dim=3, act_dim=2)",
                           shape=shape, dtype=np.float32)
        for name, same in got["same_after_add"].items():
            if not same:
                C.fail(f"self.{name} is a new array after add(): write into the preallocated rows in place instead of "
                       "building a new array each time (np.append copies everything: O(n) per add)")
        want = np.stack([transition(i, 3, 2)[0] for i in range(10)])
        if not C.close(got["first"].get("obs"), want, atol=1e-6):
            C.fail(f"after 10 adds, self.obs[:10] should hold the 10 observations in the order they came; got "
                   f"{C.fmt(got['first'].get('obs'))}")
        flags = np.array([float(transition(i)[4]) for i in range(10)])
        if not C.close(got["first"].get("terminated"), flags, atol=0):
            C.fail(f"after 10 adds whose terminated flags were {[bool(f) for f in flags]}, self.terminated[:10] is "
                   f"{C.fmt(got['first'].get('terminated'))}; expected 1.0 where the flag was True, 0.0 elsewhere")


@graded(EX, 1, "len(buffer) counts the stored transitions, up to the capacity",
        hint="len(buffer) is how many transitions the buffer holds now: it grows with every add until the buffer is "
             "full, then stays there, because each new transition replaces an old one.",
        code_hint="self.size, updated at the end of add(), is what __len__ returns.")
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
                past = " (it grows past the capacity: the buffer cannot hold more than 5)" if (
                    length.is_number and length.value > 5) else ""
                C.fail(f"after {added} adds into a buffer of capacity 5, len(buffer) is {C.fmt(length)}; expected "
                       f"{min(added, 5)}{past}")


@graded(EX, 2, "when full, the buffer overwrites the oldest transitions (a ring)",
        hint="The write position goes round and round the rows: after the last row it comes back to the first, where "
             "the oldest transition is. A full buffer therefore always holds the capacity most recent transitions.",
        code_hint="add(): after writing row self.index, move self.index on so that it comes back to 0 after row "
                  "capacity - 1 (no if needed); check self.rewards after 8 adds into a buffer of capacity 5.")
class test_ring_overwrites_oldest:
    def run(m, given):
        mine = fill(m.ReplayBuffer(5, 3, 1, seed=3), 8)
        rewards = [batch_fields(mine.sample(5), "sample(5)")["rewards"] for _ in range(20)]
        rows = C.seen(np.asarray(mine.rewards).copy()) if hasattr(mine, "rewards") else C.seen(None)
        return {"rewards": rewards, "rows": rows, "index": C.seen(getattr(mine, "index", None))}

    def judge(got, given, expected):
        seen = {int(r) for rewards in got["rewards"] for r in C.to_numpy(rewards).reshape(-1)}
        if 7 not in seen:
            C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, the newest ones never come out of "
                   f"sample() (seen: {sorted(seen)}): the buffer never overwrites; when it is full a new transition "
                   "must replace the oldest")
        if not C.close(got["rows"], [5.0, 6.0, 7.0, 3.0, 4.0], atol=0):
            C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, self.rewards is {C.fmt(got['rows'])}; "
                   "expected [5, 6, 7, 3, 4]: transitions 5, 6 and 7 overwrite rows 0, 1 and 2, where the oldest were")
        if seen - {3, 4, 5, 6, 7}:
            C.fail(f"after adding transitions 0..7 to a buffer of capacity 5, sample() still returns transitions "
                   f"{sorted(seen - {3, 4, 5, 6, 7})}: when the buffer is full the oldest must be overwritten, so only "
                   "3..7 remain")
        if not got["index"].is_number or got["index"].value != 3:
            C.fail(f"after 8 adds into a buffer of capacity 5, self.index is {C.fmt(got['index'])}; expected 3, the "
                   "row the next transition goes to")


# ---- sampling --------------------------------------------------------------------------------------------------------

@graded(EX, 2, "sample(B) returns float32 tensors: obs (B, obs_dim), actions (B, act_dim), rewards and terminated (B,)",
        hint="Gathering B rows of a (capacity, d) array gives (B, d), and of a (capacity,) array gives (B,): rewards "
             "and terminated stay (B,), the shape of Q in this course, even for a batch of one.",
        code_hint="sample(): index each of the five arrays with the same array of B row numbers, and turn each result "
                  "into a torch tensor that keeps the arrays' float32 (reshape nothing).")
class test_sample_shapes:
    SIZES = (8, 1)

    def run(m, given):
        buffer = fill(m.ReplayBuffer(100, 3, 2, seed=0), 20, 3, 2)
        return [batch_fields(buffer.sample(b), f"sample({b})") for b in test_sample_shapes.SIZES]

    def judge(got, given, expected):
        for b, fields in zip(test_sample_shapes.SIZES, got):
            shapes = {"obs": (b, 3), "actions": (b, 2), "rewards": (b,), "next_obs": (b, 3), "terminated": (b,)}
            for name, shape in shapes.items():
                what = f"batch.{name} of sample({b}) (obs_dim=3, act_dim=2)"
                if len(shape) == 1 and C.shape_of(fields[name]) == (b, 1):
                    C.fail(f"{what}: expected shape ({b},), got ({b}, 1). Rewards and terminated flags are (B,) in "
                           "this course: a (B, 1) reward added to a (B,) Q broadcasts to (B, B) without an error")
                if C.shape_of(fields[name]) == shape[1:] and b == 1:
                    C.fail(f"{what}: expected shape {shape}, got {C.shape_of(fields[name])}: at B = 1 the batch "
                           "dimension was removed (a squeeze without a dimension removes every size-1 dimension)")
                C.expect_tensor(fields[name], what, shape=shape)


@graded(EX, 2, "sample draws uniformly, with replacement, whole transitions from the stored rows only",
        hint="Each draw picks one of the n stored transitions, each with probability 1/n, independently of the other "
             "draws (so a batch may hold a transition twice), and returns all five fields of that one transition. "
             "Rows that were never written hold zeros and must never be drawn.",
        code_hint="sample(): one array of B row numbers between 0 and self.size - 1 (both included), used for every "
                  "field; look at which end of the Generator's integers range is excluded.")
class test_sample_uniform_with_replacement:
    CAPACITY, STORED, BATCH, BATCHES = 40, 10, 10, 300

    def run(m, given):
        t = test_sample_uniform_with_replacement
        buffer = fill(m.ReplayBuffer(t.CAPACITY, 3, 1, seed=1), t.STORED)
        batches = [buffer.sample(t.BATCH) for _ in range(t.BATCHES)]
        first = batch_fields(batches[0], f"sample({t.BATCH})")
        shapes_ok = all(C.shape_of(first[f]) == s for f, s in zip(FIELDS, ((10, 3), (10, 1), (10,), (10, 3), (10,))))
        return {"first": first, "rows": stacked_rows(batches, 3, 1) if shapes_ok else None}

    def judge(got, given, expected):
        t = test_sample_uniform_with_replacement
        if got["rows"] is None:
            shapes = {f: C.shape_of(v) for f, v in got["first"].items()}
            C.fail(f"sample({t.BATCH}) (obs_dim=3, act_dim=1) returned fields of shapes {shapes}; this test needs obs "
                   f"({t.BATCH}, 3), actions ({t.BATCH}, 1), rewards and terminated ({t.BATCH},) (see the shapes test)")
        rows = C.to_numpy(got["rows"])
        draws = f"{t.BATCHES} batches of {t.BATCH} from a buffer of capacity {t.CAPACITY} holding {t.STORED} " \
                "transitions"
        problem = row_problem(rows, 3, 1, range(t.STORED))
        if problem:
            C.fail(f"{draws}: {problem}")
        rewards = rows[:, 3 + 1].astype(int)
        counts = np.bincount(rewards, minlength=t.STORED)
        never = [i for i in range(t.STORED) if counts[i] == 0]
        if never:
            C.fail(f"{draws}: transition(s) {never} were never drawn, while each should come out about "
                   f"{len(rewards) // t.STORED} times: the range of row numbers leaves out a stored row")
        mean = len(rewards) / t.STORED
        chi2 = float(((counts - mean) ** 2 / mean).sum())
        if chi2 > 45.0:  # chi-square with 9 degrees of freedom: P(> 45) < 1e-6 for uniform draws
            C.fail(f"{draws}: the transitions were drawn {counts.tolist()} times; uniform draws give about "
                   f"{mean:.0f} each (chi-square {chi2:.0f}, far above the 9 expected): some rows are favoured")
        per_batch = rewards.reshape(t.BATCHES, t.BATCH)
        repeats = sum(len(set(b.tolist())) < t.BATCH for b in per_batch)
        if repeats == 0:
            C.fail(f"{draws}: no batch ever holds a transition twice, so the draws are without replacement; with "
                   f"replacement (independent draws) almost every batch of 10 from 10 repeats one")


@graded(EX, 1, "the same seed gives the same batches, whatever else draws random numbers",
        hint="Reproducible runs need each buffer to own its random numbers: a Generator made from the seed, used for "
             "nothing else. Random sources shared by the whole process (np.random's functions, random, torch) are "
             "advanced by everything else that runs, so two buffers with the same seed would disagree.",
        code_hint="__init__ keeps the Generator made from `seed` as self.rng; sample() draws from self.rng only.")
class test_sample_reproducible:
    def run(m, given):
        a, b = (fill(m.ReplayBuffer(30, 3, 1, seed=5), 12) for _ in range(2))
        c = fill(m.ReplayBuffer(30, 3, 1, seed=6), 12)
        out = {"a": [], "b": [], "c": []}
        for _ in range(4):  # interleaved, so that a shared random source gives a and b different batches
            for name, buffer in (("a", a), ("b", b), ("c", c)):
                out[name].append(batch_fields(buffer.sample(6), "sample(6)")["rewards"])
        return out

    def judge(got, given, expected):
        a, b, c = ([C.to_numpy(x).reshape(-1).tolist() for x in got[k]] for k in ("a", "b", "c"))
        if a != b:
            C.fail(f"two buffers made with seed 5 and filled alike gave different batches (rewards {a[0]} and "
                   f"{b[0]}): the draws come from a random source the whole process shares, not from the buffer's own "
                   "Generator made from the seed")
        if a == c:
            C.fail("buffers made with seeds 5 and 6 gave the same batches: the seed is not used")


@graded(EX, 2, "sample draws the same rows as the reference for the same seed",
        hint="The course promises reproducible batches: with the same seed, your buffer returns the same rows as the "
             "reference's. That needs the same draw from the same Generator. Another valid way of drawing loses only "
             "this test (the test of uniform sampling checks its statistics).",
        code_hint="sample(): a single call of self.rng.integers for all B row numbers at once, over the rows that "
                  "hold a transition (mind which end of its range is excluded); then the rows gathered in that order.")
class test_sample_matches_reference:
    def reference():
        return {}, ref_draws(fill(ref_buffer(50, 3, 1, seed=7), 20), 3, 8)

    def run(m, given):
        mine = fill(m.ReplayBuffer(50, 3, 1, seed=7), 20)
        return [batch_fields(mine.sample(8), "sample(8)") for _ in range(3)]

    def judge(got, given, expected):
        for k, (mine, want) in enumerate(zip(got, expected)):
            for name in FIELDS:
                C.expect_tensor(mine[name], f"batch.{name} of sample(8)", shape=np.shape(want[name]))
            rows = np.concatenate([C.to_numpy(mine[f]).astype(np.float64).reshape(8, -1) for f in FIELDS], axis=1)
            problem = row_problem(rows, 3, 1, range(20))
            if problem:
                C.fail(f"sample(8) from a buffer of capacity 50 holding 20 transitions: {problem}")
            got_rows, want_rows = C.to_numpy(mine["rewards"]).astype(int).tolist(), want["rewards"].astype(int).tolist()
            if got_rows != want_rows:
                order = (" (the same rows in another order)" if sorted(got_rows) == sorted(want_rows) else "")
                C.fail(f"draw {k + 1} with seed 7 returned transitions {got_rows}; the reference's buffer draws "
                       f"{want_rows}{order}. Your batches hold whole stored transitions, but not the reference's draw "
                       "for this seed: that costs this test only, if your sampling is uniform otherwise")


@graded(EX, 1, "sample raises a ValueError when fewer than batch_size transitions are stored (and only then)",
        hint="A batch can only be drawn from transitions that exist: asking for more than are stored is an error the "
             "caller must hear about. A batch as large as what is stored is fine (draws may repeat anyway).",
        code_hint="the first lines of sample(): compare batch_size with self.size, and raise ValueError with a message "
                  "that says how many are stored.")
class test_sample_refuses_too_few:
    def run(m, given):
        def attempt(stored: int, batch_size: int) -> dict:
            buffer = fill(m.ReplayBuffer(100, 3, 1, seed=0), stored)
            try:
                batch = buffer.sample(batch_size)
            except NotImplementedError:
                raise
            except Exception as e:  # noqa: BLE001
                return {"raised": type(e).__name__, "message": str(e)[:300]}
            return {"raised": None, "rewards": C.seen(getattr(batch, "rewards", batch))}

        return {"too_few": attempt(3, 8), "exactly": attempt(5, 5)}

    def judge(got, given, expected):
        few, exact = got["too_few"], got["exactly"]
        if few["raised"] and few["raised"] != "ValueError":
            C.fail(f"sample(8) with 3 transitions stored raised {few['raised']}: {few.get('message', '')}; expected "
                   "a ValueError that says only 3 are stored")
        if not few["raised"]:
            C.fail(f"sample(8) with only 3 transitions stored returned a batch (rewards {C.fmt(few['rewards'])}): "
                   "raise a ValueError instead (a batch of rows that were never written is garbage)")
        if exact["raised"]:
            C.fail(f"sample(5) with exactly 5 transitions stored raised {exact['raised']}: {exact.get('message', '')}. "
                   "A batch as large as the number stored is allowed: only more than are stored is an error")


# ---- questions -------------------------------------------------------------------------------------------------------

def _wrong(got, expected, rtol: float = 1e-6) -> list[int]:
    """Indices of the cases where got (Seen numbers) differs from expected (floats), relatively."""
    out = []
    for i, (g, e) in enumerate(zip(got, expected)):
        value = C.number(g, "your answer")
        if not np.isfinite(value) or abs(value - e) > rtol * max(1.0, abs(e)):
            out.append(i)
    return out


@graded(EX, 1, "question: how many times is one transition drawn during its life in the buffer?",
        hint="A transition lives in a full buffer from its add until the write position comes round to its row "
             "again. In every update, each of the B draws picks that row with probability 1 / capacity. Multiply the "
             "number of updates in its life by the expected draws per update.",
        code_hint="question_expected_replays(capacity, batch_size, updates_per_step) returns a number; write it as a "
                  "formula in the three arguments, and see which of them cancels.")
class test_question_expected_replays:
    CASES = ((1_000_000, 256, 1), (10_000, 64, 1), (50_000, 100, 2), (1_000, 32, 4))

    def reference():
        return {}, [float(c * k * (b / c)) for c, b, k in test_question_expected_replays.CASES]

    def run(m, given):
        return C.answers(m, "question_expected_replays", test_question_expected_replays.CASES)

    def judge(got, given, expected):
        for i in _wrong(got, expected):
            c, b, k = test_question_expected_replays.CASES[i]
            value = C.number(got[i], "question_expected_replays")
            if abs(value - expected[i] / c) <= 1e-9 * max(1.0, expected[i]):
                C.fail(f"question_expected_replays({c}, {b}, {k}) = {value:.6g}: that is the expected number of "
                       "draws in one update (or one step); a transition stays in the buffer for many updates: count "
                       "them all")
            C.fail(f"question_expected_replays(capacity={c}, batch_size={b}, updates_per_step={k}) = {value:.6g} is "
                   "not the expected number of draws of one transition between its add and its overwrite. How many "
                   "steps does it survive, how many updates is that, and how often is a given row drawn per update?")


@graded(EX, 1, "question: how many different transitions does a batch hold, on average?",
        hint="Count by stored rows, not by draws: the number of different transitions in a batch is the sum, over "
             "the n stored rows, of 'was this row drawn at least once?'; an expectation of a sum is the sum of the "
             "expectations, and the B draws are independent.",
        code_hint="question_distinct_in_batch(n_stored, batch_size): first write the probability that one given row "
                  "is missed by one draw, then by all B draws.")
class test_question_distinct_in_batch:
    CASES = ((128, 128), (1_000, 256), (1_000_000, 256), (1, 5), (10, 3))

    def reference():
        out = []
        for n, b in test_question_distinct_in_batch.CASES:
            p_missed = (1.0 - 1.0 / n) ** b
            out.append(float(n * (1.0 - p_missed)))
        return {}, out

    def run(m, given):
        return C.answers(m, "question_distinct_in_batch", test_question_distinct_in_batch.CASES)

    def judge(got, given, expected):
        for i in _wrong(got, expected, rtol=1e-4):
            n, b = test_question_distinct_in_batch.CASES[i]
            value = C.number(got[i], "question_distinct_in_batch")
            if value == min(n, b) and n > 1:
                C.fail(f"question_distinct_in_batch({n}, {b}) = {value:.6g}: that would hold without replacement; "
                       "independent draws with replacement repeat some rows, so a batch holds fewer different ones")
            C.fail(f"question_distinct_in_batch(n_stored={n}, batch_size={b}) = {value:.6g} is not the expected number "
                   "of different transitions in a batch: for one stored row, what is the probability that none of "
                   "the B draws picks it?")
