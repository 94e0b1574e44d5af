"""Tests of ddpg_ref.plots: metrics reading, learning-curve PNGs, GIFs, Q/actor maps and policy animation."""

from __future__ import annotations

import importlib
import math
import sys
import types

import numpy as np
import pytest
import torch
from PIL import Image
from torch import nn

from ddpg_ref import plots
from ddpg_ref.metrics import ADDED_LATER, METRIC_FIELDS

HEADER = "step,episode,episode_return,eval_mean,eval_std,critic_loss,actor_loss,mean_q,time_s"


def write_run(directory, rows: list[str]):
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "metrics.csv").write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return directory


def fake_run(directory, offset: float = 0.0, eval_every: int = 400, steps: int = 2000):
    """A plausible run: an episode every 200 steps, an evaluation every `eval_every` steps."""
    rows = []
    for episode, step in enumerate(range(200, steps + 1, 200), start=1):
        ret = -1500 + step * 0.6 + offset
        ev = f"{-1400 + step * 0.6 + offset:.1f},{20.0:.1f}" if step % eval_every == 0 else ","
        losses = "," if step < 600 else f"{1.0 / step:.5f},{-step / 100:.3f}"
        q = "" if step < 600 else f"{-step / 50:.2f}"
        rows.append(f"{step},{episode},{ret:.1f},{ev},{losses},{q},{step / 1000:.3f}")
    return write_run(directory, rows)


@pytest.fixture
def draw_pendulum_available(monkeypatch):
    """Make `ddpg_ref.envs.pendulum.draw_pendulum` importable, with a stand-in while the real one is not written."""
    try:
        from ddpg_ref.envs.pendulum import draw_pendulum  # noqa: F401

        return "real"
    except ImportError:
        pass

    def fake_draw(theta: float, torque: float = 0.0, max_torque: float = 2.0, size: int = 256) -> np.ndarray:
        frame = np.zeros((size, size, 3), dtype=np.uint8)
        col = int((theta + math.pi) / (2 * math.pi) * (size - 1))
        frame[:, col] = 255
        frame[0, 0, 0] = int(127 + 127 * np.clip(torque / max_torque, -1, 1))
        return frame

    fake = types.ModuleType("ddpg_ref.envs.pendulum")
    fake.draw_pendulum = fake_draw
    try:
        importlib.import_module("ddpg_ref.envs")
    except ImportError:
        monkeypatch.setitem(sys.modules, "ddpg_ref.envs", types.ModuleType("ddpg_ref.envs"))
    monkeypatch.setitem(sys.modules, "ddpg_ref.envs.pendulum", fake)
    return "stand-in"


# --------------------------------------------------------------------------------------------- read_metrics


def test_read_metrics_values_and_nans(tmp_path):
    write_run(
        tmp_path,
        [
            "200,1,-1200.5,,,,,,0.5",
            "400,2,-1100.0,-1050.0,12.5,0.25,-3.5,-4.0,1.25",
            "500,,,-900.0,5.0,0.2,-3.0,-3.5,1.5",
        ],
    )
    for source in (tmp_path, tmp_path / "metrics.csv", str(tmp_path)):
        m = plots.read_metrics(source)  # a file from before SAC's columns: they read as NaN
        assert list(m) == list(METRIC_FIELDS)  # a file from before the later columns: they read as NaN
        assert HEADER.split(",") == [f for f in METRIC_FIELDS if f not in ADDED_LATER]
        assert all(np.isnan(m[column]).all() for column in ADDED_LATER)
        assert all(a.dtype == np.float64 and a.shape == (3,) for a in m.values())
        np.testing.assert_array_equal(m["step"], [200, 400, 500])
        np.testing.assert_array_equal(m["episode_return"][:2], [-1200.5, -1100.0])
        assert np.isnan(m["episode_return"][2]) and np.isnan(m["episode"][2])
        assert np.isnan(m["eval_mean"][0]) and np.isnan(m["eval_std"][0])
        np.testing.assert_array_equal(m["eval_mean"][1:], [-1050.0, -900.0])
        assert np.isnan(m["critic_loss"][0]) and m["critic_loss"][1] == 0.25
        assert m["time_s"][1] == 1.25


def test_read_metrics_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="metrics.csv"):
        plots.read_metrics(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metrics.csv").write_text("step,episode,return\n1,2,3\n")
    with pytest.raises(ValueError, match=r"bad.metrics\.csv.*header"):
        plots.read_metrics(bad)
    (bad / "metrics.csv").write_text(HEADER + "\n1,1,abc,,,,,,0.1\n")
    with pytest.raises(ValueError, match="line 2.*episode_return"):
        plots.read_metrics(bad)
    (bad / "metrics.csv").write_text(HEADER + "\n1,1,2\n")
    with pytest.raises(ValueError, match="line 2"):
        plots.read_metrics(bad)


# --------------------------------------------------------------------------------------------- learning curves


def test_plot_learning_curve_draws_eval_and_episodes(tmp_path):
    run = fake_run(tmp_path / "run")
    ax = plots.plot_learning_curve(run, label="seed 0")
    line = ax.get_lines()[0]
    m = plots.read_metrics(run)
    keep = ~np.isnan(m["eval_mean"])
    np.testing.assert_array_equal(line.get_xdata(), m["step"][keep])
    np.testing.assert_array_equal(line.get_ydata(), m["eval_mean"][keep])
    assert len(ax.collections) == 1  # the episode dots; this older file has no eval_min, eval_max: no band
    assert len(ax.get_lines()) == 1  # no threshold line unless asked
    ax2 = plots.plot_learning_curve(run, solved_at=-200)
    assert len(ax2.get_lines()) == 2
    assert np.all(np.asarray(ax2.get_lines()[1].get_ydata()) == -200)
    assert ax.get_xlabel() and ax.get_ylabel()


def test_plot_runs_mean_and_band(tmp_path):
    runs = [fake_run(tmp_path / f"s{i}", offset=100.0 * i) for i in range(3)]
    ax = plots.plot_runs(runs, label="DDPG")
    line = ax.get_lines()[0]
    m0 = plots.read_metrics(runs[0])
    expected = m0["eval_mean"][~np.isnan(m0["eval_mean"])] + 100.0  # mean of offsets 0, 100, 200
    np.testing.assert_allclose(line.get_ydata(), expected)
    labels = ax.get_legend_handles_labels()[1]
    assert any("3 runs" in text and "min–max" in text for text in labels)
    assert any("mean of 3 runs" in text for text in labels)


def test_plot_runs_interpolates_onto_common_steps(tmp_path):
    a = write_run(tmp_path / "a", ["100,1,-5,0.0,0,,,,1", "300,2,-5,2.0,0,,,,2"])
    b = write_run(tmp_path / "b", ["200,1,-5,4.0,0,,,,1", "400,2,-5,4.0,0,,,,2"])
    line = plots.plot_runs([a, b]).get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), [200, 300])  # union of steps, inside both runs' range
    np.testing.assert_allclose(line.get_ydata(), [(1.0 + 4.0) / 2, (2.0 + 4.0) / 2])
    empty = write_run(tmp_path / "c", ["100,1,-5,,,,,,1"])
    with pytest.raises(ValueError, match="no evaluation"):
        plots.plot_runs([a, empty])


@pytest.mark.parametrize("n_runs", [1, 3])
def test_save_learning_curves_writes_png(tmp_path, n_runs):
    runs = [fake_run(tmp_path / f"seed{i}", offset=50.0 * i) for i in range(n_runs)]
    out = tmp_path / "figs" / "nested" / "curve.png"
    arg = runs[0] if n_runs == 1 else runs
    result = plots.save_learning_curves(arg, out, title="test", solved_at=-200)
    assert result == out and out.stat().st_size > 1000
    with Image.open(out) as im:
        assert im.format == "PNG"
        assert im.size == (800, 500)


# --------------------------------------------------------------------------------------------- GIFs


def test_save_gif_round_trip(tmp_path):
    frames = []
    for i in range(6):
        f = np.zeros((32, 48, 3), dtype=np.uint8)
        f[:, i * 8 : (i + 1) * 8] = (255, 40 * i, 0)
        frames.append(f)
    out = plots.save_gif(frames, tmp_path / "sub" / "a.gif", fps=10)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.size == (48, 32)
        assert im.n_frames == len(frames)
        assert im.info["duration"] == 100
        assert im.info.get("loop") == 0


@pytest.mark.parametrize(
    "frames",
    [
        [],
        [np.zeros((8, 8, 3), dtype=np.float32)],
        [np.zeros((8, 8), dtype=np.uint8)],
        [np.zeros((8, 8, 4), dtype=np.uint8)],
        [np.zeros((8, 8, 3), dtype=np.uint8), np.zeros((8, 9, 3), dtype=np.uint8)],
    ],
)
def test_save_gif_rejects_bad_frames(tmp_path, frames):
    with pytest.raises(ValueError):
        plots.save_gif(frames, tmp_path / "bad.gif")
    assert not (tmp_path / "bad.gif").exists()


def test_pendulum_frames(draw_pendulum_available):
    theta = np.array([0.0, 1.0, -2.0, 3.0])
    obs = np.stack([np.cos(theta), np.sin(theta), np.zeros(4)], axis=1)
    frames = plots.pendulum_frames(obs, np.array([[0.0], [1.0], [-2.0], [0.5]]), size=64)
    assert len(frames) == 4
    assert all(f.shape == (64, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[2])  # different angles draw differently
    with pytest.raises(ValueError):
        plots.pendulum_frames(obs, np.zeros(3))


# --------------------------------------------------------------------------------------------- Q and actor maps


class SpeedCritic(nn.Module):
    """Q(s, a) = -θdot² - (a - 1)², so the best states are the middle row and the best action is 1."""

    def __init__(self):
        super().__init__()
        self.dummy = nn.Parameter(torch.zeros(()))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        assert obs.shape[1] == 3 and action.shape == (obs.shape[0], 1) and obs.dtype == torch.float32
        return -(obs[:, 2] ** 2) - (action[:, 0] - 1.0) ** 2 + 0 * self.dummy


class SinActor(nn.Module):
    """μ(s) = 2 sin θ: positive for θ > 0, negative for θ < 0."""

    def __init__(self):
        super().__init__()
        self.dummy = nn.Parameter(torch.zeros(()))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return 2.0 * obs[:, 1:2] + 0 * self.dummy


def test_plot_q_map_constant_action():
    n = 21
    ax = plots.plot_q_map(SpeedCritic(), n=n, max_speed=4.0)
    q = np.asarray(ax.images[-1].get_array())
    assert q.shape == (n, n)
    assert np.all(q.argmax(axis=0) == n // 2)  # θdot = 0 is the middle row
    np.testing.assert_allclose(q[n // 2], -1.0, atol=1e-5)  # a = 0 costs (0 - 1)² = 1
    np.testing.assert_allclose(q[0], -16.0 - 1.0, atol=1e-4)  # θdot = -max_speed
    assert np.allclose(q, q[:, :1])  # nothing depends on θ
    assert ax.figure.axes[-1].get_ylabel() == "Q(s, a)"
    q1 = np.asarray(plots.plot_q_map(SpeedCritic(), action=1.0, n=n, max_speed=4.0).images[-1].get_array())
    np.testing.assert_allclose(q1[n // 2], 0.0, atol=1e-5)


def test_plot_q_map_uses_actor():
    n = 11
    q = np.asarray(plots.plot_q_map(SpeedCritic(), actor=SinActor(), n=n).images[-1].get_array())
    theta = np.linspace(-np.pi, np.pi, n)
    np.testing.assert_allclose(q[n // 2], -((2 * np.sin(theta) - 1.0) ** 2), atol=1e-5)


def test_plot_actor_map():
    n = 31
    ax = plots.plot_actor_map(SinActor(), n=n)
    a = np.asarray(ax.images[-1].get_array())
    assert a.shape == (n, n)
    theta = np.linspace(-np.pi, np.pi, n)
    np.testing.assert_allclose(a[0], 2 * np.sin(theta), atol=1e-5)  # columns follow θ
    assert np.allclose(a, a[:1])  # rows (θdot) do not matter to this actor
    lo, hi = ax.images[-1].get_clim()
    assert lo == -hi  # diverging map centred at 0


# --------------------------------------------------------------------------------------------- animate_policy


def zero_policy(obs: np.ndarray) -> np.ndarray:
    return np.zeros(1, dtype=np.float32)


def test_animate_policy_pymunk_pendulum(tmp_path):
    try:
        import gymnasium as gym

        import ddpg_ref.envs  # noqa: F401
        from ddpg_ref.envs.pendulum import draw_pendulum  # noqa: F401

        gym.spec("ddpg_ref/PymunkPendulum-v0")
    except Exception as e:  # the environment is written by someone else and may not exist yet
        pytest.skip(f"ddpg_ref.envs is not ready: {e}")
    frames = plots.animate_policy(zero_policy, "ddpg_ref/PymunkPendulum-v0", seed=3, steps=30, path=tmp_path / "p.gif")
    assert len(frames) == 30
    assert all(f.dtype == np.uint8 and f.ndim == 3 and f.shape == frames[0].shape for f in frames)
    assert (tmp_path / "p.gif").stat().st_size > 0


def test_animate_policy_gym_pendulum(tmp_path, draw_pendulum_available):
    frames = plots.animate_policy(zero_policy, "Pendulum-v1", seed=0, steps=25, path=tmp_path / "g.gif", fps=25)
    assert len(frames) == 25
    assert all(f.dtype == np.uint8 and f.shape == frames[0].shape and f.shape[2] == 3 for f in frames)
    with Image.open(tmp_path / "g.gif") as im:
        assert im.n_frames >= 2  # the pendulum swings, so the frames differ


def test_animate_policy_other_env_without_renderer():
    try:
        import pygame  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match="MountainCarContinuous-v0"):
            plots.animate_policy(zero_policy, "MountainCarContinuous-v0", steps=3)
    else:
        frames = plots.animate_policy(zero_policy, "MountainCarContinuous-v0", steps=3)
        assert len(frames) == 3


def test_the_learning_curve_band_spans_the_evaluation_episodes_and_never_passes_their_best(tmp_path):
    # Returns near 0 with a large spread: mean + std would rise above 0, which no Pendulum return can.
    rows = {"step": np.array([100.0, 200.0]), "episode": np.array([1.0, 2.0]), "episode_return": np.array([np.nan] * 2),
            "eval_mean": np.array([-150.0, -20.0]), "eval_std": np.array([100.0, 30.0]),
            "eval_min": np.array([-400.0, -90.0]), "eval_max": np.array([-5.0, -1.0])}  # fmt: skip
    metrics = {key: rows.get(key, np.full(2, np.nan)) for key in METRIC_FIELDS}
    ax = plots.plot_learning_curve(metrics)
    band = ax.collections[0].get_paths()[0].vertices
    assert band[:, 1].max() == pytest.approx(-1.0) and band[:, 1].min() == pytest.approx(-400.0)
    assert "min to max" in ax.get_legend_handles_labels()[1][0]
    old = {key: value for key, value in metrics.items() if key not in ("eval_min", "eval_max")}
    old |= {"eval_min": np.full(2, np.nan), "eval_max": np.full(2, np.nan)}
    assert not plots.plot_learning_curve(old).collections  # no band it cannot draw truly
