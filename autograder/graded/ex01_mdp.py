"""Exercise 1: the Pymunk pendulum as an MDP, compared with ddpg_ref's PymunkPendulumEnv ("physical" integrator)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pymunk

from autograder import checks as C
from autograder.registry import graded

EX = "ex01"
ROLLOUT_ENV_ID = "Pendulum-v1"  # test_rollout's env (see there)


def _ref_env(**kwargs):
    from ddpg_ref.envs.pendulum import PymunkPendulumEnv

    return PymunkPendulumEnv(**kwargs)


def _ref_reward(theta: float, theta_dot: float, u: float) -> float:
    env = _ref_env()
    env.set_state(theta, theta_dot)
    return float(env.step(np.array([u], dtype=np.float64))[1])


def _steps(out, what: str) -> tuple:
    if not (isinstance(out, tuple) and len(out) == 5):
        C.fail(f"{what}: step must return (obs, reward, terminated, truncated, info), got {C.fmt(C.seen(out))}")
    return out


@graded(EX, 2, "observation(body) is [cos theta, sin theta, theta_dot], float32 of shape (3,)",
        hint="The observation encodes the angle by its cosine and sine (no jump at +-pi), then the angular speed.",
        code_hint="The body knows its angle and its angular velocity; the array must be float32, in the order of "
                  "the test's name.")
class test_observation:
    CASES = [(0.3, -1.2), (4.0, 7.5), (-2.5, 0.0)]

    def run(m, given):
        out = []
        for theta, theta_dot in test_observation.CASES:
            body = pymunk.Body(mass=1.0, moment=1.0 / 12.0)
            body.angle, body.angular_velocity = theta, theta_dot
            out.append(C.seen(m.observation(body)))
        return out

    def judge(got, given, expected):
        for (theta, theta_dot), obs in zip(test_observation.CASES, got):
            what = f"observation(body) with theta={theta}, theta_dot={theta_dot}"
            C.expect_array(obs, what, shape=(3,), dtype=np.float32)
            want = np.float32([np.cos(theta), np.sin(theta), theta_dot])
            C.expect_close(obs, want, what, atol=1e-6, hint="The order is [cos theta, sin theta, theta_dot].")


@graded(EX, 2, "reward(theta, theta_dot, u) matches Pendulum-v1's, with theta wrapped to [-pi, pi)",
        hint="The cost is 0 only upright and still: it penalises the angle from upright (wrapped, so that 2 pi + "
             "0.2 costs like 0.2), the speed and the torque, with weights 1, 0.1 and 0.001.",
        code_hint="Wrap theta into [-pi, pi) with a modulo of 2 pi after shifting by pi, then shift back.")
class test_reward:
    CASES = [(0.0, 0.0, 0.0), (0.5, -2.0, 1.5), (math.pi - 0.01, 8.0, -2.0), (4.0, 1.0, 0.25), (-7.0, -3.0, 2.0),
             (2 * math.pi + 0.2, 0.5, -1.0)]

    def reference():
        return {}, [_ref_reward(*case) for case in test_reward.CASES]

    def run(m, given):
        return [C.seen(m.reward(*case)) for case in test_reward.CASES]

    def judge(got, given, expected):
        for (theta, theta_dot, u), r, want in zip(test_reward.CASES, got, expected):
            what = f"reward(theta={theta:.4g}, theta_dot={theta_dot}, u={u})"
            if r.kind != "number":
                C.fail(f"{what} returned {C.describe(r)}; expected a number (a Python float)")
            value = float(r.value)
            if abs(value - want) <= 1e-5:
                continue
            unwrapped = -(theta**2 + 0.1 * theta_dot**2 + 0.001 * u**2)
            if abs(value + want) <= 1e-5 and want != 0:
                C.fail(f"{what}: expected {want:.6g}, got {value:.6g}: the sign is wrong (the reward is MINUS the "
                       "cost)")
            if abs(value - unwrapped) <= 1e-5:
                C.fail(f"{what}: expected {want:.6g}, got {value:.6g}: theta was not wrapped to [-pi, pi) first, so "
                       "a rod that went round once costs more than one hanging at the same angle")
            C.fail(f"{what}: expected {want:.6g}, got {value:.6g}")


@graded(EX, 2, "reset(seed) gives Pendulum-v1's start state for that seed, and reset() keeps drawing",
        hint="A seed makes a new Generator; no seed keeps drawing from the one made last. Pendulum-v1 draws theta "
             "in [-pi, pi] and theta_dot in [-1, 1].",
        code_hint="Pendulum-v1 draws both numbers in ONE uniform call with low and high arrays (that call order is "
                  "what makes your start states equal to its for the same seed).")
class test_reset_seeded:
    SEEDS = (0, 1, 42)

    def reference():
        ref = _ref_env()
        seeded = []
        for seed in test_reset_seeded.SEEDS:
            obs, _ = ref.reset(seed=seed)
            seeded.append({"obs": obs, "state": np.asarray(ref.state, dtype=np.float64)})
        return {}, {"seeded": seeded, "unseeded": [ref.reset()[0] for _ in range(2)]}

    def run(m, given):
        mine, seeded = m.PendulumMDP(), []
        for seed in test_reset_seeded.SEEDS:
            out = mine.reset(seed=seed)
            seeded.append({"out": C.seen(out), "state": C.seen(mine.state), "t": C.seen(mine.t)})
        unseeded = []
        for _ in range(2):
            out = mine.reset()
            unseeded.append(C.seen(out[0] if isinstance(out, tuple) and out else out))
        return {"seeded": seeded, "unseeded": unseeded}

    def judge(got, given, expected):
        for seed, mine, want in zip(test_reset_seeded.SEEDS, got["seeded"], expected["seeded"]):
            out = mine["out"]
            if not (out.kind == "sequence" and out.type == "tuple" and out.length == 2 and out.items[1].kind ==
                    "mapping"):
                C.fail(f"reset(seed={seed}) must return (observation, info dict) as gymnasium does, got {C.fmt(out)}")
            C.expect_close(out.items[0], want["obs"], f"observation after reset(seed={seed})", atol=1e-6)
            C.expect_close(mine["state"], want["state"], f"(theta, theta_dot) after reset(seed={seed})", atol=1e-9)
            if mine["t"].value != 0:
                C.fail(f"after reset the step counter self.t should be 0, got {C.fmt(mine['t'])}")
        for i, (obs, want) in enumerate(zip(got["unseeded"], expected["unseeded"])):
            C.expect_close(obs, want, f"observation after reset(seed=42) then {i + 1} reset() without a seed",
                           atol=1e-6, hint="Without a seed, keep drawing from the Generator made at the last seeded "
                                           "reset: do not make a new one.")


@graded(EX, 3, "step(action) follows the reference simulation (10 and 3 sub-steps), observation and reward",
        hint="A step costs what the state was when the torque was chosen (before moving); the physics runs dt "
             "seconds in substeps equal slices, with the torque applied during each one.",
        code_hint="Pymunk forgets body.torque after every space.step: set it before each sub-step; then clip the "
                  "speed (self.place) and count the step.")
class test_step_matches_reference:
    SUBSTEPS = (10, 3)

    def reference():
        actions = np.random.default_rng(1).uniform(-2.0, 2.0, size=(60, 1)).astype(np.float32)
        expected = []
        for substeps in test_step_matches_reference.SUBSTEPS:
            ref = _ref_env(substeps=substeps)
            ref.set_state(2.5, -0.7)
            steps = [ref.step(a) for a in actions]
            expected.append({"obs": np.stack([s[0] for s in steps]), "rewards": np.array([s[1] for s in steps])})
        return {"actions": actions}, expected

    def run(m, given):
        out = []
        for substeps in test_step_matches_reference.SUBSTEPS:
            mine = m.PendulumMDP(substeps=substeps)
            mine.build(2.5, -0.7)
            obs, rewards = [], []
            for action in given["actions"]:
                step = _steps(mine.step(action.copy()), f"step with substeps={substeps}")
                obs.append(C.seen(step[0]))
                rewards.append(C.seen(step[1]))
            out.append({"obs": obs, "rewards": rewards})
        return out

    def judge(got, given, expected):
        for substeps, mine, want in zip(test_step_matches_reference.SUBSTEPS, got, expected):
            for t, (obs, r) in enumerate(zip(mine["obs"], mine["rewards"])):
                where = f"step {t + 1} from theta=2.5, theta_dot=-0.7 with substeps={substeps}"
                C.expect_array(obs, f"the observation after {where}", shape=(3,), dtype=np.float32)
                C.expect_close(C.number(r, f"the reward of {where}"), want["rewards"][t], f"the reward of {where}",
                               atol=1e-5, hint="The reward uses the state BEFORE the step and the clipped torque.")
                C.expect_close(obs, want["obs"][t], f"the observation after {where}", atol=1e-5,
                               hint="Set body.torque = u before EVERY sub-step (Pymunk clears it after each "
                                    "space.step), and each sub-step lasts dt / substeps.")


@graded(EX, 1, "step clips the torque to [-2, 2] and the speed to [-8, 8]",
        hint="The motor cannot give more than max_torque, and the pendulum is not allowed past max_speed: both "
             "limits hold for every step, and the reward uses the torque actually applied.",
        code_hint="Clip the torque before the reward and the physics use it; clip the speed after the sub-steps, "
                  "through self.place.")
class test_step_clips:
    CASES = [(5.0, 0.3, 0.0), (-7.0, 1.0, 2.0), (2.0, math.pi, 7.9), (-2.0, -math.pi, -7.95)]

    def reference():
        expected = []
        for action, theta, theta_dot in test_step_clips.CASES:
            ref = _ref_env()
            ref.set_state(theta, theta_dot)
            obs, r, *_ = ref.step(np.array([action], dtype=np.float32))
            expected.append({"obs": obs, "reward": float(r)})
        return {}, expected

    def run(m, given):
        out = []
        for action, theta, theta_dot in test_step_clips.CASES:
            mine = m.PendulumMDP()
            mine.build(theta, theta_dot)
            step = _steps(mine.step(np.array([action], dtype=np.float32)), f"step([{action}])")
            out.append({"obs": C.seen(step[0]), "reward": C.seen(step[1])})
        return out

    def judge(got, given, expected):
        for (action, theta, theta_dot), mine, want in zip(test_step_clips.CASES, got, expected):
            what = f"step([{action}]) from theta={theta:.4g}, theta_dot={theta_dot}"
            obs = C.to_numpy(mine["obs"]).reshape(-1)
            if obs.size == 3 and abs(obs[2]) > 8.0 + 1e-6:
                C.fail(f"{what}: theta_dot became {obs[2]:.5g}, beyond max_speed = 8: clip it after the sub-steps")
            C.expect_close(C.number(mine["reward"], f"the reward of {what}"), want["reward"], f"the reward of {what}",
                           atol=1e-5, hint="The reward's torque term uses the CLIPPED torque.")
            C.expect_close(mine["obs"], want["obs"], f"the observation after {what}", atol=1e-5)


@graded(EX, 1, "episodes are truncated at the time limit (never terminated)",
        hint="terminated says that s' is a terminal state, one with no future: a pendulum has none. truncated "
             "says that the time limit cut the episode: it comes once max_episode_steps steps are counted since "
             "the last reset.",
        code_hint="Count the step in step() before deciding truncated; reset() starts the count again.")
class test_time_limit:
    LIMITS = (200, 5)

    def run(m, given):
        out = []
        for limit in test_time_limit.LIMITS:
            mine = m.PendulumMDP(max_episode_steps=limit)
            for episode in range(2):
                mine.reset(seed=episode)
                flags = [_steps(mine.step(np.array([0.0], dtype=np.float32)), "step")[2:4] for _ in range(limit)]
                out.append({"limit": limit, "episode": episode, "terminated": [bool(f[0]) for f in flags],
                            "truncated": [bool(f[1]) for f in flags]})
        return out

    def judge(got, given, expected):
        if len(got) != 4:
            C.fail("the test's results are incomplete")
        for run in got:
            limit, episode = run["limit"], run["episode"]
            for t, (terminated, truncated) in enumerate(zip(run["terminated"], run["truncated"]), start=1):
                if terminated:
                    C.fail(f"step {t} returned terminated=True: the pendulum never reaches a terminal state, only the "
                           "time limit (truncated)")
                if truncated != (t == limit):
                    C.fail(f"with max_episode_steps={limit}, step {t} of episode {episode + 1} returned "
                           f"truncated={truncated}; expected {t == limit}")


@graded(EX, 2, "discounted_return(rewards, gamma) = sum_t gamma^t r_t",
        hint="The first reward is not discounted: G = r_0 + gamma r_1 + gamma^2 r_2 + ...",
        code_hint="Either sum gamma**t * r_t over t, or go backwards through the rewards with G <- r + gamma G.")
class test_discounted_return:
    REWARDS = [1.0, -2.0, 0.5, 3.0, -1.0]
    GAMMAS = (0.9, 1.0, 0.0)

    def run(m, given):
        rewards = test_discounted_return.REWARDS
        out = [[C.seen(m.discounted_return(list(rewards), gamma)), C.seen(m.discounted_return(np.array(rewards),
                                                                                                gamma))]
               for gamma in test_discounted_return.GAMMAS]
        return {"cases": out, "empty": C.seen(m.discounted_return([], 0.9))}

    def judge(got, given, expected):
        rewards = test_discounted_return.REWARDS
        for gamma, pair in zip(test_discounted_return.GAMMAS, got["cases"]):
            want = sum(gamma**t * r for t, r in enumerate(rewards))
            for g in pair:
                if g.kind != "number" and not (g.kind in ("tensor", "array") and g.shape == ()):
                    C.fail(f"discounted_return returned {C.fmt(g)}; expected a number")
                value = C.number(g, "discounted_return")
                if abs(value - want) <= 1e-9:
                    continue
                what = f"discounted_return({rewards}, gamma={gamma})"
                shifted = sum(gamma ** (t + 1) * r for t, r in enumerate(rewards))
                backwards = sum(gamma**t * r for t, r in enumerate(reversed(rewards)))
                if abs(value - shifted) <= 1e-9:
                    C.fail(f"{what}: expected {want:.6g}, got {value:.6g} = sum gamma^(t+1) r_t: the discount is off "
                           "by one step; the first reward gets gamma^0 = 1")
                if abs(value - sum(rewards)) <= 1e-9:
                    C.fail(f"{what}: expected {want:.6g}, got {value:.6g}, the undiscounted sum: gamma is ignored")
                if abs(value - backwards) <= 1e-9:
                    C.fail(f"{what}: expected {want:.6g}, got {value:.6g}: the discount runs backwards (gamma^t "
                           "belongs to r_t, counting from the first reward)")
                C.fail(f"{what}: expected {want:.6g}, got {value:.6g}")
        empty = got["empty"]
        if not empty.is_number or empty.value != 0:
            C.fail(f"discounted_return([], 0.9) should be 0.0, got {C.fmt(empty)}")


def _policy(obs):
    return np.clip(np.array([-2.0 * obs[1] - 0.5 * obs[2]], dtype=np.float32), -2.0, 2.0)


@graded(EX, 1, "rollout(env, policy, seed) runs one episode and returns its rewards",
        hint="An episode: reset the env once with the seed, then act on the latest observation until the env says "
             "the episode has ended (either flag) or max_steps rewards are collected.",
        code_hint="env.reset(seed=...) returns (obs, info); env.step returns five values, and the next action is "
                  "policy applied to the observation step just returned.")
class test_rollout:
    # On gymnasium's Pendulum-v1, not ddpg_ref/PymunkPendulum-v0: rollout works with any env, and in the student
    # edition that env runs the student's own PendulumMDP (autograder/student_pendulum.py): this test would then
    # depend on their step.
    def reference():
        env = gym.make(ROLLOUT_ENV_ID)
        rewards = []
        obs, _ = env.reset(seed=3)
        done = False
        while not done:
            obs, r, terminated, truncated, _ = env.step(_policy(obs))
            rewards.append(float(r))
            done = terminated or truncated
        return {}, np.asarray(rewards)

    def run(m, given):
        full = m.rollout(gym.make(ROLLOUT_ENV_ID), _policy, seed=3)
        short = m.rollout(gym.make(ROLLOUT_ENV_ID), _policy, seed=3, max_steps=10)
        return {"full": C.seen(full), "short": C.seen(short)}

    def judge(got, given, expected):
        full, short = got["full"], got["short"]
        if full.length is None and full.kind not in ("array", "tensor"):
            C.fail(f"rollout returned {C.fmt(full)}; expected a list of rewards")
        n = full.length if full.length is not None else (full.shape or (0,))[0]
        if n != len(expected):
            C.fail(f"rollout on the time-limited pendulum returned {n} rewards; expected {len(expected)} (one per "
                   "step until the episode is truncated)")
        C.expect_close(full, expected, "the rewards of rollout(env, policy, seed=3)", atol=1e-6,
                       hint="Reset with the given seed, and act on the LATEST observation each step.")
        m = short.length if short.length is not None else (short.shape or (0,))[0]
        if m != 10:
            C.fail(f"rollout(..., max_steps=10) returned {m} rewards; expected 10")
