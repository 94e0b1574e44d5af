"""Hidden tests of exercise 10."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex10_sac import (
    CONFIG,
    ProbeBody,
    _gaussian_inputs,
    _obs,
    _target_inputs,
    judge_sac,
    run_sac_updates,
    sac_batches,
    sac_weights,
    test_sac_update_matches_reference,
    torch_log_prob,
)
from autograder.probes import loaded, probe_weights
from autograder.registry import graded

EX = "ex10"
LOW, HIGH = (-1.0, 0.0), (3.0, 2.0)
TWO_DIMS = CONFIG.replace(gamma=0.99, init_alpha=0.2)  # target_entropy None: -2 for two action dimensions
ONE_ROW = CONFIG.replace(tau=0.01, target_entropy=-0.5, alpha_lr=3e-2)
WIDE_LOW, WIDE_HIGH = [-1.0, -3.0, 0.0], [1.0, 1.0, 0.5]


@graded(
    EX,
    1,
    "sac_update with two action dimensions and asymmetric bounds (target entropy -2) matches the reference",
    hidden=True,
    hint="Nothing in the update may assume one action dimension: the default target entropy is -act_dim, and "
    "gamma, tau, the initial alpha and the learning rates come from the config.",
    code_hint="target_entropy from the number of action dimensions when config.target_entropy is None; "
    "config.gamma and config.tau, no constants.",
)
class test_sac_update_two_dims:
    def reference():
        return test_sac_update_matches_reference.reference(
            sac_weights(70, LOW, HIGH),
            sac_batches(seed=3, count=3, act_dim=2, low=LOW, high=HIGH),
            TWO_DIMS,
            [211, 212, 213],
            LOW,
            HIGH,
        )

    def run(m, given):
        return run_sac_updates(m, given, TWO_DIMS)

    def judge(got, given, expected):
        judge_sac(got, expected, "sac_update with act_dim 2, bounds [-1, 0] to [3, 2], gamma 0.99, init_alpha 0.2")


@graded(
    EX,
    1,
    "sac_update on minibatches of ONE transition, with config.target_entropy = -0.5",
    hidden=True,
    hint="Every tensor of a minibatch keeps its batch dimension, also when B = 1; a target entropy given by the "
    "config replaces the default -act_dim.",
    code_hint="Look for a squeeze() that drops the batch dimension, and for where the target entropy comes from.",
)
class test_sac_update_batch_of_one:
    def reference():
        return test_sac_update_matches_reference.reference(
            sac_weights(80), sac_batches(seed=5, batch=1, count=3), ONE_ROW, [301, 302, 303]
        )

    def run(m, given):
        return run_sac_updates(m, given, ONE_ROW)

    def judge(got, given, expected):
        judge_sac(got, expected, "sac_update on minibatches of 1 with target_entropy -0.5, tau 0.01")


@graded(
    EX,
    1,
    "the log-probability, the sample and the soft target on other shapes, discounts and temperatures",
    hidden=True,
    hint="B = 1 and three action dimensions, gamma 0.99 and 0, alpha as a tensor: the functions must keep (B,) "
    "and (B, act_dim) and use the arguments they are given.",
    code_hint="Sum over the last dimension only; no squeeze; alpha and gamma as passed.",
)
class test_other_shapes:
    def reference():
        from ddpg_ref.sac import GaussianActor, soft_td_target

        weights = probe_weights(ProbeBody(3, 6), 33, std=0.4)
        actor = GaussianActor(3, 3, WIDE_LOW, WIDE_HIGH, hidden=(4,))
        actor.net = loaded(ProbeBody(3, 6), weights)
        with torch.no_grad():
            actions, log_prob = actor.sample(_obs(1), torch.Generator().manual_seed(9))
            r, d, q, lp = _target_inputs(n=5, seed=6)
            return {"weights": weights}, {
                "wide": torch_log_prob(*_gaussian_inputs(1, 3, seed=4)),
                "narrow": torch_log_prob(*_gaussian_inputs(5, 1, seed=5)),
                "actions": actions,
                "log_prob": log_prob,
                "y_099": soft_td_target(r, d, q, lp, 0.99, torch.tensor(0.05)),
                "y_0": soft_td_target(r, d, q, lp, 0.0, 0.7),
            }

    def run(m, given):
        actor = m.GaussianActor(3, 3, WIDE_LOW, WIDE_HIGH, hidden=(4,), net=loaded(ProbeBody(3, 6), given["weights"]))
        with torch.no_grad():
            actions, log_prob = actor.sample(_obs(1), generator=torch.Generator().manual_seed(9))
        return {
            "wide": C.seen(m.squashed_log_prob(*_gaussian_inputs(1, 3, seed=4))),
            "narrow": C.seen(m.squashed_log_prob(*_gaussian_inputs(5, 1, seed=5))),
            "actions": C.seen(actions),
            "log_prob": C.seen(log_prob),
            "y_099": C.seen(m.soft_td_target(*_target_inputs(n=5, seed=6), 0.99, torch.tensor(0.05))),
            "y_0": C.seen(m.soft_td_target(*_target_inputs(n=5, seed=6), 0.0, 0.7)),
        }

    def judge(got, given, expected):
        cases = (
            ("wide", "squashed_log_prob on (1, 3) inputs", (1,), 1e-4),
            ("narrow", "squashed_log_prob on (5, 1) inputs", (5,), 1e-4),
            ("actions", "GaussianActor.sample's actions for obs (1, 3), act_dim 3", (1, 3), 1e-5),
            ("log_prob", "GaussianActor.sample's log_prob for obs (1, 3), act_dim 3", (1,), 1e-4),
            ("y_099", "soft_td_target with gamma 0.99, alpha a tensor 0.05, B = 5", (5,), 1e-5),
            ("y_0", "soft_td_target with gamma 0 (y is the reward alone)", (5,), 1e-5),
        )
        for key, what, shape, atol in cases:
            C.expect_tensor(got[key], what, shape=shape)
            C.expect_close(got[key], expected[key], what, atol=atol)
