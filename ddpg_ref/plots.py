"""Pictures of training: learning curves, rollout animations (GIF) and maps of the critic and the actor.

Everything here draws on `matplotlib.figure.Figure` objects with the Agg (file) canvas: no window opens and the
global matplotlib backend is left alone, so the same functions work in scripts, in tests and in notebooks.
Each plotting function takes an optional `ax`; without one it makes a new figure and returns its Axes
(show it in a notebook with `ax.figure`, save it with `ax.figure.savefig("file.png")`).

The pendulum maps use the observation of Pendulum-v1: [cos θ, sin θ, θdot], with θ = 0 upright and
counter-clockwise positive.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ddpg_ref.metrics import read_metrics

if TYPE_CHECKING:
    import torch

PathLike = str | os.PathLike[str]
Metrics = Mapping[str, np.ndarray]


_FIGSIZE = (8.0, 5.0)
_DPI = 100


def _as_metrics(run: PathLike | Metrics) -> Metrics:
    """A metrics dict as given, or read from a path."""
    if isinstance(run, Mapping):
        missing = [c for c in ("step", "episode_return", "eval_mean", "eval_std") if c not in run]
        if missing:
            raise ValueError(f"metrics dict lacks the columns {missing}")
        return run
    return read_metrics(run)


def _eval_points(m: Metrics) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(steps, eval_mean, eval_min, eval_max) of the rows that hold an evaluation, sorted by step (min and max are
    NaN where the metrics have no such columns)."""
    step = np.asarray(m["step"], dtype=np.float64)
    mean = np.asarray(m["eval_mean"], dtype=np.float64)
    nan = np.full_like(mean, np.nan)
    low, high = (np.asarray(m.get(k, nan), dtype=np.float64) for k in ("eval_min", "eval_max"))
    keep = ~np.isnan(mean) & ~np.isnan(step)
    order = np.argsort(step[keep], kind="stable")
    return step[keep][order], mean[keep][order], low[keep][order], high[keep][order]


def _new_axes(ax: Axes | None) -> Axes:
    """`ax`, or the Axes of a new Agg-backed figure (no window, global backend untouched)."""
    if ax is not None:
        return ax
    fig = Figure(figsize=_FIGSIZE, dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _finish_curve_axes(ax: Axes, solved_at: float | None) -> None:
    if solved_at is not None:
        ax.axhline(solved_at, color="gray", linestyle="--", linewidth=1.0, label=f"solved threshold ({solved_at:g})")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small")


# ---------------------------------------------------------------------------------------------------------------
# Learning curves
# ---------------------------------------------------------------------------------------------------------------


def plot_learning_curve(
    run_dir_or_metrics: PathLike | Metrics,
    ax: Axes | None = None,
    label: str | None = None,
    *,
    solved_at: float | None = None,
) -> Axes:
    """Plot one run: the evaluation return against env steps, and every training episode's return.

    The line is `eval_mean` (the mean return of the greedy policy over the evaluation episodes), the shaded
    band spans their lowest to highest return (`eval_min` to `eval_max`; a metrics file from before those columns
    gets no band), and the faint dots are the returns of the noisy training episodes.

    Args:
        run_dir_or_metrics: a run directory, a metrics.csv path, or the dict `read_metrics` returns.
        ax: Axes to draw on; a new figure when None.
        label: name of this run in the legend (useful when several runs share `ax`).
        solved_at: if given, a dashed horizontal line at this return (e.g. -200 for Pendulum).

    Returns:
        The Axes drawn on.
    """
    m = _as_metrics(run_dir_or_metrics)
    ax = _new_axes(ax)
    prefix = f"{label}: " if label else ""

    steps, mean, low, high = _eval_points(m)
    color = None
    if steps.size:
        banded = not np.isnan(low).any()
        label = f"{prefix}eval return (mean, band: min to max over the episodes)" if banded else f"{prefix}eval return"
        (line,) = ax.plot(steps, mean, marker="o", markersize=3, label=label)
        color = line.get_color()
        if banded:
            ax.fill_between(steps, low, high, color=color, alpha=0.2, linewidth=0)

    ep_step = np.asarray(m["step"], dtype=np.float64)
    ep_return = np.asarray(m["episode_return"], dtype=np.float64)
    keep = ~np.isnan(ep_return) & ~np.isnan(ep_step)
    if keep.any():
        ax.scatter(
            ep_step[keep], ep_return[keep], s=8, alpha=0.3, color=color, label=f"{prefix}training episode return"
        )

    _finish_curve_axes(ax, solved_at)
    return ax


def plot_runs(
    run_dirs: Sequence[PathLike | Metrics],
    ax: Axes | None = None,
    label: str | None = None,
    solved_at: float | None = None,
) -> Axes:
    """Plot several runs of the same setup (e.g. different seeds): mean evaluation return and min–max band.

    The runs need not evaluate at the same steps: each run's `eval_mean` is linearly interpolated onto the
    union of all runs' evaluation steps, restricted to the range every run covers (so nothing is extrapolated).
    The line is the mean across runs at each of those steps; the band spans the lowest to the highest run.

    Args:
        run_dirs: run directories, metrics.csv paths or `read_metrics` dicts; each must hold evaluations.
        ax: Axes to draw on; a new figure when None.
        label: name of this group of runs in the legend.
        solved_at: if given, a dashed horizontal line at this return.

    Returns:
        The Axes drawn on.

    Raises:
        ValueError: no runs, a run without any evaluation row, or runs whose step ranges do not overlap.
    """
    if isinstance(run_dirs, (str, os.PathLike, Mapping)):
        run_dirs = [run_dirs]
    if len(run_dirs) == 0:
        raise ValueError("plot_runs needs at least one run")
    curves = []
    for run in run_dirs:
        steps, mean, _, _ = _eval_points(_as_metrics(run))
        if steps.size == 0:
            name = "a metrics dict" if isinstance(run, Mapping) else str(run)
            raise ValueError(f"run {name} has no evaluation rows (eval_mean is empty everywhere)")
        curves.append((steps, mean))

    start = max(s[0] for s, _ in curves)
    stop = min(s[-1] for s, _ in curves)
    if start > stop:
        raise ValueError(
            f"the runs share no range of evaluation steps (latest start {start:g} > earliest end {stop:g})"
        )
    grid = np.unique(np.concatenate([s for s, _ in curves]))
    grid = grid[(grid >= start) & (grid <= stop)]
    values = np.stack([np.interp(grid, s, v) for s, v in curves])  # (runs, grid)

    n = len(curves)
    name = label or "eval return"
    ax = _new_axes(ax)
    (line,) = ax.plot(grid, values.mean(axis=0), marker="o", markersize=3, label=f"{name}: mean of {n} runs")
    ax.fill_between(
        grid,
        values.min(axis=0),
        values.max(axis=0),
        color=line.get_color(),
        alpha=0.2,
        linewidth=0,
        label=f"{name}: min–max of {n} runs",
    )
    _finish_curve_axes(ax, solved_at)
    return ax


def save_learning_curves(
    run_dirs: PathLike | Sequence[PathLike],
    out_path: PathLike,
    title: str | None = None,
    solved_at: float | None = None,
) -> Path:
    """Write a PNG of the learning curve(s) and return its path.

    One run is drawn with `plot_learning_curve` (eval mean ± std and training returns); several runs
    with `plot_runs` (mean and min–max band across runs). The image is 800 x 500 pixels (8 x 5 in at 100 dpi).

    Args:
        run_dirs: one run directory (or metrics.csv), or a list of them.
        out_path: where to write the PNG; missing parent directories are created.
        title: the figure title; by default the run directory's name, or "N runs".
        solved_at: if given, a dashed horizontal line at this return (e.g. -200 for Pendulum).
    """
    runs = [run_dirs] if isinstance(run_dirs, (str, os.PathLike)) else list(run_dirs)
    if not runs:
        raise ValueError("save_learning_curves needs at least one run directory")
    fig = Figure(figsize=_FIGSIZE, dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if len(runs) == 1:
        plot_learning_curve(runs[0], ax=ax, solved_at=solved_at)
        run = Path(runs[0]).resolve()
        default_title = run.parent.name if run.is_file() else run.name
    else:
        plot_runs(runs, ax=ax, solved_at=solved_at)
        default_title = f"{len(runs)} runs"
    ax.set_title(default_title if title is None else title)
    fig.tight_layout()
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=_DPI, format="png")
    return out


# ---------------------------------------------------------------------------------------------------------------
# Animations
# ---------------------------------------------------------------------------------------------------------------


def save_gif(frames: Sequence[np.ndarray], path: PathLike, fps: int = 20) -> Path:
    """Write frames as a looping GIF (with Pillow) and return its path.

    Args:
        frames: a non-empty sequence of (H, W, 3) uint8 RGB images, all of the same shape.
        path: the file to write; missing parent directories are created.
        fps: frames per second (each frame shows for 1000 / fps milliseconds).

    Note: GIF stores at most 256 colours per frame, and Pillow merges consecutive identical frames into one
    longer frame, so a GIF of a still scene may hold fewer frames than given (its duration is unchanged).

    Raises:
        ValueError: no frames, a frame that is not (H, W, 3) uint8, frames of different shapes, or fps <= 0.
    """
    from PIL import Image

    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if len(frames) == 0:
        raise ValueError("save_gif got no frames")
    shape = None
    images = []
    for i, frame in enumerate(frames):
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"frame {i} must be an (H, W, 3) uint8 array, got shape {a.shape} and dtype {a.dtype}")
        if shape is None:
            shape = a.shape
        elif a.shape != shape:
            raise ValueError(f"frame {i} has shape {a.shape}, but frame 0 has shape {shape}; all must match")
        images.append(Image.fromarray(np.ascontiguousarray(a)))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        out, format="GIF", save_all=True, append_images=images[1:], duration=max(1, round(1000 / fps)), loop=0
    )
    return out


def pendulum_frames(
    observations: np.ndarray,
    actions: np.ndarray | None = None,
    max_torque: float = 2.0,
    size: int = 256,
) -> list[np.ndarray]:
    """Draw a pendulum rollout, one frame per observation.

    Args:
        observations: (T, 3) array of [cos θ, sin θ, θdot] (Pendulum-v1's observation).
        actions: (T,) or (T, 1) torques applied in each of those states, drawn as an arrow; zero when None.
        max_torque: the torque that draws a full-length arrow.
        size: width and height of each frame in pixels.

    Returns:
        T frames, each an (size, size, 3) uint8 array, from `ddpg_ref.envs.pendulum.draw_pendulum`.
    """
    from ddpg_ref.envs.pendulum import draw_pendulum

    obs = np.asarray(observations, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != 3:
        raise ValueError(f"observations must be (T, 3) rows of [cos θ, sin θ, θdot], got shape {obs.shape}")
    if actions is None:
        torques = np.zeros(len(obs))
    else:
        act = np.asarray(actions, dtype=np.float64)
        if act.ndim == 2 and act.shape[1] == 1:
            act = act[:, 0]
        if act.shape != (len(obs),):
            raise ValueError(f"actions must be (T,) or (T, 1) with T = {len(obs)}, got shape {np.shape(actions)}")
        torques = act
    thetas = np.arctan2(obs[:, 1], obs[:, 0])
    return [
        draw_pendulum(float(theta), float(torque), max_torque=max_torque, size=size)
        for theta, torque in zip(thetas, torques, strict=True)
    ]


def animate_policy(
    policy: Callable[[np.ndarray], np.ndarray],
    env_id: str = "Pendulum-v1",
    seed: int = 0,
    steps: int = 200,
    path: PathLike | None = None,
    fps: int = 20,
) -> list[np.ndarray]:
    """Run one episode of `policy` and return (and optionally save as a GIF) its frames.

    Frame t shows the state the policy saw at step t and the action it chose there, so a full episode of
    `steps` steps gives `steps` frames (fewer if the episode ends first).

    Environments with a 3-number observation (cos θ, sin θ, θdot — Pendulum-v1 and ddpg_ref/PymunkPendulum-v0)
    are drawn with `pendulum_frames`, which needs no extra packages. Any other environment is rendered with
    `env.render()` in "rgb_array" mode (for gymnasium's own environments that needs pygame).

    Args:
        policy: maps an observation (np.ndarray) to an action (np.ndarray), e.g. `agent.act` without noise.
        env_id: a gymnasium id; importing `ddpg_ref.envs` registers "ddpg_ref/PymunkPendulum-v0".
        seed: the seed of `env.reset`, so the start state is reproducible.
        steps: the most steps to run.
        path: if given, the GIF is written there.
        fps: frames per second of the GIF.

    Raises:
        RuntimeError: the environment is not a pendulum and cannot render rgb_array frames.
    """
    import gymnasium as gym

    from ddpg_ref.rollout import play_episodes

    try:
        import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0)
    except ImportError:
        if env_id.startswith("ddpg_ref/"):
            raise

    probe = gym.make(env_id)
    is_pendulum = probe.observation_space.shape == (3,)
    low, high = getattr(probe.action_space, "low", None), getattr(probe.action_space, "high", None)
    shape = probe.action_space.shape
    probe.close()
    if not is_pendulum:
        try:
            gym.make(env_id, render_mode="rgb_array").close()
        except Exception as e:
            raise RuntimeError(f"cannot render {env_id!r}: gymnasium.make(render_mode='rgb_array') failed: {e}") from e

    def one_at_a_time(obs: np.ndarray) -> np.ndarray:  # play_episodes passes a batch (1, obs_dim)
        action = np.asarray(policy(np.asarray(obs[0])), dtype=np.float32).reshape(shape)
        return (np.clip(action, low, high) if low is not None and high is not None else action)[None]

    episode = play_episodes(env_id, [seed], one_at_a_time, max_steps=steps, record=True,
                            render=None if is_pendulum else (lambda env: _render_frame(env, env_id)))
    observations, actions = episode.observations[0], episode.actions[0]
    frames = [] if is_pendulum else episode.frames[0]
    if is_pendulum:
        max_torque = float(np.max(np.abs(high))) if high is not None else 2.0
        torques = np.array([float(np.ravel(a)[0]) for a in actions])
        frames = pendulum_frames(observations.astype(np.float64), torques, max_torque=max_torque)
    if path is not None:
        save_gif(frames, path, fps=fps)
    return frames


def _render_frame(env, env_id: str) -> np.ndarray:
    try:
        frame = env.render()
    except Exception as e:
        raise RuntimeError(
            f"cannot render {env_id!r} as rgb_array ({type(e).__name__}: {e}); gymnasium's classic-control "
            "rendering needs pygame, which this course does not install"
        ) from e
    frame = np.asarray(frame) if frame is not None else None
    if frame is None or frame.ndim != 3 or frame.shape[2] != 3:
        raise RuntimeError(f"cannot render {env_id!r}: env.render() gave {None if frame is None else frame.shape}")
    return frame.astype(np.uint8, copy=False)


# ---------------------------------------------------------------------------------------------------------------
# Maps of the critic and the actor
# ---------------------------------------------------------------------------------------------------------------


def _module_device(module) -> torch.device:
    import torch

    try:
        return next(module.parameters()).device
    except (StopIteration, AttributeError):
        return torch.device("cpu")


def _state_grid(n: int, max_speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ values (n,), θdot values (n,), and the (n*n, 3) observations, θ varying fastest (row = θdot index)."""
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n}")
    theta = np.linspace(-np.pi, np.pi, n)
    theta_dot = np.linspace(-max_speed, max_speed, n)
    th, td = np.meshgrid(theta, theta_dot)  # (n, n): rows follow θdot, columns follow θ
    obs = np.stack([np.cos(th), np.sin(th), td], axis=-1).reshape(-1, 3).astype(np.float32)
    return theta, theta_dot, obs


def _actions_of(actor, obs: torch.Tensor) -> torch.Tensor:
    """actor(obs) as a (B, act_dim) tensor."""
    a = actor(obs.to(_module_device(actor)))
    return a.reshape(obs.shape[0], -1)


def _heat_map(ax: Axes, values: np.ndarray, max_speed: float, **imshow_kwargs):
    im = ax.imshow(
        values, origin="lower", aspect="auto", extent=(-np.pi, np.pi, -max_speed, max_speed), **imshow_kwargs
    )
    ax.set_xlabel("θ (rad, 0 = upright)")
    ax.set_ylabel("θdot (rad/s)")
    ax.set_xticks([-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi], ["-π", "-π/2", "0", "π/2", "π"])
    return im


def plot_q_map(
    critic,
    actor=None,
    action: float | Sequence[float] | None = None,
    n: int = 101,
    max_speed: float = 8.0,
    ax: Axes | None = None,
    label: str = "Q(s, a)",
) -> Axes:
    """Heat map of the critic's Q(s, a) over the pendulum's states.

    x is the angle θ in [-π, π] (0 = upright), y the angular velocity θdot in [-max_speed, max_speed];
    each pixel is Q([cos θ, sin θ, θdot], a). The action a is the actor's choice μ(s) when `actor` is given
    (the map of what the critic thinks the current policy is worth), otherwise the constant `action` (default 0).

    Args:
        critic: a torch module, critic(obs (B, 3) float32, action (B, act_dim)) -> Q (B,).
        actor: optional torch module, actor(obs (B, 3)) -> actions (B, act_dim).
        action: the constant action used when there is no actor.
        n: grid points along each axis (the image is n x n).
        max_speed: the largest |θdot| shown (8 for Pendulum-v1).
        ax: Axes to draw on; a new figure when None.
        label: the colour bar's label (what the map shows).

    Returns:
        The Axes; the image is `ax.images[-1]`, its array (n, n) with rows following θdot.
    """
    import torch

    theta, theta_dot, obs_np = _state_grid(n, max_speed)
    device = _module_device(critic)
    with torch.no_grad():
        obs = torch.as_tensor(obs_np, device=device)
        if actor is not None:
            act = _actions_of(actor, obs).to(device=device, dtype=torch.float32)
            what = "a = μ(s)"
        else:
            const = np.asarray(0.0 if action is None else action, dtype=np.float32).reshape(1, -1)
            act_dim = int(getattr(critic, "act_dim", const.shape[1]))
            if const.shape[1] == 1 and act_dim > 1:
                const = np.repeat(const, act_dim, axis=1)
            act = torch.as_tensor(const, device=device).expand(obs.shape[0], -1)
            what = f"a = {np.array2string(const.ravel(), precision=3)}" if const.size > 1 else f"a = {const.item():g}"
        q = critic(obs, act)
    q = q.detach().float().cpu().numpy()
    if q.size != n * n:
        raise ValueError(f"critic returned {q.shape} for a batch of {n * n}; expected ({n * n},)")
    values = q.reshape(n, n)

    ax = _new_axes(ax)
    im = _heat_map(ax, values, max_speed, cmap="viridis")
    ax.figure.colorbar(im, ax=ax, label=label)
    ax.set_title(f"critic Q(s, a), {what}")
    return ax


def plot_actor_map(actor, n: int = 101, max_speed: float = 8.0, ax: Axes | None = None) -> Axes:
    """Heat map of the actor's action μ(s) over the pendulum's states (the first action dimension).

    x is θ in [-π, π] (0 = upright), y is θdot in [-max_speed, max_speed]. The colour map is diverging and
    centred at 0: one colour for counter-clockwise torque, the other for clockwise, white for none.
    Its range is the actor's action bounds when it has them (`action_scale`, `action_bias`), else the largest |a|.

    Args:
        actor: a torch module, actor(obs (B, 3) float32) -> actions (B, act_dim).
        n: grid points along each axis (the image is n x n).
        max_speed: the largest |θdot| shown.
        ax: Axes to draw on; a new figure when None.
        label: the colour bar's label (what the map shows).

    Returns:
        The Axes; the image is `ax.images[-1]`, its array (n, n) with rows following θdot.
    """
    import torch

    _, _, obs_np = _state_grid(n, max_speed)
    with torch.no_grad():
        act = _actions_of(actor, torch.as_tensor(obs_np, device=_module_device(actor)))
    values = act[:, 0].detach().float().cpu().numpy().reshape(n, n)

    scale, bias = getattr(actor, "action_scale", None), getattr(actor, "action_bias", None)
    if scale is not None and bias is not None:
        limit = float((torch.as_tensor(scale).abs() + torch.as_tensor(bias).abs()).reshape(-1)[0])
    else:
        limit = float(np.max(np.abs(values)))
    limit = limit if limit > 0 else 1.0

    ax = _new_axes(ax)
    im = _heat_map(ax, values, max_speed, cmap="RdBu_r", vmin=-limit, vmax=limit)
    ax.figure.colorbar(im, ax=ax, label="action μ(s)")
    ax.set_title("actor μ(s)")
    return ax


def show_with_sliders(draw: Callable[..., Figure], **sliders) -> None:
    """Show draw(**values), a matplotlib Figure, under ipywidgets sliders for its arguments; moving one redraws it.

    draw runs once here, at the sliders' first values. The output holds the sliders for a widget frontend (JupyterLab,
    Colab) and that first picture as a PNG for everything else (a headless run, a web page, a notebook viewer).
    Only for a notebook: it needs a running IPython kernel and ipywidgets.
    """
    import ipywidgets as widgets
    from IPython import get_ipython
    from IPython.display import display

    shown = widgets.interactive(draw, {"auto_display": True}, **sliders)
    if shown.result is None:  # draw raised: interactive shows the error inside the widget only, so raise it here
        draw(**shown.kwargs)
    picture, _ = get_ipython().display_formatter.format(shown.result)  # {"image/png": ..., "text/plain": ...}
    display({**shown._repr_mimebundle_(), **picture}, raw=True)
