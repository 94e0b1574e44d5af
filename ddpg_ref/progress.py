"""Training progress for whoever watches: a live bar in a terminal or a notebook, one line per evaluation in a log.

A bar redraws itself with carriage returns; written to a file or a CI log that becomes one line of many kilobytes.
So Progress draws tqdm.auto's bar (a widget in JupyterLab and Colab, text in a terminal) only where a person is
looking at it, a terminal or a notebook kernel, and otherwise prints one plain line per evaluation:

    ddpg Pendulum-v1 seed 0 (stacked engine): step 1000/10000, 5 episodes, return -1234, eval -1100 +- 50, 3 s
"""

from __future__ import annotations

import sys
from typing import TextIO

from tqdm.auto import tqdm


def in_notebook() -> bool:
    """True inside a Jupyter kernel (JupyterLab, Colab, nbclient), where tqdm.auto draws a widget."""
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


class Progress:
    """The loop's progress: a bar (mode "bar"), a line per evaluation (mode "lines"), or nothing (enabled=False).

    mode None picks "bar" in a notebook or when `stream` is a terminal, else "lines".
    """

    def __init__(self, total: int, initial: int, desc: str, enabled: bool = True, mode: str | None = None,
                 stream: TextIO | None = None):  # fmt: skip
        self.stream = stream or sys.stderr
        self.desc, self.total = desc, total
        if mode is None:
            mode = "bar" if in_notebook() or self.stream.isatty() else "lines"
        self.mode = mode if enabled else "off"
        self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, desc=desc, file=self.stream,
                        disable=self.mode != "bar")  # fmt: skip
        self.last_return: float | None = None

    def step(self) -> None:
        self.bar.update(1)

    def episode_ended(self, mean_return: float, last_eval: float | None) -> None:
        self.last_return = mean_return
        self.bar.set_postfix_str(f"return {mean_return:.0f}" + (f", eval {last_eval:.0f}" if last_eval is not None
                                                                else ""), refresh=False)  # fmt: skip

    def evaluated(self, step: int, episodes: int, eval_mean: float, eval_std: float, seconds: float) -> None:
        """One line in "lines" mode: where training stands at an evaluation."""
        if self.mode != "lines":
            return
        ret = f", return {self.last_return:.0f}" if self.last_return is not None else ""
        print(f"{self.desc}: step {step}/{self.total}, {episodes} episodes{ret}, eval {eval_mean:.0f} +- "
              f"{eval_std:.0f}, {seconds:.0f} s", file=self.stream, flush=True)  # fmt: skip

    def close(self) -> None:
        self.bar.close()
