"""Exercise 5: exploration noise, compared with ddpg_ref.GaussianNoise / OrnsteinUhlenbeckNoise."""

from __future__ import annotations

import numpy as np

from autograder import checks as C
from autograder.registry import graded

EX = "ex05"
OU_ARGS = {"theta": 0.15, "sigma": 0.2, "dt": 0.5, "mu": 0.1}


def _increments(values: np.ndarray, theta: float, sigma: float, dt: float, mu: float) -> np.ndarray:
    """The standardised random parts of an OU path x_1..x_n started at x_0 = mu: should be N(0, 1) draws."""
    x = np.concatenate([[mu], values])
    return (x[1:] - x[:-1] - theta * (mu - x[:-1]) * dt) / (sigma * np.sqrt(dt))


def _uniform_or_gaussian(z: np.ndarray, what: str) -> None:
    mean, std = float(z.mean()), float(z.std())
    if z.min() >= 0 and abs(mean - 0.5) < 0.1:
        C.fail(f"{what}: the random increments have mean {mean:.2f} and are never negative: they look uniform on "
               "[0, 1) (random()), not Gaussian. Draw them with self.rng.standard_normal(self.act_dim)")
    if abs(mean) > 0.1 or abs(std - 1) > 0.1:
        C.fail(f"{what}: the standardised random increments should be N(0, 1); they have mean {mean:.3f} and standard "
               f"deviation {std:.3f}")


def _first_values(draws: list, what: str) -> np.ndarray:
    """The first element of each draw (each a Seen of shape (1,)), as one array."""
    out = []
    for i, d in enumerate(draws):
        a = C.to_numpy(d).reshape(-1)
        if a.size < 1:
            C.fail(f"{what}: draw {i + 1} is {C.fmt(d)}")
        out.append(float(a[0]))
    return np.asarray(out)


@graded(EX, 2, "GaussianNoise gives sigma * N(0, 1) draws of shape (act_dim,), the reference's for the same seed",
        hint="return self.sigma * self.rng.standard_normal(self.act_dim)")
class test_gaussian_matches_reference:
    def reference():
        from ddpg_ref.noise import GaussianNoise

        ref = GaussianNoise(2, 0.3, seed=5)
        return {}, [ref.noise() for _ in range(20)]

    def run(m, given):
        mine = m.GaussianNoise(2, 0.3, seed=5)
        return [C.seen(mine() if t % 2 else mine.noise()) for t in range(20)]

    def judge(got, given, expected):
        for t, (draw, want) in enumerate(zip(got, expected)):
            C.expect_array(draw, f"draw {t + 1} of GaussianNoise(act_dim=2)", shape=(2,), dtype=None)
            C.expect_close(draw, want, f"draw {t + 1} of GaussianNoise(2, sigma=0.3, seed=5)", atol=1e-9)


@graded(EX, 1, "GaussianNoise has mean 0 and standard deviation sigma",
        hint="Scale N(0, 1) draws by sigma; do not add an offset.")
class test_gaussian_statistics:
    def run(m, given):
        noise = m.GaussianNoise(1, 0.5, seed=1)
        return np.array([np.asarray(noise.noise(), dtype=np.float64).reshape(-1)[0] for _ in range(4000)])

    def judge(got, given, expected):
        draws = np.asarray(got, dtype=np.float64)
        if draws.shape != (4000,):
            C.fail("GaussianNoise(1, 0.5) did not give 4000 draws")
        if abs(draws.mean()) > 0.05 or abs(draws.std() - 0.5) > 0.05:
            C.fail(f"4000 draws of GaussianNoise(1, sigma=0.5) have mean {draws.mean():.3f} and standard deviation "
                   f"{draws.std():.3f}; expected about 0 and 0.5")


@graded(EX, 2, "OrnsteinUhlenbeckNoise follows x <- x + theta (mu - x) dt + sigma sqrt(dt) N(0, 1), as the reference",
        hint="dx = theta * (mu - x) * dt + sigma * np.sqrt(dt) * self.rng.standard_normal(act_dim); "
             "self.x = self.x + dx; return self.x.copy().")
class test_ou_matches_reference:
    def reference():
        from ddpg_ref.noise import OrnsteinUhlenbeckNoise

        ref = OrnsteinUhlenbeckNoise(2, seed=3, **OU_ARGS)
        return {}, [ref.noise() for _ in range(50)]

    def run(m, given):
        mine = m.OrnsteinUhlenbeckNoise(2, seed=3, **OU_ARGS)
        draws = [C.seen(mine.noise()) for _ in range(50)]
        return {"draws": draws, "returns_state": mine.noise() is mine.x}

    def judge(got, given, expected):
        for t, (draw, want) in enumerate(zip(got["draws"], expected)):
            C.expect_array(draw, f"step {t + 1} of OrnsteinUhlenbeckNoise(act_dim=2)", shape=(2,), dtype=None)
            C.expect_close(draw, want, f"step {t + 1} of OrnsteinUhlenbeckNoise(2, theta=0.15, sigma=0.2, dt=0.5, "
                           "mu=0.1, seed=3)", atol=1e-9)
        if got["returns_state"]:
            C.fail("noise() returns self.x itself: return a copy, or the caller's array changes at the next step")


@graded(EX, 2, "the OU noise's random increments are Gaussian (mean 0), not uniform",
        hint="self.rng.standard_normal(self.act_dim), not self.rng.random(...) (uniform on [0, 1), mean 0.5).")
class test_ou_increments_gaussian:
    ARGS = {"theta": 0.15, "sigma": 1.0, "dt": 1.0, "mu": 0.0}

    def run(m, given):
        noise = m.OrnsteinUhlenbeckNoise(1, seed=0, **test_ou_increments_gaussian.ARGS)
        return np.array([np.asarray(noise.noise(), dtype=np.float64).reshape(-1)[0] for _ in range(4000)])

    def judge(got, given, expected):
        values = np.asarray(got, dtype=np.float64).reshape(-1)
        _uniform_or_gaussian(_increments(values, **test_ou_increments_gaussian.ARGS),
                             "OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=1, dt=1)")


@graded(EX, 2, "OU reset() puts the process back at mu",
        hint="reset: self.x = np.full(self.act_dim, self.mu); the trainer calls it at the start of every episode.")
class test_ou_reset:
    def reference():
        from ddpg_ref.noise import OrnsteinUhlenbeckNoise

        ref = OrnsteinUhlenbeckNoise(2, seed=4, **OU_ARGS)
        for _ in range(30):
            ref.noise()
        ref.reset()
        return {}, ref.noise()

    def run(m, given):
        mine = m.OrnsteinUhlenbeckNoise(2, seed=4, **OU_ARGS)
        for _ in range(30):
            mine.noise()
        drifted = C.seen(np.array(mine.x, copy=True))
        mine.reset()
        return {"drifted": drifted, "after_reset": C.seen(np.array(mine.x, copy=True)), "next": C.seen(mine.noise())}

    def judge(got, given, expected):
        x = got["after_reset"]
        if not C.close(x, np.full(2, OU_ARGS["mu"]), atol=1e-8):
            C.fail(f"after 30 steps and reset() the OU state is {C.fmt(x)} (it was {C.fmt(got['drifted'])}); reset() "
                   f"must put it back at mu = {OU_ARGS['mu']}, or one episode's drift leaks into the next")
        C.expect_close(got["next"], expected, "the first value after reset()", atol=1e-9)


class _Constant:
    def __init__(self, value):
        self.value = np.asarray(value, dtype=np.float64)

    def noise(self):
        return self.value.copy()

    __call__ = noise

    def reset(self):
        pass


@graded(EX, 1, "explore(action, noise, low, high) adds the noise in the env's units and clips to the bounds",
        hint="clip(action + (high - low) / 2 * noise(), low, high), as float32.")
class test_explore:
    CASES = [([0.0], [0.25], [-2.0], [2.0], [0.5]), ([1.9], [0.5], [-2.0], [2.0], [2.0]),
             ([-1.5], [-0.5], [-2.0], [2.0], [-2.0]), ([0.5], [0.2], [0.0], [1.0], [0.6])]

    def run(m, given):
        return [C.seen(m.explore(np.array(action, dtype=np.float32), _Constant(n), np.array(low, dtype=np.float32),
                                 np.array(high, dtype=np.float32)))
                for action, n, low, high, _ in test_explore.CASES]

    def judge(got, given, expected):
        for (action, n, low, high, want), mine in zip(test_explore.CASES, got):
            what = f"explore(action={action}, noise={n}, low={low}, high={high})"
            C.expect_array(mine, what, shape=(1,), dtype=np.float32)
            C.expect_close(mine, want, what, atol=1e-6,
                           hint="The noise is in normalised units: multiply it by (high - low) / 2, add, then clip.")
