"""A Pymunk rigid-body version of gymnasium's ``Pendulum-v1``.

The system
----------
A uniform rod of mass ``m`` (kg) and length ``l`` (m) hangs from a frictionless pivot at one end, in gravity ``g``
(m/s^2). The state is the angle ``theta`` (rad) and the angular velocity ``theta_dot`` (rad/s):

* ``theta = 0`` is UPRIGHT (the rod points straight up from the pivot), angles grow counter-clockwise;
* the action is a torque ``u`` (N m) about the pivot, counter-clockwise positive, clipped to ``+-max_torque``.

The moment of inertia of a rod about its end is ``I = m l^2 / 3``; gravity pulls on the centre of mass at ``l / 2``
with a torque ``m g (l / 2) sin(theta)``. Newton's law for rotation, ``I theta_ddot = torque``, gives::

    theta_ddot = 3 g / (2 l) * sin(theta) + 3 u / (m l^2)

The ``+ sin`` term means the upright position is unstable: the rod falls away from ``theta = 0`` unless the agent
pushes it back. ``theta`` is never wrapped in the state; the observation ``[cos theta, sin theta, theta_dot]`` is
continuous anyway. The mechanical energy (zero of potential height at the pivot) is::

    E = 1/2 (m l^2 / 3) theta_dot^2 + m g (l / 2) cos(theta)      (joules)

Reward, spaces, start states and the 200-step time limit are exactly those of ``Pendulum-v1``.

Two integrators
---------------
``integrator="gym"``
    Pendulum-v1's own update, one semi-implicit Euler step of ``dt = 0.05`` s, but computed by Pymunk::

        theta_dot' = clip(theta_dot + dt * theta_ddot(theta, u), -max_speed, max_speed)
        theta'     = theta + dt * theta_dot'

    Pymunk does the velocity update and the pivot constraint; we then move the rod ourselves. Use it to check that
    this environment is the same problem as Pendulum-v1 (observations agree to about 1e-5 over 50 steps).

``integrator="physical"`` (default)
    The rigid-body simulation: each env step is ``substeps`` Pymunk steps of ``dt / substeps`` s. Pymunk moves the
    rod first (with the old velocity), then updates velocities and solves the pivot joint (symplectic Euler, in the
    opposite order to Pendulum-v1). Raw Pymunk lets the rod creep away from the pivot and loses energy (a free swing
    loses most of its 5 J in 10 s at one step per 0.05 s), so a ``position_func`` re-pins the rod to the pivot after
    every position update. Energy then stays within a few hundredths of a joule and one env step is about ten times
    closer to the exact solution than Pendulum-v1's formula. ``theta_dot`` is clipped to ``max_speed`` after the whole
    env step, as in Pendulum-v1.

Pymunk model: ``Space(gravity=(0, -g))`` (y up), a dynamic ``Body(mass=m, moment=m l^2 / 12)`` whose local y axis runs
along the rod with its centre of gravity at ``(0, l / 2)``, a radius-0 ``Segment`` from ``(0, 0)`` to ``(0, l)`` without
shape mass, and a ``PivotJoint`` between the static body and the rod end at the origin. ``body.angle`` is ``theta``
(Pymunk angles are counter-clockwise too) and ``body.torque`` is ``u``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pymunk
from gymnasium import spaces

from ddpg_ref.envs.checks import checked_options, positive, torque_array
from ddpg_ref.envs.drawing import _PendulumDrawer, close_frames, draw_pendulum, render_frame  # noqa: F401  (draw_pendulum is re-exported)

INTEGRATORS = ("gym", "physical")
DEFAULT_X_INIT = math.pi  # start angle drawn from U(-x_init, x_init), as in Pendulum-v1
DEFAULT_Y_INIT = 1.0  # start angular velocity drawn from U(-y_init, y_init)


def angle_normalize(x: float) -> float:
    """Wrap an angle (rad) to [-pi, pi)."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi


# ----------------------------------------------------------------------------------------------------------------------
# The environment
# ----------------------------------------------------------------------------------------------------------------------


def _bound(options: dict[str, Any], key: str, default: float) -> float:
    """Read a reset bound (x_init / y_init) from ``options``."""
    if key not in options:
        return default
    try:
        x = float(options[key])
    except (TypeError, ValueError):
        raise ValueError(f"options[{key!r}] must be a number, got {options[key]!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"options[{key!r}] must be finite, got {options[key]!r}")
    return x


class PymunkPendulumEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Pendulum-v1 simulated by Pymunk (see the module docstring for the physics and the two integrators).

    Args:
        render_mode: None or "rgb_array" (a (256, 256, 3) uint8 frame drawn with matplotlib).
        integrator: "physical" (sub-stepped rigid body, the default) or "gym" (Pendulum-v1's exact update).
        substeps: Pymunk steps per env step in "physical" mode (ignored by "gym").
        g: gravity (m/s^2). m: rod mass (kg). l: rod length (m). dt: env step (s).
        max_speed: clip on |theta_dot| (rad/s). max_torque: clip on |u| (N m).

    Observation: float32 ``[cos theta, sin theta, theta_dot]`` in ``[-1, 1] x [-1, 1] x [-max_speed, max_speed]``.
    Action: float32 ``[u]`` in ``[-max_torque, max_torque]``.
    Reward: ``-(angle_normalize(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2)`` from the state BEFORE the step and the
    clipped torque, in [-16.27, 0] for the default constants. The env never terminates; ``gymnasium.make`` truncates
    episodes at 200 steps.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        render_mode: str | None = None,
        integrator: str = "physical",
        substeps: int = 10,
        g: float = 10.0,
        m: float = 1.0,
        l: float = 1.0,  # noqa: E741 (the rod length is called l in every textbook)
        dt: float = 0.05,
        max_speed: float = 8.0,
        max_torque: float = 2.0,
    ) -> None:
        substeps = checked_options(render_mode, self.metadata["render_modes"], integrator, INTEGRATORS, substeps)
        self.render_mode = render_mode
        self.integrator = integrator
        self.substeps = int(substeps)
        self.g = positive("g", g)
        self.m = positive("m", m)
        self.l = positive("l", l)
        self.dt = positive("dt", dt)
        self.max_speed = positive("max_speed", max_speed)
        self.max_torque = positive("max_torque", max_torque)

        high = np.array([1.0, 1.0, self.max_speed], dtype=np.float32)
        self.observation_space = spaces.Box(low=-high, high=high, dtype=np.float32)
        self.action_space = spaces.Box(low=-self.max_torque, high=self.max_torque, shape=(1,), dtype=np.float32)

        self.last_u = 0.0  # last applied (clipped) torque, for render()
        self._drawer: _PendulumDrawer | None = None
        self._space: pymunk.Space
        self._body: pymunk.Body
        self._build_space(0.0, 0.0)  # so that state / step work even before the first reset

    # -- the Pymunk model ----------------------------------------------------------------------------------------------

    def _build_space(self, theta: float, theta_dot: float) -> None:
        """A fresh Space (no cached joint impulses: every episode starts from the same hidden state)."""
        space = pymunk.Space()
        space.gravity = (0.0, -self.g)
        body = pymunk.Body(mass=self.m, moment=self.m * self.l**2 / 12.0)  # moment about the centre of gravity
        body.center_of_gravity = (0.0, self.l / 2.0)
        rod = pymunk.Segment(body, (0.0, 0.0), (0.0, self.l), 0.0)  # radius 0, no shape mass: the body's values stand
        pivot = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
        pivot.collide_bodies = False
        if self.integrator == "physical":
            body.position_func = self._drift_and_pin
        else:
            body.position_func = self._no_drift  # "gym" moves the rod itself after the velocity update
        space.add(body, rod, pivot)
        self._space, self._body = space, body
        self._pin(theta, theta_dot)

    def _pin(self, theta: float, theta_dot: float) -> None:
        """Put the rod at angle ``theta`` with its end on the pivot, spinning at ``theta_dot`` about the pivot."""
        body = self._body
        body.angle = theta  # set the angle first: Pymunk rotates about the centre of gravity
        body.position = (0.0, 0.0)  # body origin = the rod's end = the pivot
        body.angular_velocity = theta_dot
        # body.velocity is the centre of gravity's: omega x r with r = (-l/2 sin theta, l/2 cos theta).
        half = self.l / 2.0
        body.velocity = (-theta_dot * half * math.cos(theta), -theta_dot * half * math.sin(theta))

    def _drift_and_pin(self, body: pymunk.Body, dt: float) -> None:
        """Pymunk position_func ("physical"): turn the rod by omega * dt, then re-pin it to the pivot.

        Pymunk's default moves the centre of gravity in a straight line, off the circle round the pivot; the joint
        then pulls it back and the correction eats energy. Re-pinning keeps the rod exactly on the pivot.
        """
        omega = body.angular_velocity
        self._pin(body.angle + omega * dt, omega)

    @staticmethod
    def _no_drift(body: pymunk.Body, dt: float) -> None:
        """Pymunk position_func ("gym"): do not move; step() moves the rod after the velocity update."""

    # -- state -------------------------------------------------------------------------------------------------------

    @property
    def state(self) -> np.ndarray:
        """A copy of ``[theta, theta_dot]`` (float64, theta not wrapped), like Pendulum-v1's ``state``."""
        return np.array([self._body.angle, self._body.angular_velocity], dtype=np.float64)

    def set_state(self, theta: float, theta_dot: float) -> np.ndarray:
        """Place the pendulum at ``theta`` (rad) spinning at ``theta_dot`` (rad/s) and return the observation.

        Useful to start a rollout from any state (phase portraits, value maps). Rebuilds the Space so no joint impulse
        from before carries over. ``|theta_dot|`` must not exceed ``max_speed`` (the observation would leave its space).
        """
        theta, theta_dot = float(theta), float(theta_dot)
        if not (math.isfinite(theta) and math.isfinite(theta_dot)):
            raise ValueError(f"state must be finite, got theta={theta}, theta_dot={theta_dot}")
        if abs(theta_dot) > self.max_speed:
            raise ValueError(f"|theta_dot| must be <= max_speed={self.max_speed}, got {theta_dot}")
        self._build_space(theta, theta_dot)
        return self._get_obs()

    def energy(self) -> float:
        """Mechanical energy (J): ``1/2 (m l^2 / 3) theta_dot^2 + m g (l / 2) cos(theta)``."""
        theta, theta_dot = self._body.angle, self._body.angular_velocity
        return 0.5 * (self.m * self.l**2 / 3.0) * theta_dot**2 + self.m * self.g * (self.l / 2.0) * math.cos(theta)

    def _get_obs(self) -> np.ndarray:
        theta, theta_dot = self._body.angle, self._body.angular_velocity
        return np.array([np.cos(theta), np.sin(theta), theta_dot], dtype=np.float32)

    # -- gymnasium API -------------------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start a new episode: theta ~ U(-pi, pi), theta_dot ~ U(-1, 1), exactly Pendulum-v1's draw.

        ``options={"x_init": a, "y_init": b}`` changes the bounds to U(-a, a) and U(-b, b).
        """
        super().reset(seed=seed)
        options = options or {}
        high = np.array([_bound(options, "x_init", DEFAULT_X_INIT), _bound(options, "y_init", DEFAULT_Y_INIT)])
        # ONE uniform draw of both numbers: this reproduces Pendulum-v1's start states bit for bit.
        theta, theta_dot = self.np_random.uniform(low=-high, high=high)
        self._build_space(float(theta), float(theta_dot))
        self.last_u = 0.0
        return self._get_obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply the torque ``action[0]`` for ``dt`` s. Returns (obs, reward, terminated=False, truncated=False, {})."""
        # u is a NumPy scalar, float32 when the action is float32 (see "gym" below).
        u = np.clip(torque_array(action), -self.max_torque, self.max_torque)[0]
        theta, theta_dot = self._body.angle, self._body.angular_velocity
        # Cost from the state BEFORE the step (easy to get wrong: computing it after shifts the reward by one step).
        # Sum in float64: "python float + float32 scalar" is float32 under NumPy 2, which would round the whole cost.
        cost = float(angle_normalize(theta) ** 2 + 0.1 * theta_dot**2) + float(0.001 * (u**2))
        self.last_u = float(u)

        body, space = self._body, self._space
        if self.integrator == "gym":
            # Pendulum-v1 computes its torque term 3 u / (m l^2) in float32 when u is float32 (NumPy 2 rules for
            # "python float * float32 scalar"). Feeding Pymunk the torque that gives exactly that acceleration keeps
            # the two in step; a float64 torque differs by ~1e-8 per step, which the chaotic swing blows up.
            inertia = self.m * self.l**2 / 3.0  # moment about the pivot
            body.torque = float(3.0 / (self.m * self.l**2) * u) * inertia
            space.step(self.dt)  # position_func does nothing: only velocity update + pivot joint
            new_theta_dot = min(max(body.angular_velocity, -self.max_speed), self.max_speed)
            self._pin(theta + new_theta_dot * self.dt, new_theta_dot)  # velocity first, then position
        else:
            h = self.dt / self.substeps
            for _ in range(self.substeps):
                body.torque = float(u)  # Pymunk clears the torque after every step: set it before each one
                space.step(h)
            omega = body.angular_velocity
            clipped = min(max(omega, -self.max_speed), self.max_speed)
            if clipped != omega:
                self._pin(body.angle, clipped)
        return self._get_obs(), -cost, False, False, {}

    def render(self) -> np.ndarray | None:
        """An RGB frame (256, 256, 3) uint8 of the rod, the pivot and the last torque, when render_mode="rgb_array"."""
        return render_frame(self, self._body.angle)

    def close(self) -> None:
        """Release the cached matplotlib Figure."""
        close_frames(self)
        super().close()
