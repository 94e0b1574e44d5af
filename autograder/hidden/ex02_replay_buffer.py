"""Hidden tests of exercise 2."""

from __future__ import annotations

import numpy as np

from autograder import checks as C
from autograder.graded.ex02_replay_buffer import batch_fields, fill, row_problem, stacked_rows
from autograder.registry import graded

EX = "ex02"


@graded(EX, 1, "other sizes: capacity 7, obs_dim 5, act_dim 2, wrapped round, sampled whole", hidden=True,
        hint="Use capacity, obs_dim and act_dim everywhere: no 3 or 1 written into the code.",
        code_hint="every shape in __init__ and every wrap-round in add() comes from the constructor's arguments.")
class test_other_sizes:
    def run(m, given):
        mine = fill(m.ReplayBuffer(7, 5, 2, seed=11), 12, 5, 2)
        batches = [mine.sample(6) for _ in range(4)]
        fields = [batch_fields(b, "sample(6)") for b in batches]
        shapes_ok = all(C.shape_of(f["obs"]) == (6, 5) and C.shape_of(f["actions"]) == (6, 2) for f in fields)
        return {"len": C.seen(len(mine)), "rows": C.seen(np.asarray(mine.rewards).copy()), "fields": fields[0],
                "sampled": stacked_rows(batches, 5, 2) if shapes_ok else None}

    def judge(got, given, expected):
        if not got["len"].is_number or got["len"].value != 7:
            C.fail(f"after 12 adds into a buffer of capacity 7, len() is {C.fmt(got['len'])}; expected 7")
        if not C.close(got["rows"], [7.0, 8.0, 9.0, 10.0, 11.0, 5.0, 6.0], atol=0):
            C.fail(f"after adding transitions 0..11 to a buffer of capacity 7, self.rewards is {C.fmt(got['rows'])}; "
                   "expected [7, 8, 9, 10, 11, 5, 6]")
        shapes = {"obs": (6, 5), "actions": (6, 2), "rewards": (6,), "next_obs": (6, 5), "terminated": (6,)}
        for name, shape in shapes.items():
            C.expect_tensor(got["fields"][name], f"batch.{name} of sample(6) (capacity 7, obs_dim 5, act_dim 2)",
                            shape=shape)
        if got["sampled"] is None:
            C.fail("sample(6) (obs_dim 5, act_dim 2) returned batches of different shapes from one call to the next")
        problem = row_problem(C.to_numpy(got["sampled"]), 5, 2, range(5, 12))
        if problem:
            C.fail(f"sample(6) from a buffer of capacity 7 after 12 adds (obs_dim 5, act_dim 2): {problem}")


@graded(EX, 1, "add() takes what a gymnasium env gives (float64 arrays, NumPy scalars and bools), sample(1) works",
        hidden=True,
        hint="An env gives float64 observations, a NumPy float reward and NumPy bools: the buffer stores them in its "
             "float32 rows, the flag as 1.0 or 0.0.",
        code_hint="add() writes into the float32 arrays (NumPy converts on assignment); sample(1) keeps the batch "
                  "dimension.")
class test_env_types:
    def run(m, given):
        buffer = m.ReplayBuffer(4, 3, 1, seed=2)
        obs = np.array([0.5, -0.25, 1.0])
        buffer.add(obs, np.array([1.5]), np.float64(-3.25), obs + 1.0, np.bool_(True))
        return batch_fields(buffer.sample(1), "sample(1)")

    def judge(got, given, expected):
        want = {"obs": [[0.5, -0.25, 1.0]], "actions": [[1.5]], "rewards": [-3.25], "next_obs": [[1.5, 0.75, 2.0]],
                "terminated": [1.0]}
        for name, value in want.items():
            what = f"batch.{name} of sample(1) after one add of env-typed values"
            C.expect_tensor(got[name], what, shape=np.shape(value))
            C.expect_close(got[name], np.asarray(value, dtype=np.float32), what, atol=1e-6)
