"""Hidden tests of exercise 7."""

from __future__ import annotations

from autograder import checks as C
from autograder.graded.ex07_ddpg import NETS, as_batch, probe_weight_set, ref_agent, ref_batches, student_agent
from autograder.registry import graded

EX = "ex07"
GAMMA, TAU = 0.99, 0.3


@graded(EX, 1, "ddpg_update with gamma = 0.99 and tau = 0.3 on batches of 32 matches the reference", hidden=True,
        hint="Use the gamma and tau you are given, and the batch size of the batch.")
class test_update_other_settings:
    def reference():
        from ddpg_ref.config import DDPGConfig

        config = DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=2e-3, gamma=GAMMA, tau=TAU, batch_size=32,
                            device="cpu")
        weights, batches = probe_weight_set(50), ref_batches(seed=3, n=128, batch=32, count=2)
        ref = ref_agent(weights, config)
        for b in batches:
            ref.update(as_batch(b))
        nets = {"critic": ref.critics[0], "actor": ref.actor, "critic_target": ref.critic_targets[0],
                "actor_target": ref.actor_target}
        return {"weights": weights, "batches": batches}, {name: C.params(n) for name, n in nets.items()}

    def run(m, given):
        agent = student_agent(m, given["weights"])
        for b in given["batches"]:
            m.ddpg_update(agent, as_batch(b), GAMMA, TAU)
        return {name: C.params(getattr(agent, name)) for name in NETS}

    def judge(got, given, expected):
        for name in NETS:
            diff = C.max_diff(got[name], expected[name])
            if diff > 1e-5:
                C.fail(f"after two updates with gamma={GAMMA}, tau={TAU} agent.{name} differs from the reference's "
                       f"by up to {diff:.3g}")
