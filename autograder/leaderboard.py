"""The opt-in leaderboard: the student's own ex07 loop trains DDPG on Pendulum-v1 with a fixed budget and seed.

Off unless the instructor builds the Gradescope autograder with `make gradescope LEADERBOARD=1` (gradescope.json
then says "leaderboard": true). It is a test worth 0 points, ex07.leaderboard, that the grader runs only when it is
asked for by name (registry.OPTIONAL_TESTS), in the same sandbox and limits as every other test. It trains in
chunks of EVAL_EVERY env steps with the student's train() (passing the agent, buffer and noise back in, so that
learning goes on), and after each chunk evaluates the greedy policy, with the student's select_action, on the same
EVAL_EPISODES fixed start states for everyone. Gradescope shows two columns:

    steps to -200   env steps until the greedy evaluation first reaches a mean return of -200 (lower is better;
                    the budget + EVAL_EVERY if it never does)
    final return    the greedy evaluation's mean return at the end of the budget (higher is better)

The numbers come from the student's own process, like everything a test's run() returns: a submission could forge
them. They give no points, and the leaderboard is for fun and comparison, not for grading.
"""

from __future__ import annotations

import time

import numpy as np

from autograder import checks as C
from autograder.registry import graded

STEPS = 10_000  # the training budget, env steps
EVAL_EVERY = 1_000  # env steps between greedy evaluations (a multiple of Pendulum-v1's 200-step episodes)
EVAL_EPISODES = 10
EVAL_SEED = 2_000_000  # evaluation episode i starts from reset(seed=EVAL_SEED + i)
SEED = 0
SOLVED = -200.0  # the mean greedy return that counts as swung up and balanced
ENV_ID = "Pendulum-v1"
TIMEOUT = 480.0  # seconds: Gradescope's half vCPU trains the answer key's loop in about a minute


def greedy_returns(m, agent, episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED) -> list[float]:
    """Returns of the student's noiseless policy (m.select_action) from fixed start states, all episodes side by side
    (every agent is compared on the same starts: episode i is reset with seed + i)."""
    from ddpg_ref.rollout import play_episodes

    def policy(observations: np.ndarray) -> np.ndarray:  # (episodes, obs_dim) -> (episodes, act_dim)
        return np.stack([np.asarray(m.select_action(agent, obs)) for obs in observations])

    return play_episodes(ENV_ID, [seed + i for i in range(episodes)], policy).returns.tolist()


@graded("ex07", 0, f"leaderboard: your DDPG on {ENV_ID}, {STEPS} steps, seed {SEED} (0 points)", timeout=TIMEOUT,
        optional=True)
class test_leaderboard:
    def run(m, given):
        from ddpg_ref.config import preset

        started = time.process_time()
        config = preset("pendulum", device="cpu")
        agent = buffer = None
        noise = m.make_noise(config, 1, seed=SEED)
        curve = []
        for chunk in range(STEPS // EVAL_EVERY):
            # later chunks go on from where the last stopped: no second warm-up of random actions
            part = config if chunk == 0 else config.replace(learning_starts=0)
            out = m.train(part, env_id=ENV_ID, steps=EVAL_EVERY, seed=SEED + chunk, noise=noise, agent=agent,
                          buffer=buffer)
            agent, buffer = out.agent, out.buffer
            curve.append(((chunk + 1) * EVAL_EVERY, float(np.mean(greedy_returns(m, agent)))))
        return {"curve": curve, "cpu_s": time.process_time() - started}

    def judge(got, given, expected):
        curve = [(int(s), float(r)) for s, r in got["curve"]]
        if not curve or not all(np.isfinite(r) for _, r in curve):
            C.fail(f"the greedy evaluations are not all finite numbers: {curve}")
        solved = next((s for s, r in curve if r >= SOLVED), STEPS + EVAL_EVERY)
        summary = ", ".join(f"{s}: {r:.0f}" for s, r in curve)
        return {
            "message": (f"greedy mean return after each {EVAL_EVERY} steps: {summary}. Steps to {SOLVED:.0f}: "
                        + (f"{solved}." if solved <= STEPS else f"not reached in {STEPS}.")
                        + f" ({float(got['cpu_s']):.0f} CPU seconds)"),
            "leaderboard": [{"name": f"steps to {SOLVED:.0f}", "value": solved, "order": "asc"},
                            {"name": "final return", "value": round(curve[-1][1], 1), "order": "desc"}],
        }
