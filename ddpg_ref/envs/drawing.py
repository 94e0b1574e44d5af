"""Drawing the pendulum with matplotlib only (no pyplot, no pygame, no display).

``draw_pendulum(theta, torque)`` draws one frame of any pendulum whose angle is measured from UPRIGHT, counter-clockwise
positive (ddpg_ref/PymunkPendulum-v0, gymnasium's Pendulum-v1, the MDP of exercise 1); the environments' ``render()``
reuse one ``_PendulumDrawer``. It lives apart from the environment so that the student edition of ddpg_ref, which
ships a different ``envs/pendulum.py`` (autograder/student_pendulum.py), draws with the same code.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np

__all__ = ["close_frames", "draw_pendulum", "render_frame"]

_ROD_COLOR = (0.8, 0.3, 0.3)
_ARROW_COLOR = (0.15, 0.35, 0.75)
_ARROW_RADIUS = 0.35  # radius of the torque arc, in rod lengths
_ARROW_MAX_SWEEP = 1.5 * np.pi  # arc length (rad) drawn for |u| = max_torque


class _PendulumDrawer:
    """A Figure with the pendulum's artists, redrawn in place for each frame (much faster than a new Figure)."""

    def __init__(self, size: int) -> None:
        # matplotlib is imported for the first frame, not with the package: `import ddpg_ref` stays light, and in the
        # grader's sandbox (a fresh MPLCONFIGDIR) importing it would build the font cache by listing the system's fonts.
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Polygon

        if not isinstance(size, (int, np.integer)) or size < 16:
            raise ValueError(f"size must be an int >= 16 pixels, got {size!r}")
        self.size = int(size)
        # 4 x 4 inches at size/4 dpi: line widths (in points) scale with the image.
        self.fig = Figure(figsize=(4, 4), dpi=self.size / 4, facecolor="white")
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_aspect("equal")
        ax.axis("off")
        self.arc = Line2D([], [], color=_ARROW_COLOR, linewidth=4, solid_capstyle="butt")
        self.head = Polygon(np.zeros((3, 2)), closed=True, color=_ARROW_COLOR)
        self.rod = Line2D([0.0, 0.0], [0.0, 1.0], color=_ROD_COLOR, linewidth=14, solid_capstyle="round")
        self.pivot = Circle((0.0, 0.0), 0.05, color="black", zorder=3)
        ax.add_line(self.arc)
        ax.add_patch(self.head)
        ax.add_line(self.rod)
        ax.add_patch(self.pivot)

    def draw(self, theta: float, torque: float, max_torque: float) -> np.ndarray:
        """Render one frame: (size, size, 3) uint8."""
        # The rod points along the body's local +y axis: upright at theta = 0, counter-clockwise for theta > 0.
        self.rod.set_data([0.0, -math.sin(theta)], [0.0, math.cos(theta)])
        frac = min(abs(float(torque)) / max_torque, 1.0) if max_torque > 0 else 0.0
        if frac > 1e-3:
            # A circular arrow round the pivot: its length shows |u|, it turns counter-clockwise for u > 0.
            sign = 1.0 if torque > 0 else -1.0
            # Centred opposite the rod so that the rod never hides it.
            start = theta - sign * 0.5 * frac * _ARROW_MAX_SWEEP - np.pi / 2
            end = start + sign * frac * _ARROW_MAX_SWEEP
            angles = np.linspace(start, end, 40)
            self.arc.set_data(_ARROW_RADIUS * np.cos(angles), _ARROW_RADIUS * np.sin(angles))
            tip = _ARROW_RADIUS * np.array([math.cos(end), math.sin(end)])
            tangent = sign * np.array([-math.sin(end), math.cos(end)])
            normal = np.array([math.cos(end), math.sin(end)])
            head = 0.06 + 0.06 * frac
            self.head.set_xy(np.array([tip + tangent * head, tip + normal * head * 0.8, tip - normal * head * 0.8]))
            self.arc.set_visible(True)
            self.head.set_visible(True)
        else:
            self.arc.set_visible(False)
            self.head.set_visible(False)
        self.canvas.draw()
        frame = np.asarray(self.canvas.buffer_rgba())[..., :3]
        return np.array(frame, dtype=np.uint8)  # copy: the canvas buffer is reused by the next draw

    def close(self) -> None:
        self.fig.clear()


def render_frame(env: gymnasium.Env, theta: float) -> np.ndarray | None:
    """``render()`` of the pendulum envs: a (256, 256, 3) uint8 frame of the rod at ``theta`` and of ``env.last_u``.

    Only in render_mode "rgb_array" (otherwise a warning and None, as gymnasium's envs do). The Figure is made on the
    first call and kept on the env (``env._drawer``) until ``close_frames(env)``.
    """
    if env.render_mode is None:
        gymnasium.logger.warn(
            "render() called without a render mode; create the env with render_mode='rgb_array' to get frames."
        )
        return None
    if env._drawer is None:
        env._drawer = _PendulumDrawer(256)
    return env._drawer.draw(theta, env.last_u, env.max_torque)


def close_frames(env: gymnasium.Env) -> None:
    """Release the Figure that render_frame cached on the env."""
    if env._drawer is not None:
        env._drawer.close()
        env._drawer = None


def draw_pendulum(theta: float, torque: float = 0.0, max_torque: float = 2.0, size: int = 256) -> np.ndarray:
    """Draw a pendulum at angle ``theta`` (rad, 0 = upright, counter-clockwise positive) as an RGB image.

    The rod is red, the pivot black, and a blue curved arrow round the pivot shows the torque ``torque`` (N m): its
    length grows with ``|torque| / max_torque`` and it turns counter-clockwise for a positive torque. No arrow is drawn
    for a zero torque. Works for any source of angles, e.g. gymnasium's Pendulum-v1 via ``atan2(obs[1], obs[0])``.

    Returns an array of shape (size, size, 3), dtype uint8. Builds a fresh matplotlib Figure on each call; the env's
    ``render()`` reuses one and is faster.
    """
    drawer = _PendulumDrawer(size)
    try:
        return drawer.draw(float(theta), float(torque), float(max_torque))
    finally:
        drawer.close()
