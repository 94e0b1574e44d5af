"""Hidden tests of exercise 8."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.graded.ex07_ddpg import as_batch, ref_batches
from autograder.graded.ex08_td3 import CONFIG, NETS, _ref_agent, _student_agent, _weights
from autograder.registry import graded

EX = "ex08"


@graded(EX, 1, "td3_update with policy_delay = 3 over six updates matches the reference", hidden=True,
        hint="Use config.policy_delay, config.target_policy_noise and config.target_noise_clip: no constants.")
class test_policy_delay_three:
    def reference():
        config = CONFIG.replace(policy_delay=3, target_policy_noise=0.1, target_noise_clip=0.25)
        weights, batches = _weights(60), ref_batches(seed=4, count=6)
        ref, nets = _ref_agent(weights)
        ref.config = config
        for step, b in enumerate(batches, start=1):
            torch.manual_seed(200 + step)
            ref.update(as_batch(b))
        return {"weights": weights, "batches": batches}, {name: C.params(n) for name, n in nets.items()}

    def run(m, given):
        config = CONFIG.replace(policy_delay=3, target_policy_noise=0.1, target_noise_clip=0.25)
        agent = _student_agent(m, given["weights"])
        for step, b in enumerate(given["batches"], start=1):
            torch.manual_seed(200 + step)
            m.td3_update(agent, as_batch(b), config)
        return {name: C.params(getattr(agent, name)) for name in NETS}

    def judge(got, given, expected):
        for name in NETS:
            diff = C.max_diff(got[name], expected[name])
            if diff > 1e-5:
                C.fail(f"after six updates with policy_delay=3 agent.{name} differs from the reference's by up to "
                       f"{diff:.3g}")
