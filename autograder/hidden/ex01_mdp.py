"""Hidden tests of exercise 1."""

from __future__ import annotations

import numpy as np

from autograder import checks as C
from autograder.graded.ex01_mdp import _ref_env, _steps
from autograder.registry import graded

EX = "ex01"


@graded(EX, 1, "reset(seed=7) and 100 random steps with one sub-step follow the reference", hidden=True,
        hint="Nothing in reset or step may depend on the default substeps, max_episode_steps or seed.",
        code_hint="Read self.substeps, self.max_episode_steps and self.dt wherever you use them, not the defaults.")
class test_one_substep_episode:
    def reference():
        actions = np.random.default_rng(5).uniform(-3.0, 3.0, size=(100, 1)).astype(np.float32)
        ref = _ref_env(substeps=1)
        first, _ = ref.reset(seed=7)
        steps = [ref.step(a) for a in actions]
        return {"actions": actions}, {"first": first, "obs": np.stack([s[0] for s in steps]),
                                      "rewards": np.array([s[1] for s in steps])}

    def run(m, given):
        mine = m.PendulumMDP(substeps=1)
        first, _ = mine.reset(seed=7)
        steps = [_steps(mine.step(a.copy()), "step") for a in given["actions"]]
        return {"first": C.seen(first), "obs": np.stack([np.asarray(s[0], dtype=np.float64) for s in steps]),
                "rewards": np.array([float(s[1]) for s in steps])}

    def judge(got, given, expected):
        C.expect_close(got["first"], expected["first"], "the observation after reset(seed=7)", atol=1e-6)
        C.expect_close(got["rewards"], expected["rewards"], "the rewards of 100 steps with substeps=1", atol=1e-5)
        C.expect_close(got["obs"], expected["obs"], "the observations of 100 steps with substeps=1", atol=1e-5)
