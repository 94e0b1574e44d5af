"""Exercise 1: the Pymunk pendulum as an MDP, compared with ddpg_ref's PymunkPendulumEnv ("physical" integrator)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pymunk

import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0)
from autograder import checks as C
from autograder.registry import graded
from ddpg_ref.envs.pendulum import PymunkPendulumEnv

EX = "ex01"


def _ref_reward(theta: float, theta_dot: float, u: float) -> float:
    env = PymunkPendulumEnv()
    env.set_state(theta, theta_dot)
    return float(env.step(np.array([u], dtype=np.float64))[1])


@graded(EX, 2, "observation(body) is [cos theta, sin theta, theta_dot], float32 of shape (3,)",
        hint="theta is body.angle and theta_dot is body.angular_velocity; build np.array([...], dtype=np.float32).")
def test_observation(m):
    for theta, theta_dot in [(0.3, -1.2), (4.0, 7.5), (-2.5, 0.0)]:
        body = pymunk.Body(mass=1.0, moment=1.0 / 12.0)
        body.angle, body.angular_velocity = theta, theta_dot
        got = m.observation(body)
        what = f"observation(body) with theta={theta}, theta_dot={theta_dot}"
        C.expect_array(got, what, shape=(3,), dtype=np.float32)
        expected = np.array([math.cos(theta), math.sin(theta), theta_dot], dtype=np.float32)
        C.expect_close(got, expected, what, atol=1e-6, hint="The order is [cos theta, sin theta, theta_dot].")


@graded(EX, 2, "reward(theta, theta_dot, u) matches Pendulum-v1's, with theta wrapped to [-pi, pi)",
        hint="r = -(wrap(theta)**2 + 0.1 * theta_dot**2 + 0.001 * u**2) with wrap(x) = (x + pi) % (2 pi) - pi.")
def test_reward(m):
    cases = [(0.0, 0.0, 0.0), (0.5, -2.0, 1.5), (math.pi - 0.01, 8.0, -2.0), (4.0, 1.0, 0.25), (-7.0, -3.0, 2.0),
             (2 * math.pi + 0.2, 0.5, -1.0)]
    for theta, theta_dot, u in cases:
        got = m.reward(theta, theta_dot, u)
        what = f"reward(theta={theta:.4g}, theta_dot={theta_dot}, u={u})"
        if not isinstance(got, float | int | np.floating):
            C.fail(f"{what} returned {type(got).__name__}; expected a number (a Python float)")
        expected = _ref_reward(theta, theta_dot, u)
        if abs(got - expected) <= 1e-5:
            continue
        unwrapped = -(theta**2 + 0.1 * theta_dot**2 + 0.001 * u**2)
        if abs(got + expected) <= 1e-5 and expected != 0:
            C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}: the sign is wrong (the reward is MINUS the cost)")
        if abs(got - unwrapped) <= 1e-5:
            C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}: theta was not wrapped to [-pi, pi) first, so "
                   "a rod that went round once costs more than one hanging at the same angle")
        C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}")


@graded(EX, 2, "reset(seed) gives Pendulum-v1's start state for that seed, and reset() keeps drawing",
        hint="if seed is not None (or there is no Generator yet): self.rng = np.random.default_rng(seed); then "
             "theta, theta_dot = self.rng.uniform(low=[-pi, -1], high=[pi, 1]) in ONE call; rebuild; return (obs, {}).")
def test_reset_seeded(m):
    ref, mine = PymunkPendulumEnv(), m.PendulumMDP()
    for seed in (0, 1, 42):
        expected, _ = ref.reset(seed=seed)
        out = mine.reset(seed=seed)
        if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[1], dict)):
            C.fail(f"reset(seed={seed}) must return (observation, info dict) as gymnasium does, got {C.fmt(out)}")
        C.expect_close(out[0], expected, f"observation after reset(seed={seed})", atol=1e-6)
        C.expect_close(mine.state, ref.state, f"(theta, theta_dot) after reset(seed={seed})", atol=1e-9)
        if mine.t != 0:
            C.fail(f"after reset the step counter self.t should be 0, got {mine.t}")
    for i in range(2):
        expected, _ = ref.reset()
        got, _ = mine.reset()
        C.expect_close(got, expected, f"observation after reset(seed=42) then {i + 1} reset() without a seed",
                       atol=1e-6, hint="Without a seed, keep drawing from the Generator made at the last seeded "
                                       "reset: do not make a new one.")


@graded(EX, 3, "step(action) follows the reference simulation (10 and 3 sub-steps), observation and reward",
        hint="1. clip u; 2. reward from the state BEFORE moving; 3. for each sub-step: body.torque = u, then "
             "space.step(dt / substeps); 4. clip theta_dot with self.place; 5. count the step.")
def test_step_matches_reference(m):
    for substeps in (10, 3):
        ref, mine = PymunkPendulumEnv(substeps=substeps), m.PendulumMDP(substeps=substeps)
        ref.set_state(2.5, -0.7)
        mine.build(2.5, -0.7)
        rng = np.random.default_rng(1)
        for t in range(60):
            action = rng.uniform(-2.0, 2.0, size=1).astype(np.float32)
            ref_obs, ref_r, *_ = ref.step(action)
            out = mine.step(action)
            if not (isinstance(out, tuple) and len(out) == 5):
                C.fail(f"step must return (obs, reward, terminated, truncated, info), got {C.fmt(out)}")
            obs, r = out[0], out[1]
            where = f"step {t + 1} from theta=2.5, theta_dot=-0.7 with substeps={substeps}"
            C.expect_array(obs, f"the observation after {where}", shape=(3,), dtype=np.float32)
            C.expect_close(r, ref_r, f"the reward of {where}", atol=1e-5,
                           hint="The reward uses the state BEFORE the step and the clipped torque.")
            C.expect_close(obs, ref_obs, f"the observation after {where}", atol=1e-5,
                           hint="Set body.torque = u before EVERY sub-step (Pymunk clears it after each "
                                "space.step), and each sub-step lasts dt / substeps.")


@graded(EX, 1, "step clips the torque to [-2, 2] and the speed to [-8, 8]",
        hint="u = clip(action[0], -max_torque, max_torque) before using it; after the sub-steps, if |theta_dot| > "
             "max_speed call self.place(theta, clipped theta_dot).")
def test_step_clips(m):
    for action, theta, theta_dot in [(5.0, 0.3, 0.0), (-7.0, 1.0, 2.0), (2.0, math.pi, 7.9), (-2.0, -math.pi, -7.95)]:
        ref, mine = PymunkPendulumEnv(), m.PendulumMDP()
        ref.set_state(theta, theta_dot)
        mine.build(theta, theta_dot)
        a = np.array([action], dtype=np.float32)
        ref_obs, ref_r, *_ = ref.step(a)
        obs, r, *_ = mine.step(a)
        what = f"step([{action}]) from theta={theta:.4g}, theta_dot={theta_dot}"
        if abs(obs[2]) > 8.0 + 1e-6:
            C.fail(f"{what}: theta_dot became {obs[2]:.5g}, beyond max_speed = 8: clip it after the sub-steps")
        C.expect_close(r, ref_r, f"the reward of {what}", atol=1e-5,
                       hint="The reward's torque term uses the CLIPPED torque.")
        C.expect_close(obs, ref_obs, f"the observation after {what}", atol=1e-5)


@graded(EX, 1, "episodes are truncated at the time limit (never terminated)",
        hint="terminated is always False (the pendulum has no terminal state); truncated = self.t >= "
             "self.max_episode_steps after counting the step; reset() sets self.t = 0.")
def test_time_limit(m):
    for limit in (200, 5):
        mine = m.PendulumMDP(max_episode_steps=limit)
        for episode in range(2):
            mine.reset(seed=episode)
            for t in range(1, limit + 1):
                _, _, terminated, truncated, _ = mine.step(np.array([0.0], dtype=np.float32))
                if terminated:
                    C.fail(f"step {t} returned terminated=True: the pendulum never reaches a terminal state, only the "
                           "time limit (truncated)")
                if bool(truncated) != (t == limit):
                    C.fail(f"with max_episode_steps={limit}, step {t} of episode {episode + 1} returned "
                           f"truncated={truncated}; expected {t == limit}")


@graded(EX, 2, "discounted_return(rewards, gamma) = sum_t gamma^t r_t",
        hint="The first reward is not discounted: G = r_0 + gamma r_1 + gamma^2 r_2 + ...")
def test_discounted_return(m):
    rewards = [1.0, -2.0, 0.5, 3.0, -1.0]
    for gamma in (0.9, 1.0, 0.0):
        expected = sum(gamma**t * r for t, r in enumerate(rewards))
        for given in (rewards, np.array(rewards)):
            got = m.discounted_return(given, gamma)
            if got is None or not np.isscalar(got):
                C.fail(f"discounted_return returned {C.fmt(got)}; expected a number")
            if abs(got - expected) <= 1e-9:
                continue
            what = f"discounted_return({rewards}, gamma={gamma})"
            shifted = sum(gamma ** (t + 1) * r for t, r in enumerate(rewards))
            backwards = sum(gamma**t * r for t, r in enumerate(reversed(rewards)))
            if abs(got - shifted) <= 1e-9:
                C.fail(f"{what}: expected {expected:.6g}, got {got:.6g} = sum gamma^(t+1) r_t: the discount is off by "
                       "one step; the first reward gets gamma^0 = 1")
            if abs(got - sum(rewards)) <= 1e-9:
                C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}, the undiscounted sum: gamma is ignored")
            if abs(got - backwards) <= 1e-9:
                C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}: the discount runs backwards (gamma^t belongs "
                       "to r_t, counting from the first reward)")
            C.fail(f"{what}: expected {expected:.6g}, got {got:.6g}")
    if m.discounted_return([], 0.9) != 0:
        C.fail("discounted_return([], 0.9) should be 0.0")


@graded(EX, 1, "rollout(env, policy, seed) runs one episode and returns its rewards",
        hint="obs, _ = env.reset(seed=seed); then loop: obs, r, terminated, truncated, _ = env.step(policy(obs)); "
             "append r; stop when terminated or truncated (or after max_steps).")
def test_rollout(m):
    def policy(obs):
        return np.clip(np.array([-2.0 * obs[1] - 0.5 * obs[2]], dtype=np.float32), -2.0, 2.0)

    env = gym.make("ddpg_ref/PymunkPendulum-v0")
    expected = []
    obs, _ = env.reset(seed=3)
    done = False
    while not done:
        obs, r, terminated, truncated, _ = env.step(policy(obs))
        expected.append(float(r))
        done = terminated or truncated
    got = m.rollout(gym.make("ddpg_ref/PymunkPendulum-v0"), policy, seed=3)
    if not hasattr(got, "__len__"):
        C.fail(f"rollout returned {C.fmt(got)}; expected a list of rewards")
    if len(got) != len(expected):
        C.fail(f"rollout on the time-limited pendulum returned {len(got)} rewards; expected {len(expected)} (one per "
               "step until the episode is truncated)")
    C.expect_close(np.asarray(got, dtype=np.float64), np.asarray(expected),
                   "the rewards of rollout(env, policy, seed=3)", atol=1e-6,
                   hint="Reset with the given seed, and act on the LATEST observation each step.")
    short = m.rollout(gym.make("ddpg_ref/PymunkPendulum-v0"), policy, seed=3, max_steps=10)
    if len(short) != 10:
        C.fail(f"rollout(..., max_steps=10) returned {len(short)} rewards; expected 10")
