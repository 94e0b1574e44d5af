"""Exercise 9: the fixed versions of the buggy listing's pieces.

Each fixed piece gets the checks of the exercise it repairs: the buffer those of exercise 2, the actor and the critic
those of exercise 3, the noise those of exercise 5, the TD target those of exercise 6. Those tests run unchanged on
the student's fixed classes, seen through the original names (`_Reused`: ReplayBuffer is FixedReplayBuffer, ...), and
their messages name the fixed pieces. The tests of this file's own check what the originals do not: the same
batches as the reference, weights copied in, the time step of the noise, the stored flag, the critic's update.
"""

from __future__ import annotations

import re
import types

import numpy as np
import torch

from autograder import checks as C
from autograder.graded import ex02_replay_buffer as g02
from autograder.graded import ex03_networks as g03
from autograder.graded import ex05_noise as g05
from autograder.graded import ex06_losses as g06
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded

EX = "ex09"
GAMMA = 0.9
FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated")


# ---- the tests of exercises 2 to 6, on the fixed pieces ----------------------------------------------------------

class _Reused:
    """One graded test of an earlier exercise, run on the student's fixed pieces.

    names maps the original's names to the fixed ones, {"ReplayBuffer": "FixedReplayBuffer"}: the original's run()
    gets a stand-in module whose ReplayBuffer is the submission's FixedReplayBuffer, and every message (from run in
    the student's process, from judge in the grading process) names FixedReplayBuffer instead.
    """

    def __init__(self, original: type, **names: str):
        self.original, self.names = original, names

    def _renamed(self, error: AssertionError) -> AssertionError:
        text = str(error)
        for old, new in self.names.items():
            text = re.sub(rf"\b{old}\b", new, text)
        return AssertionError(text)

    def reference(self):
        return self.original.reference()

    def run(self, m, given):
        stand_in = types.SimpleNamespace(__name__=m.__name__, __package__=m.__package__,
                                         **{old: getattr(m, new) for old, new in self.names.items()})
        try:
            return self.original.run(stand_in, given)
        except AssertionError as e:
            raise self._renamed(e) from None

    def judge(self, got, given, expected):
        try:
            self.original.judge(got, given, expected)
        except AssertionError as e:
            raise self._renamed(e) from None


_BUFFER_STORAGE = _Reused(g02.test_storage_preallocated, ReplayBuffer="FixedReplayBuffer")
_BUFFER_SHAPES = _Reused(g02.test_sample_shapes, ReplayBuffer="FixedReplayBuffer")
_ACTOR_BOUNDS = _Reused(g03.test_actor_respects_bounds, Actor="FixedActor")
_CRITIC_SHAPE = _Reused(g03.test_critic_output_shape, Critic="FixedCritic")
_OU_GAUSSIAN = _Reused(g05.test_ou_increments_gaussian, OrnsteinUhlenbeckNoise="FixedOUNoise")
_TD_NO_GRAD = _Reused(g06.test_td_target_no_gradient, td_target="fixed_td_target")


@graded(EX, 2, "FixedReplayBuffer keeps its transitions in preallocated arrays (exercise 2's check)",
        hint="A draw from a buffer should cost the same however much it holds: reaching the k-th item of a linked "
             "structure takes k steps, the k-th row of an array one.",
        code_hint="Look at what FixedReplayBuffer.__init__ creates (compare with your ex02 ReplayBuffer) and at "
                  "whether add() writes into it or builds something new.")
class test_fixed_buffer_preallocated:
    def run(m, given):
        return _BUFFER_STORAGE.run(m, given)

    def judge(got, given, expected):
        _BUFFER_STORAGE.judge(got, given, expected)


@graded(EX, 1, "FixedReplayBuffer.sample gives float32 tensors of the course's shapes (exercise 2's check)",
        hint="A batch holds obs (B, obs_dim), actions (B, act_dim), and one reward and one flag per transition: "
             "rewards and terminated are (B,).",
        code_hint="Look at the shapes of the arrays you gather from, and at how sample() turns them into tensors.")
class test_fixed_buffer_sample_shapes:
    def run(m, given):
        return _BUFFER_SHAPES.run(m, given)

    def judge(got, given, expected):
        _BUFFER_SHAPES.judge(got, given, expected)


def _transition(i: int):
    """Transition number i, easy to recognise: obs = [i, i + 0.25, i + 0.5], reward = i, terminated every 3rd."""
    obs = np.arange(3, dtype=np.float32) * 0.25 + i
    return obs, np.full(1, -0.5 * i, dtype=np.float32), float(i), obs + 100.0, i % 3 == 2


def _fill(buffer, n: int):
    for i in range(n):
        buffer.add(*_transition(i))
    return buffer


def _draws(buffer, n: int, batch_size: int) -> list[dict]:
    return [{f: C.seen(getattr(batch, f, None)) for f in FIELDS} for batch in
            (buffer.sample(batch_size) for _ in range(n))]


@graded(EX, 2, "FixedReplayBuffer draws the reference's batches for the same seed, and overwrites the oldest when full",
        hint="Sampling is uniform, with replacement, over the stored transitions only, from the buffer's own seeded "
             "generator; once the buffer is full each new transition takes the place of the oldest.",
        code_hint="Compare FixedReplayBuffer.sample with your ex02 sample (the same draw gives the same batches), and "
                  "look at how add() moves its write index at the end of the arrays.")
class test_fixed_buffer_samples_like_reference:
    def reference():
        from ddpg_ref.buffer import ReplayBuffer

        def draws(buffer, n, batch_size):
            return [{f: getattr(b, f).numpy() for f in FIELDS} for b in (buffer.sample(batch_size) for _ in range(n))]

        return {}, {"draws": draws(_fill(ReplayBuffer(50, 3, 1, seed=7), 20), 3, 8),
                    "one": draws(_fill(ReplayBuffer(50, 3, 1, seed=2), 20), 1, 1)[0],
                    "wrapped": draws(_fill(ReplayBuffer(5, 3, 1, seed=3), 8), 3, 4)}

    def run(m, given):
        out = {"draws": _draws(_fill(m.FixedReplayBuffer(50, 3, 1, seed=7), 20), 3, 8),
               "one": _draws(_fill(m.FixedReplayBuffer(50, 3, 1, seed=2), 20), 1, 1)[0]}
        small = _fill(m.FixedReplayBuffer(5, 3, 1, seed=3), 8)
        out["wrapped"], out["small_len"] = _draws(small, 3, 4), C.seen(len(small))
        small = _fill(m.FixedReplayBuffer(5, 3, 1, seed=3), 8)
        out["seen"] = sorted({int(r) for _ in range(20) for r in np.asarray(small.sample(5).rewards).reshape(-1)})
        return out

    def judge(got, given, expected):
        stored = set(range(20))
        for k, (mine, want) in enumerate(zip(got["draws"], expected["draws"])):
            rewards = {float(r) for r in C.to_numpy(mine["rewards"]).reshape(-1)}
            if not rewards <= stored:
                C.fail(f"FixedReplayBuffer.sample(8) returned rewards {C.fmt(mine['rewards'])} after transitions "
                       "0..19 were added (reward i for transition i): some rows were never written, or not where "
                       "sample() reads them")
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} of sample(8) (seed 7)", atol=1e-6)
        for name in FIELDS:
            C.expect_close(got["one"][name], expected["one"][name], f"batch.{name} of sample(1) (seed 2)", atol=1e-6)
        seen, length = set(got["seen"]), got["small_len"]
        if not length.is_number or length.value != 5:
            C.fail(f"after 8 adds into FixedReplayBuffer(5, ...), len(buffer) is {C.fmt(length)}; expected 5, the "
                   "capacity")
        if 7 not in seen or seen - {3, 4, 5, 6, 7}:
            C.fail(f"after transitions 0..7 went into FixedReplayBuffer(5, ...), sample() returns transitions "
                   f"{sorted(seen)}; the five newest, 3..7, should remain: each add beyond the capacity should "
                   "replace the oldest")
        for k, (mine, want) in enumerate(zip(got["wrapped"], expected["wrapped"])):
            for name in FIELDS:
                C.expect_close(mine[name], want[name], f"batch.{name} of draw {k + 1} after the buffer wrapped round",
                               atol=1e-6)


@graded(EX, 2, "FixedActor's actions span the bounds [low, high] and never leave them (exercise 3's check)",
        hint="tanh squashes into [-1, 1]; the env's actions lie in [low, high]. Map one interval onto the other: "
             "the midpoint onto the midpoint, the half-width onto the half-width.",
        code_hint="Look at what FixedActor.forward does after the tanh, and at the constants __init__ makes from "
                  "action_low and action_high.")
class test_fixed_actor_range:
    def reference():
        return _ACTOR_BOUNDS.reference()

    def run(m, given):
        return _ACTOR_BOUNDS.run(m, given)

    def judge(got, given, expected):
        _ACTOR_BOUNDS.judge(got, given, expected)


_ACTOR_BOUNDS_1D = ([-1.0], [3.0])


@graded(EX, 1, "FixedActor equals the reference actor with the same weights, at batch sizes 1 and 6, and its "
               "state_dict carries the bounds",
        hint="The actor's output is a fixed affine map of tanh(net(s)), whose constants come from the bounds. They "
             "are not learnt: a registered buffer is saved in the state_dict and moved by .to(device), and no "
             "optimiser sees it.",
        code_hint="Look at FixedActor.__init__: which of its tensors are nn.Parameters, which are registered buffers, "
                  "and which are plain attributes?")
class test_fixed_actor_matches_reference:
    def reference():
        from ddpg_ref.networks import Actor

        ref = C.randomize(Actor(3, 1, *_ACTOR_BOUNDS_1D, hidden=(16, 16)), seed=11)
        obs = torch.randn(6, 3, generator=torch.Generator().manual_seed(12))
        with torch.no_grad():
            expected = {"six": ref(obs).numpy(), "one": ref(obs[:1]).numpy()}
        return {"weights": C.params(ref), "obs": obs.numpy()}, expected

    def run(m, given):
        actor = m.FixedActor(3, 1, *_ACTOR_BOUNDS_1D, hidden=(16, 16))
        C.set_params(actor, given["weights"], "FixedActor(3, 1, hidden=(16, 16))")
        obs = torch.as_tensor(given["obs"])
        other = m.FixedActor(3, 1, [-2.0], [2.0], hidden=(16, 16))
        try:
            other.load_state_dict(actor.state_dict())
            loaded_error = None
        except (RuntimeError, KeyError) as e:
            loaded_error = str(e)[:300]
        with torch.no_grad():
            return {"six": C.seen(actor(obs)), "one": C.seen(actor(obs[:1])),
                    "loaded": None if loaded_error else C.seen(other(obs)), "loaded_error": loaded_error,
                    "params": len(list(actor.parameters()))}

    def judge(got, given, expected):
        what = "FixedActor with bounds [-1, 3]"
        C.expect_tensor(got["one"], f"{what} on a batch of 1", shape=(1, 1))
        C.expect_close(got["one"], expected["one"], f"{what} on a batch of 1", atol=1e-5)
        C.expect_tensor(got["six"], f"{what} on a (6, 3) batch", shape=(6, 1))
        C.expect_close(got["six"], expected["six"], f"{what} on a (6, 3) batch", atol=1e-5)
        if got["params"] != len(given["weights"]):
            C.fail(f"FixedActor(3, 1, hidden=(16, 16)) has {got['params']} parameter tensors where the reference has "
                   f"{len(given['weights'])} (the Linear layers' weights and biases): an optimiser would also train "
                   "whatever else is a parameter, the action bounds too")
        if got["loaded_error"]:
            C.fail(f"loading the state_dict of a FixedActor for bounds [-1, 3] into one for [-2, 2] failed: "
                   f"{got['loaded_error']}")
        if not C.close(got["loaded"], expected["six"]):
            C.fail(f"a FixedActor built for bounds [-2, 2] and then loaded with the state_dict of {what} acts "
                   f"differently ({C.fmt(got['loaded'])}, expected {C.fmt(expected['six'])}): the constants made from "
                   "the bounds are not in the state_dict, so a saved actor comes back with other bounds. What kind "
                   "of tensor does a module save and move with its weights without training it?")


@graded(EX, 2, "FixedCritic returns Q of shape (B,), not (B, 1) (exercise 3's check)",
        hint="Q is one number per transition, shape (B,). Where a (B, 1) tensor meets a (B,) one, broadcasting makes "
             "(B, B), without any error.",
        code_hint="Print the shape of what FixedCritic.forward returns for a batch of 5, and look at the last layer's "
                  "output shape.")
class test_fixed_critic_shape:
    def run(m, given):
        return _CRITIC_SHAPE.run(m, given)

    def judge(got, given, expected):
        _CRITIC_SHAPE.judge(got, given, expected)


@graded(EX, 1, "FixedCritic equals the reference critic with the same weights, at batch sizes 1 and 7",
        hint="Q(s, a) is the network applied to the observation and the action joined into one input vector, "
             "in the order [obs, action], as in BuggyCritic.",
        code_hint="Look at the input FixedCritic.forward builds and at the shape of what it returns for a batch of 1.")
class test_fixed_critic_matches_reference:
    def reference():
        from ddpg_ref.networks import Critic

        ref = C.randomize(Critic(3, 2, hidden=(16, 16)), seed=4)
        g = torch.Generator().manual_seed(5)
        obs, action = torch.randn(7, 3, generator=g), torch.randn(7, 2, generator=g)
        with torch.no_grad():
            swapped = ref.net(torch.cat([action, obs], dim=-1)).squeeze(-1)
            return ({"weights": C.params(ref), "obs": obs.numpy(), "action": action.numpy()},
                    {"q": ref(obs, action).numpy(), "one": ref(obs[:1], action[:1]).numpy(),
                     "swapped": swapped.numpy()})

    def run(m, given):
        critic = m.FixedCritic(3, 2, hidden=(16, 16))
        C.set_params(critic, given["weights"], "FixedCritic(3, 2, hidden=(16, 16))")
        obs, action = torch.as_tensor(given["obs"]), torch.as_tensor(given["action"])
        with torch.no_grad():
            return {"q": C.seen(critic(obs, action)), "one": C.seen(critic(obs[:1], action[:1]))}

    def judge(got, given, expected):
        if C.close(C.to_numpy(got["q"]).reshape(-1), expected["swapped"]):
            C.fail("FixedCritic's Q matches the network applied to [action, obs]: the reference (and BuggyCritic) "
                   "join them in the order [obs, action]")
        C.expect_tensor(got["q"], "FixedCritic(obs (7, 3), action (7, 2))", shape=(7,))
        C.expect_close(got["q"], expected["q"], "FixedCritic(obs (7, 3), action (7, 2))", atol=1e-5)
        C.expect_tensor(got["one"], "FixedCritic on a batch of 1", shape=(1,))
        C.expect_close(got["one"], expected["one"], "FixedCritic on a batch of 1", atol=1e-5)


@graded(EX, 2, "FixedOUNoise's random kicks are Gaussian with mean 0, not uniform (exercise 5's check)",
        hint="The OU process is driven by Brownian motion: its random kicks are normal draws with mean 0, as likely "
             "to push one way as the other.",
        code_hint="Look at which of the generator's methods FixedOUNoise.noise draws its kick with, and at what "
                  "that method's documentation says about its distribution.")
class test_fixed_ou_gaussian:
    def run(m, given):
        return _OU_GAUSSIAN.run(m, given)

    def judge(got, given, expected):
        _OU_GAUSSIAN.judge(got, given, expected)


OU_STEP = {"theta": 0.15, "sigma": 0.3, "dt": 0.25, "mu": 0.2}


def _ou_fit(path: np.ndarray, mu: float) -> tuple[float, float, float]:
    """(mean kick a, pull b, kick spread s) of an OU path started at mu, from the fit x' - x = a + b (mu - x) + kick."""
    x = np.concatenate([[mu], path])
    step, pull = x[1:] - x[:-1], mu - x[:-1]
    design = np.stack([np.ones_like(pull), pull], axis=1)
    (a, b), *_ = np.linalg.lstsq(design, step, rcond=None)
    return float(a), float(b), float(np.std(step - design @ np.array([a, b])))


@graded(EX, 2, "FixedOUNoise with a time step dt = 0.25: the reference's process, its pull and its kicks scaled for dt",
        hint="The OU process is a continuous-time process cut into steps of length dt. Over a time dt the pull back "
             "towards mu moves x by theta (mu - x) dt, and the Brownian kick has variance sigma^2 dt, so that n "
             "steps of size 1/n add up to one unit of time, whatever n is.",
        code_hint="Look at how each term of FixedOUNoise.noise depends on self.dt, and compare with exercise 5's "
                  "process. The notebook only ever uses dt = 1, where the question cannot show.")
class test_fixed_ou_time_step:
    def reference():
        from ddpg_ref.noise import OrnsteinUhlenbeckNoise

        ref = OrnsteinUhlenbeckNoise(2, seed=3, **OU_STEP)
        return {}, np.stack([ref.noise() for _ in range(30)])

    def run(m, given):
        noise = m.FixedOUNoise(1, seed=0, **OU_STEP)
        path = np.array([np.asarray(noise.noise(), dtype=np.float64).reshape(-1)[0] for _ in range(4000)])
        noise = m.FixedOUNoise(2, seed=3, **OU_STEP)
        return {"path": path, "draws": [C.seen(noise.noise()) for _ in range(30)]}

    def judge(got, given, expected):
        theta, sigma, dt, mu = (OU_STEP[k] for k in ("theta", "sigma", "dt", "mu"))
        what = f"FixedOUNoise(theta={theta:g}, sigma={sigma:g}, dt={dt:g}, mu={mu:g})"
        a, b, s = _ou_fit(np.asarray(got["path"], dtype=np.float64).reshape(-1), mu)
        kick = sigma * np.sqrt(dt)
        if abs(a) > 0.2 * kick:
            C.fail(f"{what}: over 4000 steps the random kicks have mean {a:.3g}, not 0: each step pushes the same "
                   "way on average (the check of the Gaussian kicks at dt = 1 says more)")
        if abs(b - theta * dt) > 0.4 * theta * dt:
            extra = (f" It is theta itself: the pull does not shrink with the step, so a finer step pulls "
                     f"{1 / dt:g} times harder per unit of time." if abs(b - theta) < 0.4 * theta * dt else "")
            C.fail(f"{what}: each step pulls x towards mu by {b:.3g} (mu - x); over a step of length dt the pull "
                   f"should be theta dt = {theta * dt:.3g}.{extra}")
        if abs(s / kick - 1) > 0.1:
            extra = ""
            if abs(s / kick - np.sqrt(dt)) < 0.1:
                extra = (f" That is sqrt(dt) = {np.sqrt(dt):g} times too small: the kick shrinks like dt itself. Over "
                         f"one unit of time (1/dt = {1 / dt:g} steps) such kicks add up to a variance of sigma^2 dt, "
                         "which vanishes as dt shrinks: with dt = 0.01 (OpenAI Baselines' and SB3's default) there "
                         "would be almost no exploration left. How must a kick's spread scale with dt for the "
                         "variance per unit of time to stay sigma^2?")
            C.fail(f"{what}: the random kick of each step has standard deviation {s:.3g}; a Brownian kick over a "
                   f"time dt should have sigma sqrt(dt) = {kick:.3g}.{extra}")
        for t, (draw, want) in enumerate(zip(got["draws"], expected)):
            C.expect_array(draw, f"step {t + 1} of FixedOUNoise(act_dim=2)", shape=(2,), dtype=None)
            C.expect_close(draw, want, f"step {t + 1} of FixedOUNoise(2, theta={theta:g}, sigma={sigma:g}, "
                           f"dt={dt:g}, mu={mu:g}, seed=3), compared with the reference's", atol=1e-9)


@graded(EX, 2, "fixed_done_flag: a time limit (truncated) is not a terminal state",
        hint="The stored flag answers one question: is s' worth nothing from here on? A terminal state is; a state "
             "where the clock ran out is not (Pardo et al. 2018), and the observation does not even show the clock.",
        code_hint="Look at which of the two arguments fixed_done_flag's answer depends on.")
class test_truncation_bootstraps:
    CASES = ((False, True), (True, False), (True, True), (False, False))

    def run(m, given):
        return [C.seen(m.fixed_done_flag(terminated, truncated)) for terminated, truncated in
                test_truncation_bootstraps.CASES]

    def judge(got, given, expected):
        for (terminated, truncated), flag in zip(test_truncation_bootstraps.CASES, got):
            if not flag.is_number or bool(flag.value) != terminated:
                extra = (": a time limit (truncated) is not a terminal state, so the flag must be False and the TD "
                         "target must still bootstrap from s'" if truncated and not terminated else "")
                C.fail(f"fixed_done_flag(terminated={terminated}, truncated={truncated}) returned {C.fmt(flag)}; "
                       f"expected {terminated}{extra}")


@graded(EX, 2, "fixed_td_target carries no gradient (exercise 6's check)",
        hint="y is a regression target: the critic's loss should move Q(s, a) towards y, never y towards Q(s, a), "
             "and its backward pass has no business in the target networks.",
        code_hint="Call fixed_td_target on a next_q that requires grad and look at the result's requires_grad.")
class test_fixed_td_target_no_gradient:
    def run(m, given):
        return _TD_NO_GRAD.run(m, given)

    def judge(got, given, expected):
        _TD_NO_GRAD.judge(got, given, expected)


_MASK = (0.0, 1.0, 0.0, 1.0, 1.0, 0.0)


def _td_inputs():
    g = torch.Generator().manual_seed(3)
    reward = torch.randn(6, generator=g)
    next_q = (torch.randn(6, generator=g) * 5).requires_grad_(True)
    return reward, torch.tensor(_MASK), next_q


@graded(EX, 1, "fixed_td_target equals the reference target, bootstrapping only where terminated = 0",
        hint="y = r + gamma (1 - d) Q'(s', mu'(s')): where d = 1, s' has no value and y is the reward alone.",
        code_hint="Evaluate fixed_td_target by hand on one transition with terminated = 1 and one with 0.")
class test_fixed_td_target_matches_reference:
    def reference():
        from ddpg_ref.losses import td_target

        reward, terminated, next_q = _td_inputs()
        return {}, {"y": td_target(reward, terminated, next_q, GAMMA),
                    "one": td_target(reward[:1], terminated[:1], next_q[:1], GAMMA),
                    "inverted": (reward + GAMMA * terminated * next_q).detach(),
                    "ignored": td_target(reward, torch.zeros(6), next_q, GAMMA)}

    def run(m, given):
        reward, terminated, next_q = _td_inputs()
        return {"y": C.seen(m.fixed_td_target(reward, terminated, next_q, GAMMA)),
                "one": C.seen(m.fixed_td_target(reward[:1], terminated[:1], next_q[:1], GAMMA))}

    def judge(got, given, expected):
        what = f"fixed_td_target(reward, terminated={list(map(int, _MASK))}, next_q, gamma={GAMMA})"
        C.expect_tensor(got["y"], what, shape=(6,))
        if C.close(got["y"], expected["inverted"]):
            C.fail(f"{what} bootstraps exactly where terminated = 1: the mask is the wrong way round")
        if C.close(got["y"], expected["ignored"]):
            C.fail(f"{what} bootstraps everywhere: where terminated = 1 the target must be the reward alone")
        C.expect_close(got["y"], expected["y"], what, atol=1e-5)
        C.expect_tensor(got["one"], "fixed_td_target on a batch of 1", shape=(1,))
        C.expect_close(got["one"], expected["one"], "fixed_td_target on a batch of 1", atol=1e-5)


def _update_inputs(batch_size: int, act_dim: int, seed: int) -> dict:
    """Probe weights for (critic, critic_target, actor_target) and a batch of plain arrays."""
    g = np.random.default_rng(seed)
    batch = {"obs": g.normal(size=(batch_size, 3)), "actions": g.uniform(-2, 2, size=(batch_size, act_dim)),
             "rewards": g.normal(size=batch_size), "next_obs": g.normal(size=(batch_size, 3)),
             "terminated": (np.arange(batch_size) % 4 == 1).astype(np.float64)}
    weights = {"critic": probe_weights(ProbeCritic(3, act_dim), seed + 1),
               "critic_target": probe_weights(ProbeCritic(3, act_dim), seed + 2),
               "actor_target": probe_weights(ProbeActor(3, act_dim, [-2.0] * act_dim, [2.0] * act_dim), seed + 3,
                                             std=0.3)}
    return {"weights": weights, "batch": {k: v.astype(np.float32) for k, v in batch.items()}, "act_dim": act_dim}


def _update_networks(given: dict):
    """(critic, critic_target, actor_target): the grader's probes, with the weights of `given`."""
    act_dim, w = given["act_dim"], given["weights"]
    low, high = [-2.0] * act_dim, [2.0] * act_dim
    return (loaded(ProbeCritic(3, act_dim), w["critic"]), loaded(ProbeCritic(3, act_dim), w["critic_target"]),
            loaded(ProbeActor(3, act_dim, low, high), w["actor_target"]))


def _batch(arrays: dict):
    from ddpg_ref.buffer import Batch

    return Batch(*(torch.as_tensor(np.asarray(arrays[f], dtype=np.float32)) for f in FIELDS))


def run_update(m, given: dict, lr: float) -> dict:
    """One fixed_critic_update on the probes; what changed, and where gradients were left."""
    critic, critic_target, actor_target = _update_networks(given)
    loss = m.fixed_critic_update(critic, critic_target, actor_target, torch.optim.Adam(critic.parameters(), lr=lr),
                                 _batch(given["batch"]), GAMMA)
    with_grad = [f"{label}.{name}" for label, net in (("critic_target", critic_target), ("actor_target", actor_target))
                 for name, p in net.named_parameters() if p.grad is not None]
    return {"with_grad": with_grad, "loss": C.seen(loss), "critic": C.params(critic),
            "critic_target": C.params(critic_target), "actor_target": C.params(actor_target)}


def judge_update(got: dict, given: dict, expected, batch_size: int) -> None:
    with_grad = got["with_grad"]
    if with_grad:
        C.fail(f"after fixed_critic_update the target networks have gradients ({with_grad[0]} and "
               f"{len(with_grad) - 1} more): the critic's loss.backward() ran back through them. Which part of the "
               "computation should autograd not record?")
    for label in ("critic_target", "actor_target"):
        if C.max_diff(got[label], given["weights"][label]) > 0:
            C.fail(f"fixed_critic_update changed {label}: only the critic may be stepped")
    if got["loss"].kind != "number":
        C.fail(f"fixed_critic_update returned {C.describe(got['loss'])}; expected the loss as a Python float")
    diff = C.max_diff(got["critic"], expected)
    if diff > 1e-5:
        C.fail(f"after one fixed_critic_update on a batch of {batch_size} the critic's weights differ from one Adam "
               f"step on mean((Q(s, a) - y)^2) by up to {diff:.3g}: check the loss (one squared error per transition, "
               "averaged) and that the step is taken once")


@graded(EX, 2, "fixed_critic_update takes one step of the critic alone: no gradient reaches the target networks",
        hint="The critic's loss should move only the critic. The target networks give the regression target; "
             "autograd need not record how it was computed, and no gradient should ever be left on them.",
        code_hint="After one fixed_critic_update, print p.grad for the parameters of critic_target and actor_target; "
                  "then look at where in the update their outputs enter the loss.")
class test_fixed_update_leaves_target_alone:
    def reference():
        from ddpg_ref.losses import critic_loss, td_target

        given = _update_inputs(8, 1, seed=20)
        critic, critic_target, actor_target = _update_networks(given)
        batch = _batch(given["batch"])
        optimizer = torch.optim.Adam(critic.parameters(), lr=1e-2)
        with torch.no_grad():
            next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q, GAMMA)
        loss = critic_loss(critic(batch.obs, batch.actions), y)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return given, C.params(critic)

    def run(m, given):
        return run_update(m, given, lr=1e-2)

    def judge(got, given, expected):
        judge_update(got, given, expected, batch_size=8)
