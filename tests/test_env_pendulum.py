"""Tests of ddpg_ref.envs.pendulum: the Pymunk pendulum vs gymnasium's Pendulum-v1, its physics, the gymnasium API."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pymunk
import pytest
from gymnasium.utils.env_checker import check_env

import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0)
from ddpg_ref.envs import PymunkPendulumEnv, draw_pendulum

ENV_ID = "ddpg_ref/PymunkPendulum-v0"
# The one warning gymnasium's checker gives Pendulum-v1 itself: its Box(-2, 2) action space is not normalised.
ACTION_SPACE_WARNING = "we recommend using a symmetric and normalized space"


def energy(theta: float, theta_dot: float, g: float = 10.0, m: float = 1.0, l: float = 1.0) -> float:  # noqa: E741
    """E = 1/2 (m l^2 / 3) theta_dot^2 + m g (l / 2) cos(theta), in joules."""
    return 0.5 * (m * l**2 / 3.0) * theta_dot**2 + m * g * (l / 2.0) * math.cos(theta)


def rk4_step(theta: float, theta_dot: float, u: float, duration: float = 0.05, n: int = 500) -> tuple[float, float]:
    """Integrate theta_ddot = 3 g / (2 l) sin(theta) + 3 u / (m l^2) (g = 10, m = l = 1) with n RK4 steps."""

    def f(y: np.ndarray) -> np.ndarray:
        return np.array([y[1], 15.0 * math.sin(y[0]) + 3.0 * u])

    y, h = np.array([theta, theta_dot]), duration / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return float(y[0]), float(y[1])


# ----------------------------------------------------------------------------------------------------------------------
# "gym" integrator == gymnasium's Pendulum-v1
# ----------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(24))
def test_gym_mode_matches_pendulum_v1(seed: int) -> None:
    ref = gymnasium.make("Pendulum-v1")
    ours = gymnasium.make(ENV_ID, integrator="gym")
    obs_ref, _ = ref.reset(seed=seed)
    obs, _ = ours.reset(seed=seed)
    assert obs.dtype == np.float32
    np.testing.assert_array_equal(obs, obs_ref)  # same start state, bit for bit
    np.testing.assert_array_equal(ours.unwrapped.state, ref.unwrapped.state)
    # float32 actions like an agent's, a few outside the bounds to exercise the clip.
    actions = np.random.default_rng(1000 + seed).uniform(-2.5, 2.5, size=(50, 1)).astype(np.float32)
    for t, action in enumerate(actions):
        obs_ref, r_ref, *_ = ref.step(action)
        obs, r, term, trunc, _ = ours.step(action)
        assert isinstance(r, float)
        assert not term and not trunc
        np.testing.assert_allclose(obs, obs_ref, rtol=0, atol=1e-5, err_msg=f"seed {seed}, step {t}")
        assert abs(r - float(r_ref)) <= 1e-4, f"seed {seed}, step {t}: reward {r} vs Pendulum-v1 {r_ref}"


def test_gym_mode_matches_pendulum_v1_over_whole_episodes() -> None:
    """200 steps, to 1e-6: this needs an exact copy of Pendulum-v1's float32 torque term 3 u / (m l^2). The swing is
    chaotic: a float64 torque term (off by ~1e-8 per step) drifts by 2e-7 to 2e-4 over these episodes."""
    worst = {}
    for seed in range(24):
        ref = gymnasium.make("Pendulum-v1")
        ours = gymnasium.make(ENV_ID, integrator="gym")
        ref.reset(seed=seed)
        ours.reset(seed=seed)
        actions = np.random.default_rng(2000 + seed).uniform(-2.0, 2.0, size=(200, 1)).astype(np.float32)
        worst[seed] = max(float(np.abs(ours.step(a)[0] - ref.step(a)[0]).max()) for a in actions)
    bad = {seed: f"{err:.1e}" for seed, err in worst.items() if err > 1e-6}
    assert not bad, f"obs drifted from Pendulum-v1 over 200 steps (seed: max error): {bad}"


def test_reset_options_match_pendulum_v1() -> None:
    options = {"x_init": np.pi / 2, "y_init": 0.5}
    ref = gymnasium.make("Pendulum-v1")
    ours = gymnasium.make(ENV_ID)
    obs_ref, _ = ref.reset(seed=123, options=options)
    obs, info = ours.reset(seed=123, options=options)
    np.testing.assert_array_equal(obs, obs_ref)
    assert info == {}
    theta, theta_dot = ours.unwrapped.state
    assert abs(theta) <= np.pi / 2 and abs(theta_dot) <= 0.5


def test_reward_uses_pre_step_state_and_clipped_action() -> None:
    env = PymunkPendulumEnv(integrator="physical")
    env.reset(seed=0)
    env.set_state(0.5, -1.0)
    _, r, *_ = env.step(np.array([5.0], dtype=np.float32))  # clipped to 2
    assert r == pytest.approx(-(0.5**2 + 0.1 * 1.0**2 + 0.001 * 2.0**2), abs=1e-6)
    assert env.last_u == 2.0


# ----------------------------------------------------------------------------------------------------------------------
# "physical" integrator: energy and accuracy
# ----------------------------------------------------------------------------------------------------------------------

# Measured: a 10 s free swing from theta = pi/2 keeps |E - E0| <= 0.043 J with 10 re-pinned sub-steps (0.45 J with one
# re-pinned step). Pymunk without re-pinning loses ~0.9 J (10 sub-steps) or ~3.4 J (one step) of the 5 J swing.
ENERGY_BOUND_J = 0.06


def _max_energy_error(env: PymunkPendulumEnv, steps: int = 200) -> float:
    env.set_state(np.pi / 2, 0.0)
    e0 = energy(*env.unwrapped.state)
    worst = 0.0
    for _ in range(steps):  # 200 x 0.05 s = 10 s; the swing peaks at 5.5 rad/s, so max_speed = 8 never clips
        env.step(np.zeros(1, dtype=np.float32))
        theta, theta_dot = env.state
        assert abs(theta_dot) < env.max_speed
        worst = max(worst, abs(energy(theta, theta_dot) - e0))
    return worst


def test_physical_mode_conserves_energy() -> None:
    env = PymunkPendulumEnv(integrator="physical", substeps=10)
    env.reset(seed=0)
    drift = _max_energy_error(env)
    assert drift <= ENERGY_BOUND_J, f"energy drifted by {drift:.3f} J in 10 s (bound {ENERGY_BOUND_J} J)"
    assert env.energy() == pytest.approx(energy(*env.state))


def test_energy_bound_catches_unpinned_pymunk() -> None:
    """The bound above is tight enough to fail Pymunk's own position update (no re-pinning)."""
    env = PymunkPendulumEnv(integrator="physical", substeps=10)
    env.reset(seed=0)
    env.set_state(np.pi / 2, 0.0)
    env._body.position_func = pymunk.Body.update_position  # the broken integrator: the rod drifts off the pivot
    e0 = env.energy()
    for _ in range(200):
        env.step(np.zeros(1, dtype=np.float32))
    assert abs(env.energy() - e0) > 5 * ENERGY_BOUND_J


def test_physical_step_matches_rk4() -> None:
    rng = np.random.default_rng(7)
    env = PymunkPendulumEnv(integrator="physical", substeps=10)
    env.reset(seed=0)
    gym_env = PymunkPendulumEnv(integrator="gym")
    gym_env.reset(seed=0)
    worst_theta = worst_dot = worst_gym = 0.0
    for _ in range(20):
        # |theta_dot| <= 4 keeps the speed clip out of the way over one 0.05 s step.
        theta, theta_dot, u = rng.uniform(-np.pi, np.pi), rng.uniform(-4, 4), rng.uniform(-2, 2)
        ref_theta, ref_dot = rk4_step(theta, theta_dot, u)
        env.set_state(theta, theta_dot)
        env.step(np.array([u]))
        new_theta, new_dot = env.state
        worst_theta = max(worst_theta, abs(new_theta - ref_theta))
        worst_dot = max(worst_dot, abs(new_dot - ref_dot))
        gym_env.set_state(theta, theta_dot)
        gym_env.step(np.array([u]))
        worst_gym = max(worst_gym, abs(gym_env.state[0] - ref_theta))
    assert worst_theta <= 3e-3, f"theta error {worst_theta:.2e} rad vs RK4"
    assert worst_dot <= 1e-2, f"theta_dot error {worst_dot:.2e} rad/s vs RK4"
    # One big Euler step (Pendulum-v1's update) is much less accurate: the tolerance above would catch it.
    assert worst_gym > 3 * worst_theta


def test_physical_mode_clips_speed() -> None:
    env = PymunkPendulumEnv(integrator="physical")
    env.reset(seed=0)
    env.set_state(np.pi, 7.9)  # hanging down, spinning fast: the push takes it past max_speed
    obs, *_ = env.step(np.array([2.0], dtype=np.float32))
    assert env.state[1] == pytest.approx(8.0)
    assert env.observation_space.contains(obs)


# ----------------------------------------------------------------------------------------------------------------------
# gymnasium API
# ----------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["gym", "physical"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes(integrator: str, render_mode: str | None) -> None:
    env = gymnasium.make(ENV_ID, integrator=integrator, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    unexpected = [str(w.message) for w in caught if ACTION_SPACE_WARNING not in str(w.message)]
    assert not unexpected, unexpected
    env.close()


def test_make_truncates_at_200_and_never_terminates() -> None:
    env = gymnasium.make(ENV_ID)
    env.reset(seed=0)
    env.action_space.seed(0)
    for t in range(1, 201):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 200), f"truncated={truncated} at step {t}"
    assert env.spec is not None and env.spec.max_episode_steps == 200


def test_reimport_does_not_reregister() -> None:
    import importlib

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(ddpg_ref.envs)
    assert ENV_ID in gymnasium.registry


@pytest.mark.parametrize("action", [np.zeros(2, dtype=np.float32), np.zeros((1, 2)), [0.1, 0.2], np.zeros(0)])
def test_wrong_shaped_action_raises(action: object) -> None:
    env = PymunkPendulumEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1,\).*got shape"):
        env.step(action)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_action_raises(bad: float) -> None:
    env = PymunkPendulumEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN/inf"):
        env.step(np.array([bad], dtype=np.float32))


@pytest.mark.parametrize("action", [np.array([0.5], dtype=np.float32), np.array(0.5), np.array([[0.5]]), [0.5], 0.5])
def test_one_element_actions_are_accepted(action: object) -> None:
    env = PymunkPendulumEnv()
    env.reset(seed=0)
    obs, r, *_ = env.step(action)
    assert obs.shape == (3,) and obs.dtype == np.float32 and isinstance(r, float)


def test_spaces_like_pendulum_v1() -> None:
    ref = gymnasium.make("Pendulum-v1")
    env = gymnasium.make(ENV_ID)
    assert env.observation_space == ref.observation_space
    assert env.action_space == ref.action_space


def test_set_state_and_state() -> None:
    env = PymunkPendulumEnv()
    env.reset(seed=0)
    obs = env.set_state(0.25, -1.5)
    np.testing.assert_array_equal(env.state, np.array([0.25, -1.5]))
    assert env.state.dtype == np.float64
    np.testing.assert_allclose(obs, [math.cos(0.25), math.sin(0.25), -1.5], rtol=1e-6)
    with pytest.raises(ValueError, match="max_speed"):
        env.set_state(0.0, 9.0)


def test_upright_is_unstable_and_counter_clockwise_positive() -> None:
    for integrator in ("gym", "physical"):
        env = PymunkPendulumEnv(integrator=integrator)
        env.reset(seed=0)
        env.set_state(0.1, 0.0)  # tilted counter-clockwise from upright: gravity tips it further
        env.step(np.zeros(1, dtype=np.float32))
        assert env.state[0] > 0.1 and env.state[1] > 0
        env.set_state(np.pi, 0.0)  # hanging down at rest: a positive torque turns it counter-clockwise
        env.step(np.array([2.0], dtype=np.float32))
        assert env.state[0] > np.pi and env.state[1] > 0


@pytest.mark.parametrize("integrator", ["gym", "physical"])
def test_determinism(integrator: str) -> None:
    actions = np.random.default_rng(3).uniform(-2, 2, size=(100, 1)).astype(np.float32)

    def rollout() -> np.ndarray:
        env = gymnasium.make(ENV_ID, integrator=integrator)
        obs, _ = env.reset(seed=42)
        trace = [obs]
        for a in actions:
            trace.append(env.step(a)[0])
        return np.array(trace)

    first, second = rollout(), rollout()
    assert first.tobytes() == second.tobytes()
    assert not np.array_equal(first[0], first[-1])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"integrator": "euler"}, "gym, physical"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2.5}, "substeps"),
        ({"g": 0.0}, "g must be"),
        ({"m": -1.0}, "m must be"),
        ({"l": 0}, "l must be"),
        ({"dt": -0.05}, "dt must be"),
        ({"max_speed": float("nan")}, "max_speed"),
        ({"max_torque": 0.0}, "max_torque"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_constructor_args_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PymunkPendulumEnv(**kwargs)


def test_custom_constants_change_spaces() -> None:
    env = PymunkPendulumEnv(max_speed=5.0, max_torque=1.0)
    np.testing.assert_array_equal(env.observation_space.high, np.array([1, 1, 5], dtype=np.float32))
    np.testing.assert_array_equal(env.action_space.high, np.array([1], dtype=np.float32))


# ----------------------------------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------------------------------


def test_rgb_array_render() -> None:
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.unwrapped.set_state(0.0, 0.0)
    upright = env.render()
    assert upright.shape == (256, 256, 3) and upright.dtype == np.uint8
    assert upright.min() < 100 and upright.max() == 255  # a drawing on a white background, not a blank frame
    env.unwrapped.set_state(np.pi / 2, 0.0)
    tilted = env.render()
    assert np.abs(upright.astype(int) - tilted.astype(int)).sum() > 1000  # the rod moved
    # Upright: red rod pixels above the pivot (image row 0 is the top), none below.
    red = (upright[..., 0] > 150) & (upright[..., 1] < 120)
    assert red[:120].sum() > 100 and red[140:].sum() == 0
    env.close()
    assert env.unwrapped._drawer is None


def test_render_shows_torque() -> None:
    none = draw_pendulum(0.3, 0.0)
    ccw = draw_pendulum(0.3, 2.0)
    cw = draw_pendulum(0.3, -2.0)
    small = draw_pendulum(0.3, 0.5)
    assert ccw.shape == (256, 256, 3) and ccw.dtype == np.uint8
    blue = [((img[..., 2] > 150) & (img[..., 0] < 100)).sum() for img in (none, small, ccw, cw)]
    assert blue[0] == 0 and 0 < blue[1] < blue[2]  # no arrow without torque; a bigger torque, a bigger arrow
    assert not np.array_equal(ccw, cw)  # the direction shows the sign
    assert draw_pendulum(1.0, size=64).shape == (64, 64, 3)


def test_env_render_matches_draw_pendulum() -> None:
    env = PymunkPendulumEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.set_state(1.0, 0.0)
    env.step(np.array([-1.0], dtype=np.float32))
    frame = env.render()
    np.testing.assert_array_equal(frame, draw_pendulum(env.state[0], -1.0, 2.0))
    env.close()
