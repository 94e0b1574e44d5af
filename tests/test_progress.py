"""Training progress: a live bar where someone watches (a terminal, a notebook kernel), one line per evaluation in a
log, so `make demo > log` and CI output are readable lines, not kilobytes of carriage returns."""

import io
import subprocess
import sys
import types

from ddpg_ref.progress import Progress, in_notebook


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_gets_one_line_per_evaluation_and_no_carriage_return():
    log = io.StringIO()
    progress = Progress(100, 0, "ddpg test", stream=log)
    assert progress.mode == "lines"
    for step in range(1, 101):
        progress.step()
        if step % 50 == 0:
            progress.episode_ended(-1000.0 + step, None)
            progress.evaluated(step, step // 50, -900.0 + step, 10.0, 1.0)
    progress.close()
    text = log.getvalue()
    assert "\r" not in text and text.splitlines() == [
        "ddpg test: step 50/100, 1 episodes, return -950, eval -850 +- 10, 1 s",
        "ddpg test: step 100/100, 2 episodes, return -900, eval -800 +- 10, 1 s",
    ]


def test_a_terminal_gets_the_bar_and_nothing_when_disabled():
    terminal = Terminal()
    progress = Progress(10, 0, "bar", stream=terminal)
    assert progress.mode == "bar"
    for _ in range(10):
        progress.step()
    progress.evaluated(10, 1, -1.0, 0.0, 1.0)  # the bar shows it; no extra line
    progress.close()
    assert "\r" in terminal.getvalue() and "10/10" in terminal.getvalue() and "eval -1 +-" not in terminal.getvalue()
    quiet = io.StringIO()
    off = Progress(10, 0, "off", enabled=False, stream=quiet)
    off.step()
    off.evaluated(1, 0, -1.0, 0.0, 1.0)
    off.close()
    assert off.mode == "off" and quiet.getvalue() == ""


def test_a_notebook_kernel_is_recognised(monkeypatch):
    assert not in_notebook()
    shell = types.SimpleNamespace(config={"IPKernelApp": {}})
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: shell))
    assert in_notebook() and Progress(5, 0, "nb", stream=io.StringIO()).mode == "bar"


def test_the_command_line_writes_lines_to_a_log(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "ddpg_ref", "train", "--steps", "300", "--out", str(tmp_path / "run"), "--set",
         "learning_starts=100", "--set", "eval_every=100", "--set", "eval_episodes=2", "--set", "hidden=16,16",
         "--set", "batch_size=16"],
        capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    lines = [line for line in out.stderr.splitlines() if line.startswith("ddpg Pendulum-v1 seed 0")]
    assert "\r" not in out.stderr + out.stdout and [line.split(",")[0][-12:] for line in lines] == [
        "step 100/300", "step 200/300", "step 300/300"]  # fmt: skip
