"""metrics.csv: its columns, the writer (the training loop) and the reader (plots, studies), in one place.

One row is written whenever an episode ends and/or an evaluation happens; a column that does not apply to a row
(e.g. eval_mean on a row without an evaluation) is left empty.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

METRIC_FIELDS: tuple[str, ...] = (
    "step",  # env steps done so far
    "episode",  # episodes finished so far
    "episode_return",  # return of the training episode that just ended
    "eval_mean",  # mean return of the deterministic policy over the evaluation episodes
    "eval_std",  # their standard deviation
    "eval_min",  # the lowest of them
    "eval_max",  # the highest of them
    "critic_loss",  # mean critic loss since the previous row
    "actor_loss",  # mean actor loss since the previous row
    "mean_q",  # mean Q(s, a) on the sampled batches since the previous row
    "alpha",  # SAC: mean temperature since the previous row (empty for DDPG and TD3)
    "entropy",  # SAC: mean policy entropy estimate -log pi(a|s) since the previous row (empty for DDPG and TD3)
    "time_s",  # wall seconds since training began
)
UPDATE_MEANS: tuple[str, ...] = ("critic_loss", "actor_loss", "mean_q", "alpha", "entropy")  # means over updates
# Older files lack eval_min, eval_max, alpha and entropy; they are still read, those columns then hold NaN.
ADDED_LATER: tuple[str, ...] = ("eval_min", "eval_max", "alpha", "entropy")


def write_metrics(path: str | os.PathLike[str], rows: Sequence[Mapping[str, float]]) -> None:
    """Write metrics.csv afresh: the header and `rows` (dicts keyed by METRIC_FIELDS; missing keys stay empty)."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, METRIC_FIELDS)
        writer.writeheader()
        writer.writerows(rows)


def append_metrics(path: str | os.PathLike[str], row: Mapping[str, float]) -> None:
    """Add one row at the end of an existing metrics.csv (the loop does this as it goes, so a crash keeps them)."""
    with open(path, "a", newline="") as f:
        csv.DictWriter(f, METRIC_FIELDS).writerow(row)


def rows_to_columns(rows: Sequence[Mapping[str, float]]) -> dict[str, np.ndarray]:
    """Rows as the loop keeps them -> {column: float64 array}, NaN where a row lacks the column (read_metrics' form)."""
    return {key: np.array([row.get(key, np.nan) for row in rows], dtype=float) for key in METRIC_FIELDS}


def columns_to_rows(columns: Mapping[str, np.ndarray]) -> list[dict[str, float]]:
    """The inverse of rows_to_columns: NaN cells are left out of the rows."""
    n = len(columns["step"])
    return [{k: float(columns[k][i]) for k in METRIC_FIELDS if not np.isnan(columns[k][i])} for i in range(n)]


def _metrics_file(path: str | os.PathLike[str]) -> Path:
    """The metrics.csv for `path`, which is either that file or a run directory holding it."""
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.csv"
    if not p.is_file():
        raise FileNotFoundError(f"no metrics file at {p} (give a metrics.csv or a run directory that contains one)")
    return p


def read_metrics(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a run's metrics.csv into one float array per column.

    Args:
        path: a metrics.csv file, or a run directory that contains one.

    Returns:
        {column name: float64 array with one entry per row}, for every column of `METRIC_FIELDS`.
        Empty cells (a column that does not apply to that row, e.g. `eval_mean` on a row without an
        evaluation) become NaN, so `~np.isnan(m["eval_mean"])` selects the evaluation rows.

    Raises:
        FileNotFoundError: there is no such file (or the directory holds no metrics.csv).
        ValueError: the header is not `METRIC_FIELDS` (or an older one without some of ADDED_LATER, whose
            columns are then NaN), a row has the wrong number of cells,
            or a cell is not a number. The message names the file and the line.
    """
    file = _metrics_file(path)
    with open(file, newline="", encoding="utf-8-sig") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{file} is empty; expected the header {','.join(METRIC_FIELDS)}")
        header = tuple(name.strip() for name in header)
        in_order = tuple(f for f in METRIC_FIELDS if f in header) == header  # known names, in order, once each
        if not in_order or not set(METRIC_FIELDS) - set(ADDED_LATER) <= set(header):
            raise ValueError(
                f"{file} has the header {','.join(header)!r}; expected exactly {','.join(METRIC_FIELDS)!r}"
            )
        columns: list[list[float]] = [[] for _ in header]
        for row in reader:
            line = reader.line_num
            if not row:  # a blank line, e.g. at the end of the file
                continue
            if len(row) != len(header):
                raise ValueError(f"{file}, line {line}: {len(row)} cells, expected {len(header)}")
            for j, cell in enumerate(row):
                cell = cell.strip()
                if cell == "":
                    columns[j].append(math.nan)
                    continue
                try:
                    columns[j].append(float(cell))
                except ValueError:
                    raise ValueError(
                        f"{file}, line {line}: column {header[j]!r} holds {cell!r}, which is not a number"
                    ) from None
    read = {name: np.asarray(values, dtype=np.float64) for name, values in zip(header, columns, strict=True)}
    rows = len(read["step"])
    return {name: read.get(name, np.full(rows, np.nan)) for name in METRIC_FIELDS}
