"""Hidden tests of exercise 8."""

from __future__ import annotations

from autograder.graded.ex07_ddpg import ref_batches
from autograder.graded.ex08_td3 import CONFIG, _weights, judge_td3, run_td3_updates, test_td3_update_matches_reference
from autograder.registry import graded

EX = "ex08"
DELAY_THREE = CONFIG.replace(policy_delay=3, target_policy_noise=0.1, target_noise_clip=0.1)
ONE = CONFIG.replace(target_noise_clip=0.1)


@graded(EX, 1, "td3_update with policy_delay = 3 over six updates matches the reference", hidden=True,
        hint="The delay, the smoothing's std and its clip come from the config: the update must use whatever it "
             "says.",
        code_hint="config.policy_delay, config.target_policy_noise and config.target_noise_clip, no constants.")
class test_policy_delay_three:
    def reference():
        return test_td3_update_matches_reference.reference(_weights(60), ref_batches(seed=4, count=6), DELAY_THREE,
                                                           [201, 202, 203, 204, 205, 206])

    def run(m, given):
        return run_td3_updates(m, given, DELAY_THREE)

    def judge(got, given, expected):
        judge_td3(got, expected, "td3_update with policy_delay=3, target_policy_noise=0.1, target_noise_clip=0.1")


@graded(EX, 1, "td3_update on minibatches of ONE transition matches the reference", hidden=True,
        hint="Every tensor of a minibatch keeps its batch dimension, also when B = 1: both Q's and y are (1,).",
        code_hint="Look for a squeeze() or an indexing that drops the batch dimension when it has size 1.")
class test_td3_update_batch_of_one:
    def reference():
        return test_td3_update_matches_reference.reference(_weights(70), ref_batches(seed=6, batch=1, count=4), ONE,
                                                           [301, 302, 303, 304])

    def run(m, given):
        return run_td3_updates(m, given, ONE)

    def judge(got, given, expected):
        judge_td3(got, expected, "td3_update on minibatches of 1")
