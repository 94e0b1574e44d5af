"""Hidden tests of exercise 5."""

from __future__ import annotations

from autograder import checks as C
from autograder.registry import graded

EX = "ex05"


@graded(EX, 1, "three-dimensional noises with other settings match the reference", hidden=True,
        hint="Every setting of the constructor matters: act_dim, sigma, theta, dt and mu.",
        code_hint="In GaussianNoise.noise and OrnsteinUhlenbeckNoise.noise: use the object's own attributes, never "
                  "the default values.")
class test_other_settings:
    def reference():
        from ddpg_ref.noise import GaussianNoise, OrnsteinUhlenbeckNoise

        g = GaussianNoise(3, 0.05, seed=9)
        ou = OrnsteinUhlenbeckNoise(3, theta=0.3, sigma=0.4, dt=0.1, mu=-0.2, seed=9)
        return {}, {"gaussian": [g.noise() for _ in range(10)], "ou": [ou.noise() for _ in range(10)]}

    def run(m, given):
        g = m.GaussianNoise(3, 0.05, seed=9)
        ou = m.OrnsteinUhlenbeckNoise(3, theta=0.3, sigma=0.4, dt=0.1, mu=-0.2, seed=9)
        return {"gaussian": [C.seen(g.noise()) for _ in range(10)], "ou": [C.seen(ou.noise()) for _ in range(10)]}

    def judge(got, given, expected):
        for name in ("gaussian", "ou"):
            for t, (mine, want) in enumerate(zip(got[name], expected[name])):
                C.expect_close(mine, want, f"draw {t + 1} of the {name} noise with act_dim=3", atol=1e-9)
