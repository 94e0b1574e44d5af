# STUDENT_EDITION: ddpg_ref/envs/pendulum.py of the student bundle (autograder/student_pendulum.py in the course).
"""ddpg_ref/PymunkPendulum-v0 in the student edition: the pendulum YOU build in exercise 1, as a gymnasium env.

The full course's ddpg_ref/envs/pendulum.py simulates the pendulum itself, and that simulation is the answer to
exercise 1, so the student edition of ddpg_ref (autograder/edition.py) ships this file in its place. The env has the
reference's constructor, spaces, ``state``, ``set_state``, ``energy``, ``reset``, ``step`` and ``render``, but its
dynamics come from elsewhere:

``integrator="physical"`` (the default)
    your ``PendulumMDP`` from ``exercises/ex01_mdp.py``, built with the env's constants: ``reset`` calls your
    ``reset(seed=...)``, ``step`` your ``step`` and ``set_state`` your ``build`` and ``observation``. gymnasium's
    TimeLimit ends episodes after 200 steps, so your MDP gets a time limit it never reaches. The module is imported
    when an env is made, so an env made after you edit exercise 1 (with autoreload) runs the new code.
``integrator="gym"``
    gymnasium's own ``Pendulum-v1`` equations (``gymnasium.envs.classic_control.pendulum.PendulumEnv``).

Until exercise 1 is written (your ``reset``, ``step`` or ``observation`` raises NotImplementedError, or there is no
``exercises/ex01_mdp.py`` to import), the "physical" env falls back to Pendulum-v1's equations and says so once per
process with a warning. Any other error in your code is raised as it is, for you to see.
"""

from __future__ import annotations

import importlib
import math
import warnings
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control.pendulum import PendulumEnv

from ddpg_ref.envs.checks import checked_options, positive, torque_array
from ddpg_ref.envs.drawing import _PendulumDrawer, close_frames, draw_pendulum, render_frame

__all__ = ["INTEGRATORS", "PymunkPendulumEnv", "draw_pendulum"]

INTEGRATORS = ("gym", "physical")
EXERCISE = "exercises.ex01_mdp"
NO_TIME_LIMIT = 10**12  # the MDP's own limit; gymnasium.make's TimeLimit truncates at 200 steps, as in the reference
_warned = False  # the fallback warns once per process


def _fallback_warning(why: str, error: BaseException) -> None:
    """Warn (once per process) that Pendulum-v1 stands in, pointing at the line of exercise 1 that raised ``error``."""
    global _warned
    if _warned:
        return
    _warned = True
    text = (f"ddpg_ref/PymunkPendulum-v0 runs on your PendulumMDP from exercises/ex01_mdp.py, which {why}; until "
            "then, gymnasium's Pendulum-v1 equations stand in. Finish exercise 1 to train on your own Pymunk pendulum.")
    tb = error.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if isinstance(error, NotImplementedError) and tb is not None:  # shown with the line of exercises/ex01_mdp.py
        frame = tb.tb_frame
        warnings.warn_explicit(text, UserWarning, frame.f_code.co_filename, tb.tb_lineno,
                               module=frame.f_globals.get("__name__", "exercises.ex01_mdp"))
    else:
        warnings.warn(text, UserWarning, stacklevel=4)


class PymunkPendulumEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Pendulum-v1's task on your exercise 1 MDP ("physical") or on Pendulum-v1's equations ("gym").

    Args: as the reference's: render_mode (None or "rgb_array"), integrator, substeps (Pymunk steps per env step),
    g, m, l, dt, max_speed, max_torque.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None, integrator: str = "physical", substeps: int = 10,
                 g: float = 10.0, m: float = 1.0, l: float = 1.0,  # noqa: E741 (the rod length)
                 dt: float = 0.05, max_speed: float = 8.0, max_torque: float = 2.0) -> None:
        substeps = checked_options(render_mode, self.metadata["render_modes"], integrator, INTEGRATORS, substeps)
        self.render_mode, self.integrator, self.substeps = render_mode, integrator, int(substeps)
        self.g, self.m, self.l, self.dt = positive("g", g), positive("m", m), positive("l", l), positive("dt", dt)
        self.max_speed, self.max_torque = positive("max_speed", max_speed), positive("max_torque", max_torque)
        high = np.array([1.0, 1.0, self.max_speed], dtype=np.float32)
        self.observation_space = spaces.Box(low=-high, high=high, dtype=np.float32)
        self.action_space = spaces.Box(low=-self.max_torque, high=self.max_torque, shape=(1,), dtype=np.float32)
        self.last_u = 0.0  # last applied (clipped) torque, for render()
        self._drawer: _PendulumDrawer | None = None
        self._gym: PendulumEnv | None = None  # Pendulum-v1's equations ("gym", or the fallback)
        self._mdp: Any = None  # your PendulumMDP ("physical")
        self._exercise: Any = None  # the exercises.ex01_mdp module
        if integrator == "physical":
            try:
                self._exercise = importlib.import_module(EXERCISE)
            except ModuleNotFoundError as e:
                if e.name not in ("exercises", EXERCISE):
                    raise  # your module imports something that is missing: yours to see
                self._fall_back(f"cannot be imported here ({e})", e, 0.0, 0.0)
            else:
                self._mdp = self._exercise.PendulumMDP(
                    substeps=self.substeps, g=self.g, m=self.m, l=self.l, dt=self.dt, max_speed=self.max_speed,
                    max_torque=self.max_torque, max_episode_steps=NO_TIME_LIMIT)
        else:
            self._gym = self._pendulum_v1(0.0, 0.0)

    # -- the two sources of dynamics -----------------------------------------------------------------------------------

    def _pendulum_v1(self, theta: float, theta_dot: float) -> PendulumEnv:
        env = PendulumEnv(g=self.g)
        env.m, env.l, env.dt, env.max_speed, env.max_torque = self.m, self.l, self.dt, self.max_speed, self.max_torque
        env.state = np.array([theta, theta_dot], dtype=np.float64)
        return env

    def _fall_back(self, why: str, error: BaseException, theta: float, theta_dot: float) -> None:
        """From now on this env runs on Pendulum-v1's equations, from (theta, theta_dot)."""
        _fallback_warning(why, error)
        self._mdp = None
        self._gym = self._pendulum_v1(theta, theta_dot)

    @property
    def using_your_mdp(self) -> bool:
        """True while the env runs on your PendulumMDP (False for "gym" and for the fallback)."""
        return self._mdp is not None

    @property
    def state(self) -> np.ndarray:
        """A copy of ``[theta, theta_dot]`` (float64, theta not wrapped)."""
        if self._mdp is not None:
            return np.array(self._mdp.state, dtype=np.float64)
        return np.array(self._gym.state, dtype=np.float64)

    def set_state(self, theta: float, theta_dot: float) -> np.ndarray:
        """Place the pendulum at ``theta`` (rad) spinning at ``theta_dot`` (rad/s) and return the observation."""
        theta, theta_dot = float(theta), float(theta_dot)
        if not (math.isfinite(theta) and math.isfinite(theta_dot)):
            raise ValueError(f"state must be finite, got theta={theta}, theta_dot={theta_dot}")
        if abs(theta_dot) > self.max_speed:
            raise ValueError(f"|theta_dot| must be <= max_speed={self.max_speed}, got {theta_dot}")
        if self._mdp is not None:
            self._mdp.build(theta, theta_dot)
            try:
                return self._exercise.observation(self._mdp.body)
            except NotImplementedError as e:
                self._fall_back("is not finished yet (observation raised NotImplementedError)", e, theta, theta_dot)
        self._gym.state = np.array([theta, theta_dot], dtype=np.float64)
        return self._gym._get_obs()

    def energy(self) -> float:
        """Mechanical energy (J): ``1/2 (m l^2 / 3) theta_dot^2 + m g (l / 2) cos(theta)``."""
        theta, theta_dot = self.state
        return 0.5 * (self.m * self.l**2 / 3.0) * theta_dot**2 + self.m * self.g * (self.l / 2.0) * math.cos(theta)

    # -- gymnasium API -------------------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: your ``PendulumMDP.reset(seed=seed)``, or Pendulum-v1's (which takes ``options``)."""
        super().reset(seed=seed)
        self.last_u = 0.0
        if self._mdp is not None:
            if options:
                raise ValueError(f"reset options {sorted(options)} need integrator='gym': your PendulumMDP.reset "
                                 "takes only a seed")
            try:
                return self._mdp.reset(seed=seed)
            except NotImplementedError as e:
                self._fall_back("is not finished yet (reset raised NotImplementedError)", e, 0.0, 0.0)
        return self._gym.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply the torque ``action[0]`` for ``dt`` s: your ``PendulumMDP.step``, or Pendulum-v1's."""
        a = torque_array(action)  # not clipped: clipping is your MDP's job
        u = float(np.clip(a[0], -self.max_torque, self.max_torque))
        if self._mdp is not None:
            theta, theta_dot = (float(x) for x in self.state)
            try:
                out = self._mdp.step(a)
            except NotImplementedError as e:
                self._fall_back("is not finished yet (step raised NotImplementedError)", e, theta, theta_dot)
            else:
                self.last_u = u
                return out
        obs, reward, terminated, truncated, info = self._gym.step(a)
        self.last_u = u
        return obs, float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame (256, 256, 3) uint8 of the rod, the pivot and the last torque, when render_mode="rgb_array"."""
        return render_frame(self, float(self.state[0]))

    def close(self) -> None:
        """Release the cached matplotlib Figure."""
        close_frames(self)
        super().close()
