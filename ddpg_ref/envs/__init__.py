"""Environments of the course, registered with gymnasium on import.

``gymnasium.make("ddpg_ref/PymunkPendulum-v0", integrator="physical" | "gym", substeps=10, render_mode="rgb_array")``
gives a Pymunk pendulum with Pendulum-v1's spaces, reward, start states and 200-step time limit.
"""

import gymnasium

from ddpg_ref.envs.pendulum import PymunkPendulumEnv, draw_pendulum

PENDULUM_ID = "ddpg_ref/PymunkPendulum-v0"

if PENDULUM_ID not in gymnasium.registry:  # re-importing (autoreload, importlib.reload) must not re-register
    gymnasium.register(
        id=PENDULUM_ID,
        entry_point="ddpg_ref.envs.pendulum:PymunkPendulumEnv",
        max_episode_steps=200,
    )

__all__ = ["PENDULUM_ID", "PymunkPendulumEnv", "draw_pendulum"]
