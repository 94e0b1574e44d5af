"""Exercise 5: exploration noise, compared with ddpg_ref.GaussianNoise / OrnsteinUhlenbeckNoise."""

from __future__ import annotations

import math

import numpy as np

from autograder import checks as C
from autograder.registry import graded

EX = "ex05"
OU_ARGS = {"theta": 0.15, "sigma": 0.2, "dt": 0.5, "mu": 0.1}
SMALL_DT = {"theta": 0.15, "sigma": 0.2, "dt": 0.01, "mu": 0.0}
EULER = ("One step of length dt: the pull theta (mu - x) acts for a time dt, and the kick is sigma times a Wiener "
         "increment over dt, which is Gaussian with mean 0 and variance dt.")
EULER_CODE = ("In OrnsteinUhlenbeckNoise.noise: write the kick as sigma times (the Wiener increment's standard "
              "deviation) times one N(0, 1) draw of self.rng per action dimension, and add the pull times dt.")


def _kicks(values: np.ndarray, theta: float, dt: float, mu: float) -> np.ndarray:
    """What is left of each step of an OU path x_1..x_n (started at x_0 = mu, along axis 0) once the pull
    theta (mu - x) dt is taken away: the random kicks."""
    values = np.asarray(values, dtype=np.float64)
    x = np.concatenate([np.full((1, *values.shape[1:]), mu), values])
    return x[1:] - x[:-1] - theta * (mu - x[:-1]) * dt


def _increments(values: np.ndarray, theta: float, sigma: float, dt: float, mu: float) -> np.ndarray:
    """The random kicks of an OU path x_1..x_n started at x_0 = mu, in units of their own standard deviation.

    For a correct process they are independent Gaussian draws of mean 0. Their scale (which sigma and dt set) is
    checked by other tests, so it is divided out here; sigma is accepted for the callers' convenience.
    """
    kicks = _kicks(values, theta, dt, mu)
    spread = kicks.std()
    return kicks / spread if spread > 0 else kicks


def _uniform_or_gaussian(z: np.ndarray, what: str) -> None:
    """Fail unless z (standardised increments) looks like independent N(0, 1) draws: mean 0, symmetric."""
    z = np.asarray(z, dtype=np.float64)
    if not np.isfinite(z).all():
        C.fail(f"{what}: the values are not all finite numbers")
    if z.std() == 0:
        C.fail(f"{what}: the process takes no random steps at all (every kick is 0)")
    mean, below = float(z.mean()), float(np.mean(z < 0))
    if z.min() >= 0 or (mean > 1.2 and below < 0.05):
        C.fail(f"{what}: the random kicks are never (or almost never) negative and have a mean of {mean:.2f} of "
               "their standard deviation: they look uniform on [0, 1), not Gaussian with mean 0, so the noise drifts "
               "to one side")
    if abs(mean) > 0.1:
        C.fail(f"{what}: the random kicks should have mean 0; theirs is {mean:.3f} of their standard deviation, so "
               "the noise drifts to one side")
    skew, kurtosis = float(np.mean(z**3)), float(np.mean(z**4))
    if abs(skew) > 0.3 or not 2.4 < kurtosis < 3.8:
        C.fail(f"{what}: the random kicks have mean 0 but are not Gaussian (their standardised third and fourth "
               f"moments are {skew:.2f} and {kurtosis:.2f}; a Gaussian's are 0 and 3)")


def _judge_ou_path(draws: list, expected: list, act_dim: int, args: dict, what: str) -> None:
    """The student's OU path (Seen draws) against the reference's; names a kick that scales wrongly with dt."""
    mine = []
    for t, draw in enumerate(draws):
        C.expect_array(draw, f"{what}, step {t + 1}", shape=(act_dim,), dtype=None)
        if not str(draw.dtype).startswith("float"):
            C.fail(f"{what}, step {t + 1}: expected a float array, got dtype {draw.dtype}")
        mine.append(C.to_numpy(draw))
    if C.close(np.stack(mine), np.stack([np.asarray(e) for e in expected]), atol=1e-9):
        return
    dt, sigma = args["dt"], args["sigma"]
    size = float(_kicks(np.stack(mine), args["theta"], dt, args["mu"]).std()) / sigma  # the kicks' std, in sigmas
    if dt != 1 and abs(size / dt - 1) < 0.15:
        C.fail(f"{what}: the random kicks have a standard deviation of about sigma * dt. A Wiener process's VARIANCE "
               "grows in proportion to time: over n steps of length dt the kicks' variances must add up to n dt")
    if dt != 1 and abs(size - 1) < 0.15:
        C.fail(f"{what}: the random kicks have a standard deviation of about sigma, whatever dt: then a smaller step "
               "would make the noise spread more, although the equation is the same. How does a Wiener increment "
               "over dt scale?")
    for t, (draw, want) in enumerate(zip(draws, expected)):
        C.expect_close(draw, want, f"{what}, step {t + 1}", atol=1e-9)


@graded(EX, 2, "GaussianNoise gives N(0, sigma^2) draws of shape (act_dim,), the reference's for the same seed",
        hint="Gaussian noise is a fresh, independent N(0, sigma^2) draw per action dimension at every step, from the "
             "object's own seeded generator (so a seed gives the same noise again).",
        code_hint="In GaussianNoise.noise: draw act_dim standard normal numbers from self.rng (not np.random's "
                  "global generator) and scale them; nothing else.")
class test_gaussian_matches_reference:
    CASES = ((2, 0.3, 5, 20), (1, 0.7, 2, 5))  # act_dim, sigma, seed, draws

    def reference():
        from ddpg_ref.noise import GaussianNoise

        out = []
        for act_dim, sigma, seed, n in test_gaussian_matches_reference.CASES:
            ref = GaussianNoise(act_dim, sigma, seed=seed)
            out.append([ref.noise() for _ in range(n)])
        return {}, out

    def run(m, given):
        out = []
        for act_dim, sigma, seed, n in test_gaussian_matches_reference.CASES:
            mine = m.GaussianNoise(act_dim, sigma, seed=seed)
            out.append([C.seen(mine() if t % 2 else mine.noise()) for t in range(n)])
        return out

    def judge(got, given, expected):
        for (act_dim, sigma, seed, _), draws, wants in zip(test_gaussian_matches_reference.CASES, got, expected):
            what = f"GaussianNoise({act_dim}, sigma={sigma}, seed={seed})"
            for t, (draw, want) in enumerate(zip(draws, wants)):
                C.expect_array(draw, f"draw {t + 1} of {what}", shape=(act_dim,), dtype=None)
                if C.close(draw, np.asarray(want) / sigma, atol=1e-9):
                    C.fail(f"draw {t + 1} of {what} is {C.fmt(draw)}: these are N(0, 1) draws, not scaled by sigma")
                if C.close(draw, np.asarray(want) * sigma, atol=1e-9):
                    C.fail(f"draw {t + 1} of {what} is {C.fmt(draw)}: scaled by sigma^2, so its standard deviation "
                           "is sigma^2, not sigma")
                C.expect_close(draw, want, f"draw {t + 1} of {what}", atol=1e-9)


@graded(EX, 1, "GaussianNoise has mean 0 and standard deviation sigma",
        hint="sigma is the standard deviation of the noise, and the noise has no offset.",
        code_hint="In GaussianNoise.noise: what do you multiply the N(0, 1) draws by, and do you add anything?")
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


@graded(EX, 2, "OrnsteinUhlenbeckNoise(dt = 0.5) takes the reference's Euler-Maruyama steps",
        hint=EULER, code_hint=EULER_CODE)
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
        _judge_ou_path(got["draws"], expected, 2, OU_ARGS,
                       "OrnsteinUhlenbeckNoise(2, theta=0.15, sigma=0.2, dt=0.5, mu=0.1, seed=3)")
        if got["returns_state"]:
            C.fail("noise() returns self.x itself: the caller's array would change at the next step. Return a copy")


@graded(EX, 2, "OrnsteinUhlenbeckNoise with dt = 0.01 (SB3's default) and act_dim 1 and 3 matches the reference",
        hint=EULER, code_hint=EULER_CODE)
class test_ou_small_dt:
    CASES = ((1, 11), (3, 12))  # act_dim, seed

    def reference():
        from ddpg_ref.noise import OrnsteinUhlenbeckNoise

        out = []
        for act_dim, seed in test_ou_small_dt.CASES:
            ref = OrnsteinUhlenbeckNoise(act_dim, seed=seed, **SMALL_DT)
            out.append([ref.noise() for _ in range(30)])
        return {}, out

    def run(m, given):
        out = []
        for act_dim, seed in test_ou_small_dt.CASES:
            mine = m.OrnsteinUhlenbeckNoise(act_dim, seed=seed, **SMALL_DT)
            out.append([C.seen(mine()) for _ in range(30)])
        return out

    def judge(got, given, expected):
        for (act_dim, seed), draws, want in zip(test_ou_small_dt.CASES, got, expected):
            _judge_ou_path(draws, want, act_dim, SMALL_DT,
                           f"OrnsteinUhlenbeckNoise({act_dim}, theta=0.15, sigma=0.2, dt=0.01, seed={seed})")


@graded(EX, 2, "the OU noise's random kicks are Gaussian with mean 0",
        hint="The kicks come from a Wiener process: Gaussian, mean 0, symmetric, independent from step to step.",
        code_hint="In OrnsteinUhlenbeckNoise.noise: which method of self.rng gives draws from a Gaussian with mean "
                  "0, and is it the one you call?")
class test_ou_increments_gaussian:
    ARGS = {"theta": 0.15, "sigma": 1.0, "dt": 1.0, "mu": 0.0}

    def run(m, given):
        noise = m.OrnsteinUhlenbeckNoise(1, seed=0, **test_ou_increments_gaussian.ARGS)
        return np.array([np.asarray(noise.noise(), dtype=np.float64).reshape(-1)[0] for _ in range(4000)])

    def judge(got, given, expected):
        values = np.asarray(got, dtype=np.float64).reshape(-1)
        _uniform_or_gaussian(_increments(values, **test_ou_increments_gaussian.ARGS),
                             "OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=1, dt=1)")


@graded(EX, 2, "the settled OU noise has the discrete process's variance and one-step correlation (dt = 0.2, 0.01)",
        hint="The pull and the kicks balance: the pull shrinks the spread at each step by a factor, the kicks add a "
             "variance that grows with dt. Both set where the spread settles.",
        code_hint="In OrnsteinUhlenbeckNoise.noise: with a smaller dt both the pull and the kick of one step must "
                  "shrink. Do yours, and the kick in the right proportion?")
class test_ou_stationary_spread:
    CASES = ({"theta": 0.5, "sigma": 0.3, "dt": 0.2, "mu": 0.0, "steps": 60},
             {"theta": 1.0, "sigma": 0.3, "dt": 0.01, "mu": 0.5, "steps": 700})
    COPIES = 4000  # independent coordinates, so the spread is measured at one time

    def reference():
        out = []
        for case in test_ou_stationary_spread.CASES:
            a = 1 - case["theta"] * case["dt"]
            out.append({"variance": case["sigma"] ** 2 * case["dt"] / (1 - a**2), "correlation": a})
        return {}, out

    def run(m, given):
        out = []
        for i, case in enumerate(test_ou_stationary_spread.CASES):
            args = {k: v for k, v in case.items() if k != "steps"}
            noise = m.OrnsteinUhlenbeckNoise(test_ou_stationary_spread.COPIES, seed=20 + i, **args)
            for _ in range(case["steps"] - 1):
                noise.noise()
            before = np.array(noise.noise(), dtype=np.float64)
            after = np.array(noise.noise(), dtype=np.float64)
            out.append({"before": before, "after": after})
        return out

    def judge(got, given, expected):
        for case, mine, want in zip(test_ou_stationary_spread.CASES, got, expected):
            what = (f"OrnsteinUhlenbeckNoise(theta={case['theta']}, sigma={case['sigma']}, dt={case['dt']}, "
                    f"mu={case['mu']}) after {case['steps']} steps")
            before, after = np.asarray(mine["before"]), np.asarray(mine["after"])
            if before.shape != (test_ou_stationary_spread.COPIES,) or not np.isfinite(after).all():
                C.fail(f"{what}: expected finite values of shape ({test_ou_stationary_spread.COPIES},), got "
                       f"{before.shape}")
            centre = float(after.mean())
            if abs(centre - case["mu"]) > 4 * math.sqrt(want["variance"] / before.size) + 1e-9:
                C.fail(f"{what}: the {before.size} coordinates are centred on {centre:.4f}; the process is pulled "
                       f"back to mu = {case['mu']}")
            variance = float(after.var())
            if not 0.88 < variance / want["variance"] < 1.12:
                C.fail(f"{what}: its settled variance, measured over {before.size} independent coordinates, is "
                       f"{variance:.4g}; the discrete OU process's is {want['variance']:.4g}. How does the size of one "
                       "kick depend on dt, and the pull?")
            correlation = float(np.corrcoef(before, after)[0, 1])
            if abs(correlation - want["correlation"]) > 0.03:
                C.fail(f"{what}: consecutive values have correlation {correlation:.3f}; expected "
                       f"{want['correlation']:.3f}, which the pull alone sets")


@graded(EX, 2, "OU reset() puts the process back at mu",
        hint="The OU state is memory: at the start of an episode it must start again from mu, as at construction.",
        code_hint="In OrnsteinUhlenbeckNoise.reset: set the state to what __init__ gives it (shape (act_dim,), "
                  "float).")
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
        if x.dtype is not None and not str(x.dtype).startswith("float"):
            C.fail(f"after reset() the OU state has dtype {x.dtype}; expected a float array like the one __init__ "
                   "makes")
        C.expect_close(got["next"], expected, "the first value after reset()", atol=1e-9)


class _Constant:
    """A noise that always gives the same value; counts its calls."""

    def __init__(self, value):
        self.value = np.asarray(value, dtype=np.float64)
        self.calls = 0

    def noise(self):
        self.calls += 1
        return self.value.copy()

    __call__ = noise

    def reset(self):
        pass


@graded(EX, 2, "explore(action, noise, low, high) adds the noise in the env's units and clips to the bounds",
        hint="The noise is in normalised units, a fraction of the half range of each action dimension; the env "
             "must only ever receive actions within its bounds.",
        code_hint="In explore: per dimension, how many env units is one normalised unit? Then: add, and bound the "
                  "sum; draw the noise once.")
class test_explore:
    # action, noise, low, high, expected
    CASES = [([0.0], [0.25], [-2.0], [2.0], [0.5]), ([1.9], [0.5], [-2.0], [2.0], [2.0]),
             ([-1.5], [-0.5], [-2.0], [2.0], [-2.0]), ([0.5], [0.2], [0.0], [1.0], [0.6]),
             ([0.0, 2.0], [0.5, -0.4], [-1.0, 0.0], [3.0, 2.5], [1.0, 1.5]),
             ([2.5, 0.1], [0.6, -0.1], [-1.0, 0.0], [3.0, 2.5], [3.0, 0.0])]

    def run(m, given):
        out = []
        for i, (action, n, low, high, _) in enumerate(test_explore.CASES):
            dtype = np.float32 if i % 2 == 0 else np.float64
            a = np.array(action, dtype=dtype)
            noise = _Constant(n)
            result = m.explore(a, noise, np.array(low, dtype=dtype), np.array(high, dtype=dtype))
            out.append({"result": C.seen(result), "calls": noise.calls,
                        "action_kept": bool(np.array_equal(a, np.array(action, dtype=dtype)))})
        return out

    def judge(got, given, expected):
        for (action, n, low, high, want), mine in zip(test_explore.CASES, got):
            what = f"explore(action={action}, noise={n}, low={low}, high={high})"
            if mine["calls"] != 1:
                C.fail(f"{what} called the noise {mine['calls']} times; once per action, or an OU noise would take "
                       "several steps per env step")
            if not mine["action_kept"]:
                C.fail(f"{what} changed the action array it was given; return a new array")
            result = mine["result"]
            C.expect_array(result, what, shape=(len(action),), dtype=np.float32)
            a, z, lo, hi = (np.asarray(v, dtype=np.float64) for v in (action, n, low, high))
            c = (hi - lo) / 2
            if not C.close(result, want, atol=1e-6):
                values = C.to_numpy(result)
                if (values < lo - 1e-6).any() or (values > hi + 1e-6).any():
                    C.fail(f"{what} returned {C.fmt(result)}, outside the bounds: the env would get an illegal action")
                if C.close(result, np.clip(a + z, lo, hi), atol=1e-6) and not np.allclose(c, 1):
                    C.fail(f"{what} returned {C.fmt(result)}: the noise was added in normalised units, without "
                           "turning it into the env's units")
                if C.close(result, np.clip(a + 2 * c * z, lo, hi), atol=1e-6):
                    C.fail(f"{what} returned {C.fmt(result)}: the noise was scaled by the full range; a normalised "
                           "unit is HALF the range")
                C.expect_close(result, want, what, atol=1e-6)


# ---- the questions ---------------------------------------------------------------------------------------------------

@graded(EX, 1, "question_ou_variance(theta, sigma): the continuous OU process's stationary variance",
        hint="Once settled the variance no longer changes: per unit of time the pull removes as much variance as "
             "the kicks add.",
        code_hint="In question_ou_variance: write d Var(x) / dt from dx = theta (mu - x) dt + sigma dW (the pull "
                  "scales x - mu, the kick adds variance sigma^2 per unit of time), set it to 0 and solve.")
class test_question_ou_variance:
    CASES = ((0.15, 0.2), (0.5, 1.0), (2.0, 0.3))

    def reference():
        return {}, [sigma**2 / (2 * theta) for theta, sigma in test_question_ou_variance.CASES]

    def run(m, given):
        return C.answers(m, "question_ou_variance", test_question_ou_variance.CASES)

    def judge(got, given, expected):
        for (theta, sigma), mine, want in zip(test_question_ou_variance.CASES, got, expected):
            value = C.number(mine, f"question_ou_variance({theta}, {sigma})")
            if math.isclose(value, want, rel_tol=1e-6):
                continue
            if math.isclose(value, math.sqrt(want), rel_tol=1e-6):
                C.fail(f"question_ou_variance({theta}, {sigma}) returned {value:.6g}: that is a standard deviation; "
                       "the question asks for the variance")
            if math.isclose(value, sigma**2 / (1 - (1 - theta) ** 2), rel_tol=1e-6):
                C.fail(f"question_ou_variance({theta}, {sigma}) returned {value:.6g}: that is the discrete process's "
                       "with dt = 1; the question asks about the continuous-time process (dt -> 0)")
            C.fail(f"question_ou_variance({theta}, {sigma}) returned {value:.6g}; that is not the stationary "
                   "variance of dx = theta (mu - x) dt + sigma dW")


@graded(EX, 1, "question_ou_correlation(theta, dt, k): the discrete OU noise's correlation k steps apart",
        hint="Over one step the pull keeps a fixed fraction of x - mu; the kicks that follow are independent of x_t.",
        code_hint="In question_ou_correlation: write x_(t+1) - mu in terms of x_t - mu for one step, then unroll k "
                  "steps; Cov(x_t, x_(t+k)) / Var(x_t) is what is left.")
class test_question_ou_correlation:
    CASES = ((0.15, 1.0, 1), (0.15, 1.0, 7), (0.15, 0.01, 100), (0.5, 0.2, 0), (0.3, 2.0, 3))

    def reference():
        return {}, [(1 - theta * dt) ** k for theta, dt, k in test_question_ou_correlation.CASES]

    def run(m, given):
        return C.answers(m, "question_ou_correlation", test_question_ou_correlation.CASES)

    def judge(got, given, expected):
        for (theta, dt, k), mine, want in zip(test_question_ou_correlation.CASES, got, expected):
            what = f"question_ou_correlation(theta={theta}, dt={dt}, k={k})"
            value = C.number(mine, what)
            if math.isclose(value, want, rel_tol=1e-6, abs_tol=1e-12):
                continue
            if k and math.isclose(value, math.exp(-theta * dt * k), rel_tol=1e-6):
                C.fail(f"{what} returned {value:.6g}: that is the continuous-time process's correlation; the question "
                       "asks about the discrete steps noise() takes")
            C.fail(f"{what} returned {value:.6g}; that is not the correlation of x_t and x_(t+k) of the settled "
                   "discrete process")
