"""Hidden tests of exercise 7."""

from __future__ import annotations

from autograder.graded.ex07_ddpg import (
    CONFIG,
    TRACE,
    TRACE_SEED,
    _run_updates,
    judge_trace,
    judge_updates,
    probe_weight_set,
    ref_batches,
    run_trace,
    test_loop_trace,
    test_update_matches_reference,
)
from autograder.registry import graded

EX = "ex07"
GAMMA, TAU = 0.99, 0.3
OTHER = CONFIG.replace(gamma=GAMMA, tau=TAU, batch_size=32)
LATE_BATCH = TRACE.replace(learning_starts=10, batch_size=40)  # the minibatch, not the warm-up, starts the updates
LATE_STEPS = 90


@graded(EX, 1, "ddpg_update with gamma = 0.99 and tau = 0.3 on batches of 32 matches the reference", hidden=True,
        hint="The update must use the discount and the soft-update rate it is given, whatever their values.",
        code_hint="gamma goes into the TD target, tau into both soft updates; nothing in the update depends on a "
                  "fixed batch size.")
class test_update_other_settings:
    def reference():
        return test_update_matches_reference.reference(probe_weight_set(50), ref_batches(seed=3, n=128, batch=32,
                                                                                         count=2), OTHER)

    def run(m, given):
        return _run_updates(m, given, GAMMA, TAU)

    def judge(got, given, expected):
        judge_updates(got, expected, f"ddpg_update with gamma={GAMMA}, tau={TAU}")


@graded(EX, 1, "train() step by step when the minibatch, not the warm-up, is the last to be ready", hidden=True,
        hint="Updates need both: learning started AND a whole minibatch in the buffer. Here batch_size is larger "
             "than learning_starts, so the first update waits for the buffer.",
        code_hint="should_update checks the buffer's length against config.batch_size, not only the step.",
        timeout=30.0)
class test_loop_trace_late_batch:
    def reference():
        return test_loop_trace.reference(LATE_BATCH, LATE_STEPS, TRACE_SEED + 1)

    def run(m, given):
        return run_trace(m, given["weights"], LATE_BATCH, LATE_STEPS, TRACE_SEED + 1)

    def judge(got, given, expected):
        judge_trace(got, expected, LATE_BATCH, LATE_STEPS)


@graded(EX, 1, "ddpg_update on minibatches of ONE transition matches the reference", hidden=True,
        hint="Every tensor of a minibatch keeps its batch dimension, also when B = 1: Q and y are (1,), not scalars.",
        code_hint="Look for a squeeze() or an indexing that drops the batch dimension when it has size 1.")
class test_update_batch_of_one:
    def reference():
        return test_update_matches_reference.reference(probe_weight_set(60), ref_batches(seed=5, batch=1, count=3))

    def run(m, given):
        return _run_updates(m, given, CONFIG.gamma, CONFIG.tau)

    def judge(got, given, expected):
        judge_updates(got, expected, "ddpg_update on minibatches of 1")
