"""The columns of metrics.csv, shared by the writer (train.py) and the readers (plots.py).

One row is written whenever an episode ends and/or an evaluation happens; a column that does not apply to a row
(e.g. eval_mean on a row without an evaluation) is left empty.
"""

METRIC_FIELDS: tuple[str, ...] = (
    "step",  # env steps done so far
    "episode",  # episodes finished so far
    "episode_return",  # return of the training episode that just ended
    "eval_mean",  # mean return of the deterministic policy over the evaluation episodes
    "eval_std",  # their standard deviation
    "critic_loss",  # mean critic loss since the previous row
    "actor_loss",  # mean actor loss since the previous row
    "mean_q",  # mean Q(s, a) on the sampled batches since the previous row
    "time_s",  # wall seconds since training began
)
