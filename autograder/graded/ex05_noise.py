"""Exercise 5: exploration noise, compared with ddpg_ref.GaussianNoise / OrnsteinUhlenbeckNoise."""

from __future__ import annotations

import numpy as np

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.noise import GaussianNoise as RefGaussian
from ddpg_ref.noise import OrnsteinUhlenbeckNoise as RefOU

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


@graded(EX, 2, "GaussianNoise gives sigma * N(0, 1) draws of shape (act_dim,), the reference's for the same seed",
        hint="return self.sigma * self.rng.standard_normal(self.act_dim)")
def test_gaussian_matches_reference(m):
    mine, ref = m.GaussianNoise(2, 0.3, seed=5), RefGaussian(2, 0.3, seed=5)
    for t in range(20):
        got = mine() if t % 2 else mine.noise()
        C.expect_array(got, f"draw {t + 1} of GaussianNoise(act_dim=2)", shape=(2,), dtype=None)
        C.expect_close(got, ref.noise(), f"draw {t + 1} of GaussianNoise(2, sigma=0.3, seed=5)", atol=1e-9)


@graded(EX, 1, "GaussianNoise has mean 0 and standard deviation sigma",
        hint="Scale N(0, 1) draws by sigma; do not add an offset.")
def test_gaussian_statistics(m):
    noise = m.GaussianNoise(1, 0.5, seed=1)
    draws = np.array([noise.noise()[0] for _ in range(4000)])
    if abs(draws.mean()) > 0.05 or abs(draws.std() - 0.5) > 0.05:
        C.fail(f"4000 draws of GaussianNoise(1, sigma=0.5) have mean {draws.mean():.3f} and standard deviation "
               f"{draws.std():.3f}; expected about 0 and 0.5")


@graded(EX, 2, "OrnsteinUhlenbeckNoise follows x <- x + theta (mu - x) dt + sigma sqrt(dt) N(0, 1), as the reference",
        hint="dx = theta * (mu - x) * dt + sigma * np.sqrt(dt) * self.rng.standard_normal(act_dim); "
             "self.x = self.x + dx; return self.x.copy().")
def test_ou_matches_reference(m):
    mine, ref = m.OrnsteinUhlenbeckNoise(2, seed=3, **OU_ARGS), RefOU(2, seed=3, **OU_ARGS)
    for t in range(50):
        got = mine.noise()
        C.expect_array(got, f"step {t + 1} of OrnsteinUhlenbeckNoise(act_dim=2)", shape=(2,), dtype=None)
        C.expect_close(got, ref.noise(), f"step {t + 1} of OrnsteinUhlenbeckNoise(2, theta=0.15, sigma=0.2, dt=0.5, "
                       "mu=0.1, seed=3)", atol=1e-9)
    if mine.noise() is mine.x:
        C.fail("noise() returns self.x itself: return a copy, or the caller's array changes at the next step")


@graded(EX, 2, "the OU noise's random increments are Gaussian (mean 0), not uniform",
        hint="self.rng.standard_normal(self.act_dim), not self.rng.random(...) (uniform on [0, 1), mean 0.5).")
def test_ou_increments_gaussian(m):
    args = {"theta": 0.15, "sigma": 1.0, "dt": 1.0, "mu": 0.0}
    noise = m.OrnsteinUhlenbeckNoise(1, seed=0, **args)
    values = np.array([noise.noise()[0] for _ in range(4000)])
    _uniform_or_gaussian(_increments(values, **args), "OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=1, dt=1)")


@graded(EX, 2, "OU reset() puts the process back at mu",
        hint="reset: self.x = np.full(self.act_dim, self.mu); the trainer calls it at the start of every episode.")
def test_ou_reset(m):
    mine, ref = m.OrnsteinUhlenbeckNoise(2, seed=4, **OU_ARGS), RefOU(2, seed=4, **OU_ARGS)
    for _ in range(30):
        mine.noise()
        ref.noise()
    drifted = np.array(mine.x, copy=True)
    mine.reset()
    ref.reset()
    if not np.allclose(mine.x, OU_ARGS["mu"]):
        C.fail(f"after 30 steps and reset() the OU state is {C.fmt(np.asarray(mine.x))} (it was {C.fmt(drifted)}); "
               f"reset() must put it back at mu = {OU_ARGS['mu']}, or one episode's drift leaks into the next")
    C.expect_close(mine.noise(), ref.noise(), "the first value after reset()", atol=1e-9)


@graded(EX, 1, "explore(action, noise, low, high) adds the noise in the env's units and clips to the bounds",
        hint="clip(action + (high - low) / 2 * noise(), low, high), as float32.")
def test_explore(m):
    class Constant:
        def __init__(self, value):
            self.value = np.asarray(value, dtype=np.float64)

        def noise(self):
            return self.value.copy()

        __call__ = noise

        def reset(self):
            pass

    cases = [([0.0], [0.25], [-2.0], [2.0], [0.5]), ([1.9], [0.5], [-2.0], [2.0], [2.0]),
             ([-1.5], [-0.5], [-2.0], [2.0], [-2.0]), ([0.5], [0.2], [0.0], [1.0], [0.6])]
    for action, n, low, high, expected in cases:
        got = m.explore(np.array(action, dtype=np.float32), Constant(n), np.array(low, dtype=np.float32),
                        np.array(high, dtype=np.float32))
        what = f"explore(action={action}, noise={n}, low={low}, high={high})"
        C.expect_array(got, what, shape=(1,), dtype=np.float32)
        C.expect_close(got, expected, what, atol=1e-6,
                       hint="The noise is in normalised units: multiply it by (high - low) / 2, add, then clip.")
