"""Hidden tests of exercise 2."""

from __future__ import annotations

from autograder import checks as C
from autograder.graded.ex02_replay_buffer import FIELDS, batch_fields, fill, ref_buffer, ref_draws
from autograder.registry import graded

EX = "ex02"


@graded(EX, 1, "other sizes: capacity 7, obs_dim 5, act_dim 2, wrapped round, samples like the reference", hidden=True,
        hint="Use capacity, obs_dim and act_dim everywhere: no 3 or 1 written into the code.")
class test_other_sizes:
    def reference():
        return {}, ref_draws(fill(ref_buffer(7, 5, 2, seed=11), 12, 5, 2), 4, 6)

    def run(m, given):
        mine = fill(m.ReplayBuffer(7, 5, 2, seed=11), 12, 5, 2)
        return {"len": C.seen(len(mine)), "draws": [batch_fields(mine.sample(6), "sample(6)") for _ in range(4)]}

    def judge(got, given, expected):
        if not got["len"].is_number or got["len"].value != 7:
            C.fail(f"after 12 adds into a buffer of capacity 7, len() is {C.fmt(got['len'])}; expected 7")
        for k, (mine, want) in enumerate(zip(got["draws"], expected)):
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} (capacity 7, obs_dim 5, "
                               "act_dim 2)", atol=1e-6)
