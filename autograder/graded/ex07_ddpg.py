"""Exercise 7: DDPG's pieces one by one, the update (against ddpg_ref's, with diagnostics) and the loop step by step.

The update is checked on the grader's probe networks (autograder.probes), so that it does not depend on exercise 3:
the grading process runs ddpg_ref's own DDPGAgent.update on the same probes, weights and batches, and the same update
with each classic mistake injected, so that a wrong update is told which mistake reproduces its numbers.

The loop is checked by its trace (autograder.trace): train() runs on the grader's env, noise, buffer and update, with
a fixed probe actor, and every event (the actions executed, the transitions stored, resets, noise draws, updates) is
compared with the reference loop's, step by step; the first difference is named.
"""

from __future__ import annotations

import numpy as np
import torch

from autograder import checks as C
from autograder import trace as T
from autograder.probes import ProbeActor, ProbeCritic, loaded, probe_weights
from autograder.registry import graded
from ddpg_ref.buffer import Batch
from ddpg_ref.config import DDPGConfig

EX = "ex07"
CONFIG = DDPGConfig(hidden=(32, 32), actor_lr=1e-3, critic_lr=1e-2, gamma=0.95, tau=0.05, batch_size=16,
                    buffer_size=1000, device="cpu")
FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated")
NETS = ("critic", "actor", "critic_target", "actor_target")
TRACE = DDPGConfig(hidden=(16, 16), batch_size=16, buffer_size=1000, learning_starts=70, device="cpu")
TRACE_STEPS, TRACE_SEED, NOISE_SEED = 200, 3, 11
EVAL_EPISODES, EVAL_SEED = 3, 500
SMOKE = DDPGConfig(hidden=(16, 16), batch_size=32, buffer_size=1000, learning_starts=100, device="cpu")
SMOKE_STEPS = 130
LOOP_TIMEOUT = 30.0
ATOL = 1e-4  # trace values: the reference's are computed on another CPU (fixtures)


def ref_batches(seed: int = 0, n: int = 64, batch: int = 16, count: int = 3) -> list[dict]:
    """`count` minibatches sampled by ddpg_ref's ReplayBuffer from n random transitions, as arrays."""
    from ddpg_ref.buffer import ReplayBuffer

    rng = np.random.default_rng(seed)
    buffer = ReplayBuffer(n, 3, 1, seed=seed)
    for _ in range(n):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, size=1), rng.normal(), rng.normal(size=3), rng.random() < 0.2)
    return [{f: getattr(b, f).numpy() for f in FIELDS} for b in (buffer.sample(batch) for _ in range(count))]


def as_batch(arrays: dict) -> Batch:
    return Batch(*(torch.as_tensor(np.asarray(arrays[f], dtype=np.float32)) for f in FIELDS))


def probe_nets(weights: dict, low=(-2.0,), high=(2.0,), frozen: bool = True) -> dict:
    """The four probe networks of an update test, from their weights (targets frozen unless frozen=False)."""
    nets = {
        "actor": loaded(ProbeActor(3, len(low), low, high), weights["actor"]),
        "critic": loaded(ProbeCritic(3, len(low)), weights["critic"]),
        "actor_target": loaded(ProbeActor(3, len(low), low, high), weights["actor_target"]),
        "critic_target": loaded(ProbeCritic(3, len(low)), weights["critic_target"]),
    }
    for name in ("actor_target", "critic_target"):
        nets[name].requires_grad_(not frozen)
    return nets


def probe_weight_set(seed: int, act_dim: int = 1) -> dict:
    actor, critic = ProbeActor(3, act_dim, (-1.0,) * act_dim, (1.0,) * act_dim), ProbeCritic(3, act_dim)
    return {"actor": probe_weights(actor, seed), "critic": probe_weights(critic, seed + 1),
            "actor_target": probe_weights(actor, seed + 2), "critic_target": probe_weights(critic, seed + 3)}


def holding(config: DDPGConfig, actor, critics: list, actor_target, critic_targets: list):
    """ddpg_ref's DDPGAgent holding these networks, with plain Adam optimisers (as the student's get)."""
    from ddpg_ref.agent import DDPGAgent

    nets = {"actor": actor, "critics": critics, "actor_target": actor_target, "critic_targets": critic_targets}
    groups = {"actor_optimizer": ([actor], config.actor_lr), "critic_optimizer": (critics, config.critic_lr)}
    adams = {name: torch.optim.Adam([p for net in group for p in net.parameters()], lr=lr)
             for name, (group, lr) in groups.items()}  # fmt: skip
    return DDPGAgent(3, 1, [-2.0], [2.0], config, **nets, **adams)


def ref_agent(weights: dict, config: DDPGConfig = CONFIG):
    """ddpg_ref's DDPGAgent holding the probe networks, with plain Adam optimisers (as the student's get)."""
    nets = probe_nets(weights)
    return holding(config, nets["actor"], [nets["critic"]], nets["actor_target"], [nets["critic_target"]])


def student_agent(m, weights: dict, low=(-2.0,), high=(2.0,), frozen: bool = True, config: DDPGConfig = CONFIG):
    """The submission's Agent holding the probe networks, with fresh Adam optimisers."""
    nets = probe_nets(weights, low, high, frozen)
    return m.Agent(
        actor=nets["actor"], critic=nets["critic"], actor_target=nets["actor_target"],
        critic_target=nets["critic_target"],
        actor_optimizer=torch.optim.Adam(nets["actor"].parameters(), lr=config.actor_lr),
        critic_optimizer=torch.optim.Adam(nets["critic"].parameters(), lr=config.critic_lr),
        action_low=np.array(low, dtype=np.float32), action_high=np.array(high, dtype=np.float32),
    )


# ---- the update, and what each classic mistake does to it ----------------------------------------------------------

# The mistakes a wrong ddpg_update is matched against (computed in reference(): each one's numbers), and what to say.
UPDATE_MISTAKES = {
    "online_target": "the TD target was computed from the ONLINE actor and critic: y bootstraps from the target "
                     "networks Q'(s', mu'(s')), which move slowly (that is what keeps the regression stable)",
    "actor_first": "the actor stepped BEFORE the critic: the actor must follow the critic just updated on this "
                   "batch (critic step first, then the actor step)",
    "targets_before_actor": "the targets were soft-updated before the actor's step: they follow the online networks "
                            "after BOTH steps of the update",
    "targets_first": "the targets were soft-updated before the critic and actor steps: they follow the online "
                     "networks after both steps of the update",
    "no_zero_grad": "the gradients accumulate from one update to the next (and the actor's loss leaves gradient on "
                    "the critic): each optimiser's gradients must be cleared before its backward()",
    "no_critic_zero_grad": "the critic's gradients accumulate (its previous update's, and those the actor's loss "
                           "left on it): clear the critic optimiser's gradients before the critic's backward()",
    "no_actor_zero_grad": "the actor's gradients accumulate from one update to the next: clear the actor "
                          "optimiser's gradients before the actor's backward()",
    "tau_swapped": "the soft update weighs the networks the wrong way round: theta' <- tau theta + (1 - tau) theta', "
                   "so a small tau means a target that moves a little",
    "no_gamma": "the TD target is not discounted (gamma is missing): y = r + gamma (1 - d) Q'(s', mu'(s'))",
    "no_mask": "the TD target bootstraps through terminal states: (1 - terminated) must cut Q'(s', mu'(s'))",
    "actor_target_critic": "the actor's loss used the TARGET critic: the actor climbs the online critic Q(s, mu(s))",
    "no_soft_update": "the target networks never moved: soft-update both after the actor step",
}


def _run_updates(m, given: dict, gamma: float, tau: float) -> dict:
    agent = student_agent(m, given["weights"], frozen=False)  # targets that could take gradient, if it reached them
    out = []
    for b in given["batches"]:
        info = m.ddpg_update(agent, as_batch(b), gamma, tau)
        out.append({"info": C.seen(info), **{name: C.params(getattr(agent, name)) for name in NETS}})
    target_grads = [name for name in ("actor_target", "critic_target")
                    if any(p.grad is not None for p in getattr(agent, name).parameters())]
    return {"steps": out, "target_grads": target_grads}


def _matching_mistake(steps: list[dict], variants: dict) -> str | None:
    for name, theirs in variants.items():
        if all(C.max_diff(steps[-1][n], theirs[-1][n]) <= 1e-5 for n in NETS):  # (the fixtures keep the last update)
            return name
    return None


def judge_updates(got: dict, expected: dict, what: str) -> None:
    steps = got["steps"]
    for mine in steps:
        info = mine["info"]
        if info.kind != "mapping" or not {"critic_loss", "actor_loss"} <= set(info.keys or []):
            C.fail(f"ddpg_update returned {C.fmt(info)}; return a dict with the floats 'critic_loss' and 'actor_loss'")
        values = dict(zip(info.keys, info.items or []))
        for key in ("critic_loss", "actor_loss"):
            if values.get(key) is not None and not values[key].is_number:
                C.fail(f"ddpg_update's '{key}' is {C.describe(values[key])}; return a plain float (a tensor would keep "
                       "its graph, and the batch, alive)")
    if got["target_grads"]:
        C.fail(f"after ddpg_update agent.{got['target_grads'][0]} holds gradients: the TD target is a fixed label, "
               "and no gradient may flow from the critic's loss into the target networks")
    for step, (mine, want) in enumerate(zip(steps, expected["steps"]), start=1):
        diffs = {name: C.max_diff(mine[name], want[name]) for name in NETS}
        if max(diffs.values()) <= 1e-5:
            continue
        mistake = _matching_mistake(steps, expected["variants"])
        if mistake:
            C.fail(f"{what}: after update {step} your networks differ from the reference's, and they are exactly what "
                   f"this mistake gives: {UPDATE_MISTAKES[mistake]}")
        first = next(name for name in NETS if diffs[name] > 1e-5)
        C.fail(f"{what}: after update {step} agent.{first} differs from the reference's by up to {diffs[first]:.3g} "
               f"(critic {diffs['critic']:.2g}, actor {diffs['actor']:.2g}, critic_target "
               f"{diffs['critic_target']:.2g}, actor_target {diffs['actor_target']:.2g}); none of the usual mistakes "
               "(online target, step order, zero_grad, tau, gamma, mask) gives these numbers")
    for step, (mine, loss) in enumerate(zip(steps, expected["losses"]), start=1):
        values = dict(zip(mine["info"].keys, mine["info"].items))
        for key in ("critic_loss", "actor_loss"):
            if abs(C.number(values[key], key) - loss[key]) > 1e-5:
                C.fail(f"{what}: the networks are right, but update {step} returned {key} = "
                       f"{C.number(values[key], key):.6g}; the reference's loss on that batch is {loss[key]:.6g} "
                       "(the loss the step minimised, computed before the step)")


# ---- the tests ------------------------------------------------------------------------------------------------------

@graded(EX, 2, "make_agent builds the agent from your own Actor, Critic and make_target, with one Adam each",
        hint="DDPG learns two networks, each with its own optimiser, and keeps a frozen copy of each as its target; "
             "the same seed must give the same initial weights.",
        code_hint="Your ex03 classes with config.hidden, your ex04 make_target, and one Adam per online network with "
                  "the config's learning rate (and the critic's weight decay).")
class test_make_agent:
    def run(m, given):
        config = CONFIG.replace(critic_weight_decay=0.01, hidden=(8, 12))
        agent = m.make_agent(3, 2, [-1.0, 0.0], [3.0, 2.0], config, seed=0)
        again = m.make_agent(3, 2, [-1.0, 0.0], [3.0, 2.0], config, seed=0)
        other = m.make_agent(3, 2, [-1.0, 0.0], [3.0, 2.0], config, seed=1)
        nets = C.sibling(m, "ex03_networks")
        classes = {"actor": nets.Actor, "critic": nets.Critic, "actor_target": nets.Actor,
                   "critic_target": nets.Critic}
        own = {"actor": nets.Actor(3, 2, np.array([-1.0, 0.0], dtype=np.float32), np.array([3.0, 2.0],
                                                                                           dtype=np.float32), (8, 12)),
               "critic": nets.Critic(3, 2, (8, 12))}
        out = {"types": {}, "pairs": {}, "optimizers": {}, "shapes": {}}
        for name, cls in classes.items():
            net = getattr(agent, name)
            out["types"][name] = [isinstance(net, cls), f"{type(net).__module__}.{type(net).__name__}", cls.__name__]
        for name in ("actor", "critic"):
            out["shapes"][name] = [C.param_shapes(getattr(agent, name)), C.param_shapes(own[name])]
        for net, target in (("actor", "actor_target"), ("critic", "critic_target")):
            a, b = getattr(agent, net), getattr(agent, target)
            out["pairs"][target] = {"same": a is b, "diff": C.max_diff(C.params(a), C.params(b)),
                                    "requires_grad": any(p.requires_grad for p in b.parameters())}
        for opt_name, net in (("actor_optimizer", "actor"), ("critic_optimizer", "critic")):
            opt = getattr(agent, opt_name)
            held = {id(p) for group in opt.param_groups for p in group["params"]}
            own_ids = {id(p) for p in getattr(agent, net).parameters()}
            out["optimizers"][opt_name] = {"equal": held == own_ids, "held": len(held), "own": len(held & own_ids),
                                           "lrs": [float(g["lr"]) for g in opt.param_groups],
                                           "decay": [float(g.get("weight_decay", 0.0)) for g in opt.param_groups],
                                           "adam": isinstance(opt, torch.optim.Adam)}
        out["same_seed"] = max(C.max_diff(C.params(getattr(agent, n)), C.params(getattr(again, n)))
                               for n in ("actor", "critic"))
        out["other_seed"] = min(C.max_diff(C.params(getattr(agent, n)), C.params(getattr(other, n)))
                                for n in ("actor", "critic"))
        out["bounds"] = [C.seen(agent.action_low), C.seen(agent.action_high)]
        return out

    def judge(got, given, expected):
        for name, (ok, actual, cls) in got["types"].items():
            if not ok:
                C.fail(f"agent.{name} is a {actual}; build it from your own ex03_networks.{cls} (the loop is "
                       "assembled from your parts)")
        for name, (mine, want) in got["shapes"].items():
            if mine != want:
                C.fail(f"agent.{name} has parameter shapes {mine} for hidden=(8, 12), act_dim=2; your ex03 class built "
                       f"with config.hidden has {want}")
        for target, pair in got["pairs"].items():
            net = target.removesuffix("_target")
            if pair["same"] or pair["diff"] > 0:
                C.fail(f"agent.{target} must start as a separate copy equal to agent.{net}")
            if pair["requires_grad"]:
                C.fail(f"agent.{target}'s parameters require grad: a target is moved by soft updates only (ex04)")
        for opt_name, lr in (("actor_optimizer", CONFIG.actor_lr), ("critic_optimizer", CONFIG.critic_lr)):
            opt, net = got["optimizers"][opt_name], opt_name.removesuffix("_optimizer")
            if not opt["adam"]:
                C.fail(f"agent.{opt_name} is not a torch.optim.Adam")
            if not opt["equal"]:
                C.fail(f"agent.{opt_name} must hold exactly agent.{net}'s parameters (it holds {opt['held']} tensors, "
                       f"{opt['own']} of them the {net}'s): an optimiser holding another network would step it too")
            if any(abs(x - lr) > 1e-12 for x in opt["lrs"]):
                C.fail(f"agent.{opt_name} has lr {opt['lrs'][0]}; expected config.{net}_lr = {lr}")
        if any(abs(d - 0.01) > 1e-12 for d in got["optimizers"]["critic_optimizer"]["decay"]):
            C.fail(f"with config.critic_weight_decay = 0.01 the critic's Adam has weight_decay "
                   f"{got['optimizers']['critic_optimizer']['decay'][0]}")
        if any(d != 0 for d in got["optimizers"]["actor_optimizer"]["decay"]):
            C.fail("the actor's Adam has a weight decay: config.critic_weight_decay is the critic's only")
        if got["same_seed"] > 0:
            C.fail("make_agent(..., seed=0) twice gave different initial weights: seed torch before building")
        if got["other_seed"] == 0:
            C.fail("make_agent with seed=0 and seed=1 gave the same weights: the seed must be used")
        for which, value, want in zip(("action_low", "action_high"), got["bounds"], ([-1.0, 0.0], [3.0, 2.0])):
            C.expect_array(value, f"agent.{which} for bounds {want}", shape=(2,), dtype=np.float32)


class _Constant:
    def __init__(self, value):
        self.value = np.asarray(value, dtype=np.float64)

    def __call__(self):
        return self.value.copy()

    def reset(self):
        pass


SELECT_OBS = [[0.6, -0.8, 1.5], [-0.2, 0.9, -3.0]]
SELECT_NOISE = [[0.6, -0.9], [-2.0, 0.3]]
SELECT_BOUNDS = ([-1.0, 0.0], [3.0, 2.0])


@graded(EX, 2, "select_action gives the actor's action for one observation, plus clipped noise when given",
        hint="The actor works on batches: one observation is a batch of one, and acting needs no gradient. With "
             "noise, the action is your ex05 exploratory action: mu(s) plus the scaled noise, clipped to the bounds.",
        code_hint="A (obs_dim,) array becomes a (1, obs_dim) float32 tensor; take the single row of the result back "
                  "to NumPy; with a noise object, hand mu(s) to your ex05 explore with the agent's bounds.")
class test_select_action:
    def reference():
        weights = probe_weight_set(7, act_dim=2)
        nets = probe_nets(weights, *SELECT_BOUNDS)
        low, high = (np.array(b, dtype=np.float32) for b in SELECT_BOUNDS)
        out = []
        for obs, noise in zip(SELECT_OBS, SELECT_NOISE):
            with torch.no_grad():
                mu = nets["actor"](torch.tensor([obs], dtype=torch.float32))[0].numpy()
            out.append({"action": mu, "noisy": np.clip(mu + (high - low) / 2 * np.array(noise), low, high)})
        return {"weights": weights}, out

    def run(m, given):
        agent = student_agent(m, given["weights"], *SELECT_BOUNDS)
        out = []
        for obs, noise in zip(SELECT_OBS, SELECT_NOISE):
            obs = np.array(obs, dtype=np.float32)
            out.append({"action": C.seen(m.select_action(agent, obs)),
                        "noisy": C.seen(m.select_action(agent, obs, _Constant(noise)))})
        # exercise 8's agent keeps its bounds as tensors: the same call must work with them
        agent.action_low, agent.action_high = (torch.tensor(b) for b in SELECT_BOUNDS)
        out.append({"tensor_bounds": C.seen(m.select_action(agent, np.array(SELECT_OBS[0], dtype=np.float32),
                                                             _Constant(SELECT_NOISE[0])))})
        return out

    def judge(got, given, expected):
        for mine, want, obs, noise in zip(got, expected, SELECT_OBS, SELECT_NOISE):
            C.expect_array(mine["action"], "select_action(agent, obs (3,)) with act_dim = 2", shape=(2,),
                           dtype=np.float32)
            C.expect_close(mine["action"], want["action"], f"select_action(agent, {obs}) without noise", atol=1e-6)
            C.expect_array(mine["noisy"], "select_action with a noise object", shape=(2,), dtype=np.float32)
            if C.close(mine["noisy"], want["action"], atol=1e-6):
                C.fail(f"select_action with a noise object returned mu(s) unchanged for noise {noise}: add the noise")
            C.expect_close(mine["noisy"], want["noisy"], f"select_action(agent, {obs}, noise always {noise}) with "
                           f"bounds {SELECT_BOUNDS}", atol=1e-6,
                           hint="Noise is in normalised units: times (high - low) / 2, added to mu(s), then clipped.")
        C.expect_close(got[-1]["tensor_bounds"], expected[0]["noisy"], "select_action with the bounds as tensors "
                       "(as exercise 8's TD3Agent holds them)", atol=1e-6)


class _SpySpace:
    """An action space whose sample() returns a fixed value, counting the calls."""

    def __init__(self, value):
        self.value, self.calls = np.asarray(value, dtype=np.float32), 0

    def sample(self):
        self.calls += 1
        return self.value.copy()


class _SpyNoise(_Constant):
    def __init__(self, value):
        super().__init__(value)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return super().__call__()


EXPLORE_STEPS = (0, 9, 10, 11, 40)


@graded(EX, 2, "explore_action: uniform actions during the warm-up, then the actor's action plus noise",
        hint="Before learning starts, the actions are uniform random over the action space, so the buffer fills with "
             "varied data and the untrained actor plays no part; from step learning_starts on, the action is the "
             "actor's plus exploration noise, clipped to the bounds.",
        code_hint="Compare the step with config.learning_starts (steps count from 0): the warm-up draws from "
                  "action_space, afterwards your select_action with the noise.")
class test_explore_action:
    def reference():
        weights = probe_weight_set(8, act_dim=2)
        nets = probe_nets(weights, *SELECT_BOUNDS)
        low, high = (np.array(b, dtype=np.float32) for b in SELECT_BOUNDS)
        with torch.no_grad():
            mu = nets["actor"](torch.tensor([SELECT_OBS[0]], dtype=torch.float32))[0].numpy()
        noisy = np.clip(mu + (high - low) / 2 * np.array(SELECT_NOISE[0]), low, high)
        return {"weights": weights}, {"mu": mu, "noisy": noisy}

    def run(m, given):
        agent = student_agent(m, given["weights"], *SELECT_BOUNDS)
        config = TRACE.replace(learning_starts=10)
        out = []
        for step in EXPLORE_STEPS:
            space, noise = _SpySpace([0.25, 1.75]), _SpyNoise(SELECT_NOISE[0])
            action = m.explore_action(agent, np.array(SELECT_OBS[0], dtype=np.float32), noise, step, config, space)
            out.append({"action": C.seen(action), "samples": space.calls, "draws": noise.calls})
        return out

    def judge(got, given, expected):
        for step, mine in zip(EXPLORE_STEPS, got):
            what = f"explore_action at step {step} with learning_starts = 10"
            C.expect_array(mine["action"], what, shape=(2,), dtype=np.float32)
            if step < 10:
                if mine["draws"]:
                    C.fail(f"{what} drew the noise {mine['draws']} time(s): during the warm-up the noise is not used "
                           "(drawing it would shift the draws of every later step)")
                if C.close(mine["action"], expected["mu"], atol=1e-6) or C.close(mine["action"], expected["noisy"],
                                                                                 atol=1e-6):
                    C.fail(f"{what} returned the actor's action: during the warm-up (steps 0 to 9) the action is a "
                           "uniform draw from the action space")
                C.expect_close(mine["action"], [0.25, 1.75], f"{what} (the action space's sample() returns "
                               "[0.25, 1.75])", atol=1e-6)
                if mine["samples"] != 1:
                    C.fail(f"{what} called action_space.sample() {mine['samples']} times; once per step")
            else:
                if mine["samples"]:
                    first = " (step 10 is the first after the warm-up)" if step == 10 else ""
                    C.fail(f"{what} drew from the action space{first}: from step learning_starts on, the actor "
                           "chooses")
                if mine["draws"] != 1:
                    C.fail(f"{what} drew the noise {mine['draws']} times; once per step after the warm-up")
                C.expect_close(mine["action"], expected["noisy"], f"{what} (noise always {SELECT_NOISE[0]})",
                               atol=1e-6, hint="After the warm-up: mu(s) plus the scaled noise, clipped (select_action "
                                               "with the noise).")


class _SpyBuffer:
    def __init__(self):
        self.rows = []

    def __len__(self):
        return len(self.rows)

    def add(self, *args, **kwargs):
        self.rows.append([C.seen(a) for a in args] + [C.seen(v) for v in kwargs.values()])


FLAG_CASES = ((False, False), (False, True), (True, False), (True, True))


@graded(EX, 1, "store_transition stores (s, a, r, s', d) with the flag that means s' has no value",
        hint="The TD target bootstraps from Q'(s', mu'(s')) unless s' is a terminal state. A time limit cuts the "
             "episode but the state it cut at still has a future: only a real termination means nothing follows.",
        code_hint="One call of the buffer's add with obs, action, reward, next_obs and one of the two flags.")
class test_store_transition:
    def run(m, given):
        out = []
        for terminated, truncated in FLAG_CASES:
            buffer = _SpyBuffer()
            m.store_transition(buffer, np.array([0.1, 0.2, 0.3], dtype=np.float32), np.array([1.5], dtype=np.float32),
                               -2.5, np.array([0.4, 0.5, 0.6], dtype=np.float32), terminated, truncated)
            out.append(buffer.rows)
        return out

    def judge(got, given, expected):
        for (terminated, truncated), rows in zip(FLAG_CASES, got):
            what = f"store_transition(..., terminated={terminated}, truncated={truncated})"
            if len(rows) != 1:
                C.fail(f"{what} called buffer.add {len(rows)} times; once per transition")
            row = rows[0]
            if len(row) != 5:
                C.fail(f"{what} called buffer.add with {len(row)} arguments; it takes obs, action, reward, next_obs "
                       "and one flag")
            for value, want, name in zip(row[:4], ([0.1, 0.2, 0.3], [1.5], -2.5, [0.4, 0.5, 0.6]),
                                         ("obs", "action", "reward", "next_obs")):
                C.expect_close(value, want, f"{what}: the stored {name}", atol=1e-6)
            flag = C.number(row[4], f"{what}: the stored flag") if row[4].is_number or row[4].shape == () else None
            if flag is None:
                C.fail(f"{what} stored the flag as {C.describe(row[4])}; store a bool (or 0/1)")
            if truncated and not terminated and flag:
                C.fail(f"{what} stored the flag 1: the time limit was stored as terminal. The episode was only cut, "
                       "and s' still has a value (the pendulum would have gone on): the TD target must bootstrap "
                       "from it")
            if terminated and not flag:
                C.fail(f"{what} stored the flag 0: s' is terminal, nothing follows it, so the TD target must not "
                       "bootstrap from it")
            if not terminated and flag:
                C.fail(f"{what} stored the flag 1 though the episode did not end")


class _SpyEnv:
    def __init__(self):
        self.resets = []

    def reset(self, seed=None, options=None):
        self.resets.append(seed)
        return np.array([9.0, 9.0, 9.0], dtype=np.float32), {}


class _CountNoise:
    def __init__(self):
        self.resets = 0

    def __call__(self):
        return np.zeros(1)

    def reset(self):
        self.resets += 1


# (reward, terminated, truncated) of six steps: an episode cut by its time limit, then one that terminates, then one
END_STEPS = ((-1.0, False, False), (-2.0, False, True), (-4.0, False, False), (-8.0, True, False),
             (-16.0, False, False), (-32.0, False, False))


@graded(EX, 2, "end_of_step keeps the running return, moves on to s', and resets env and noise at episode ends",
        hint="After each step the agent is in s' and the episode's return has grown by r. When an episode ends, its "
             "return is recorded, and nothing of it may leak into the next episode: its return, the noise's "
             "memory, the last observation.",
        code_hint="Update state.episode_return and state.obs at every step; on terminated or truncated, append to "
                  "state.episode_returns, restart the sum, reset the env (no seed) and the noise, and take the "
                  "observation from the reset.")
class test_end_of_step:
    def run(m, given):
        state = m.LoopState(np.zeros(3, dtype=np.float32))
        env, noise = _SpyEnv(), _CountNoise()
        out = []
        for i, (reward, terminated, truncated) in enumerate(END_STEPS):
            next_obs = np.full(3, float(i + 1), dtype=np.float32)
            m.end_of_step(state, env, noise, reward, next_obs, terminated, truncated)
            out.append({"obs": C.seen(state.obs), "return": C.seen(state.episode_return),
                        "returns": C.seen(list(state.episode_returns)), "resets": list(env.resets),
                        "noise_resets": noise.resets})
        return out

    def judge(got, given, expected):
        running, returns, resets = 0.0, [], 0
        for i, ((reward, terminated, truncated), mine) in enumerate(zip(END_STEPS, got)):
            what = (f"after step {i} (reward {reward:g}, terminated={terminated}, truncated={truncated})")
            running += reward
            ended = terminated or truncated
            if ended:
                returns.append(running)
                running, resets = 0.0, resets + 1
            env_resets = mine["resets"]
            if len(env_resets) != resets:
                C.fail(f"{what} env.reset() has been called {len(env_resets)} times; expected {resets}: "
                       + ("reset the env when the episode ends" if len(env_resets) < resets else
                          "reset it only when an episode ends"))
            if any(s is not None for s in env_resets):
                C.fail(f"{what} the env was reset with seed={next(s for s in env_resets if s is not None)}: only the "
                       "run's first reset is seeded; with a seed at every episode end, every episode would start "
                       "from the same state")
            if mine["noise_resets"] != resets:
                C.fail(f"{what} the noise was reset {mine['noise_resets']} time(s); expected {resets}: a new "
                       "episode starts the noise afresh (OU noise would carry its drift over)")
            got_returns = C.to_numpy(mine["returns"]).reshape(-1).tolist()
            if len(got_returns) != len(returns):
                C.fail(f"{what} state.episode_returns is {got_returns}; expected {returns}: record an episode's return "
                       "when it ends, and only then")
            for k, (a, b) in enumerate(zip(got_returns, returns)):
                if abs(a - b) > 1e-6:
                    leaked = len(returns) > 1 and abs(a - sum(r for r, *_ in END_STEPS[:i + 1])) < 1e-6
                    C.fail(f"{what} episode {k}'s recorded return is {a:g}; expected {b:g}"
                           + (": it includes the rewards of the episode before: the running return must start again "
                              "from 0 when an episode ends" if leaked else " (the sum of that episode's rewards)"))
            if ended and returns and C.close(mine["return"], returns[-1], atol=1e-6) and abs(returns[-1]) > 0:
                C.fail(f"{what} state.episode_return is still {returns[-1]:g}, the finished episode's return: the "
                       "running return must start again from 0 when an episode ends")
            C.expect_close(mine["return"], running, f"{what}: state.episode_return", atol=1e-6,
                           hint="It sums the rewards of the episode under way (0 right after an episode ends).")
            want_obs = [9.0] * 3 if ended else [float(i + 1)] * 3
            if not C.close(mine["obs"], want_obs, atol=1e-6):
                if ended and C.close(mine["obs"], [float(i + 1)] * 3, atol=1e-6):
                    C.fail(f"{what} state.obs is the next_obs of the step that ended the episode; the next episode "
                           "starts from the observation env.reset() returns ([9, 9, 9] here)")
                stale = i > 0 and not ended and not C.close(mine["obs"], want_obs, atol=1e-6) and C.close(
                    mine["obs"], got[i - 1]["obs"], atol=1e-6)
                C.fail(f"{what} state.obs is {C.fmt(mine['obs'])}; expected {want_obs}: "
                       + ("the observation of the reset" if ended else
                          "the loop did not move on to s' (next_obs), the state the next action is chosen in"
                          if stale else "s' (next_obs), the state the next action is chosen in"))


SHOULD_CASES = ((0, 10, 4, 1), (8, 10, 4, 9), (9, 10, 4, 10), (10, 10, 4, 11), (30, 10, 4, 31), (9, 10, 16, 10),
                (14, 10, 16, 15), (15, 10, 16, 16), (0, 0, 1, 1), (4, 0, 8, 5), (7, 0, 8, 8))


@graded(EX, 1, "should_update starts the updates once learning_starts steps are done and a minibatch exists",
        hint="Steps count from 0, and should_update is asked right after step t's transition was stored: by then "
             "t + 1 steps are done. Learning starts when learning_starts steps are done and the buffer can give a "
             "whole minibatch.",
        code_hint="Two conditions, both needed: one on the step (mind the count from 0), one on len(buffer) against "
                  "config.batch_size.")
class test_should_update:
    def reference():
        return None, [bool(step + 1 >= starts and size >= batch) for step, starts, batch, size in SHOULD_CASES]

    def run(m, given):
        out = []
        for step, starts, batch, size in SHOULD_CASES:
            buffer = _SpyBuffer()
            buffer.rows = [None] * size
            out.append(C.seen(m.should_update(step, TRACE.replace(learning_starts=starts, batch_size=batch,
                                                                  buffer_size=max(batch, 64)), buffer)))
        return out

    def judge(got, given, expected):
        for (step, starts, batch, size), mine, want in zip(SHOULD_CASES, got, expected):
            what = (f"should_update(step={step}, learning_starts={starts}, batch_size={batch}) with {size} "
                    "transitions stored")
            if not mine.is_number:
                C.fail(f"{what} returned {C.describe(mine)}; return a bool")
            if bool(mine.value) != want:
                why = ("learning has not started: fewer than learning_starts steps are done" if step + 1 < starts else
                       "the buffer holds fewer transitions than a minibatch" if size < batch else
                       f"by step {step} (counted from 0) {step + 1} steps are done, and the buffer holds a minibatch")
                C.fail(f"{what} returned {bool(mine.value)}; expected {want}: {why}")


QUESTION_CASES = ((200, 70, 16), (450, 100, 32), (100, 10, 40), (50, 0, 1), (30, 40, 8))


@graded(EX, 1, "question: how many updates does a run of train() do?",
        hint="Count the steps after which should_update is true: steps count from 0, the first update needs "
             "learning_starts steps done and a full minibatch stored, and then every step updates.",
        code_hint="The first step t that updates is fixed by the larger of the two thresholds; count from there to "
                  "steps - 1 (and never below 0).")
class test_question_update_count:
    def reference():
        return None, [max(0, s - max(ls, b, 1) + 1) for s, ls, b in QUESTION_CASES]

    def run(m, given):
        return C.answers(m, "question_update_count", QUESTION_CASES)

    def judge(got, given, expected):
        for (steps, starts, batch), mine, want in zip(QUESTION_CASES, got, expected):
            what = f"question_update_count(steps={steps}, learning_starts={starts}, batch_size={batch})"
            value = C.number(mine, what)
            if value != want:
                off = " (off by one: which step is the first whose should_update is true?)" if abs(value - want) == 1 \
                    else ""
                C.fail(f"{what} is {value:g}, which is not the number of updates such a run does{off}")


@graded(EX, 4, "ddpg_update matches the reference update, step after step (critic, actor and both targets)",
        hint="One update: the TD target from the target networks without gradient; one critic step towards it; one "
             "actor step up the critic just updated; then both targets follow their online networks a little.",
        code_hint="The target under no_grad (Q' and mu' on next_obs, through your td_target); zero_grad before each "
                  "backward; the actor's optimiser steps only the actor; soft_update both targets last.")
class test_update_matches_reference:
    def reference(weights=None, batches=None, config: DDPGConfig = CONFIG):
        """ddpg_ref's update on the probes (losses and networks after each step), and the networks each mistake of
        UPDATE_MISTAKES gives (also the hidden test's, with its weights, batches and config)."""
        from ddpg_ref.losses import actor_loss, critic_loss, td_target
        from ddpg_ref.targets import soft_update

        weights = probe_weight_set(10) if weights is None else weights
        batches = ref_batches() if batches is None else batches
        ref = ref_agent(weights, config)
        steps, losses = [], []
        for b in batches:
            info = ref.update(as_batch(b))
            losses.append({"critic_loss": float(info["critic_loss"]), "actor_loss": float(info["actor_loss"])})
            nets = {"critic": ref.critics[0], "actor": ref.actor, "critic_target": ref.critic_targets[0],
                    "actor_target": ref.actor_target}
            steps.append({name: C.params(net) for name, net in nets.items()})
        variants = {}
        for variant in ("correct", *UPDATE_MISTAKES):
            nets = probe_nets(weights)
            actor, critic, actor_t, critic_t = (nets[k] for k in ("actor", "critic", "actor_target", "critic_target"))
            actor_opt = torch.optim.Adam(actor.parameters(), lr=config.actor_lr)
            critic_opt = torch.optim.Adam(critic.parameters(), lr=config.critic_lr)
            order = {"actor_first": ("actor", "critic", "targets"),
                     "targets_before_actor": ("critic", "targets", "actor"),
                     "targets_first": ("targets", "critic", "actor")}.get(variant, ("critic", "actor", "targets"))
            variants[variant] = []
            for arrays in batches:
                obs, actions, rewards, next_obs, terminated = as_batch(arrays)
                for part in order:
                    if part == "critic":
                        with torch.no_grad():
                            online = variant == "online_target"
                            next_q = (critic if online else critic_t)(next_obs, (actor if online else actor_t)(
                                next_obs))
                            mask = torch.zeros_like(terminated) if variant == "no_mask" else terminated
                            y = td_target(rewards, mask, next_q, 1.0 if variant == "no_gamma" else config.gamma)
                        loss = critic_loss(critic(obs, actions), y)
                        if variant not in ("no_zero_grad", "no_critic_zero_grad"):
                            critic_opt.zero_grad()
                        loss.backward()
                        critic_opt.step()
                    elif part == "actor":
                        loss = actor_loss((critic_t if variant == "actor_target_critic" else critic)(obs, actor(obs)))
                        if variant not in ("no_zero_grad", "no_actor_zero_grad"):
                            actor_opt.zero_grad()
                        loss.backward()
                        actor_opt.step()
                    elif variant != "no_soft_update":
                        rate = 1.0 - config.tau if variant == "tau_swapped" else config.tau
                        soft_update(actor_t, actor, rate)
                        soft_update(critic_t, critic, rate)
                variants[variant].append({"critic": C.params(critic), "actor": C.params(actor),
                                          "critic_target": C.params(critic_t), "actor_target": C.params(actor_t)})
        correct = variants.pop("correct")
        assert all(C.max_diff(a[n], b[n]) < 1e-6 for a, b in zip(correct, steps) for n in NETS), "variants drifted"
        variants = {name: trail[-1:] for name, trail in variants.items()}  # the last update tells them apart
        return {"weights": weights, "batches": batches}, {"steps": steps, "losses": losses, "variants": variants}

    def run(m, given):
        return _run_updates(m, given, CONFIG.gamma, CONFIG.tau)

    def judge(got, given, expected):
        judge_updates(got, expected, f"ddpg_update with gamma={CONFIG.gamma}, tau={CONFIG.tau}")


# ---- the training loop, step by step --------------------------------------------------------------------------------

def trace_agent(m, weights: dict):
    """The submission's Agent with the grader's probe networks, bounds those of the trace env."""
    return student_agent(m, weights, (T.LOW,), (T.HIGH,))


def trace_weights() -> dict:
    actor = ProbeActor(3, 1, (T.LOW,), (T.HIGH,))
    return {**probe_weight_set(41), "actor": probe_weights(actor, 40, std=0.8)}


def run_trace(m, weights: dict, config: DDPGConfig, steps: int, seed: int) -> dict:
    """The submission's train() on the trace's instruments (the student's process)."""
    with T.Trace() as trace:
        noise, buffer = T.RecordingNoise(trace, seed=NOISE_SEED), T.RecordingBuffer(trace, Batch)
        out = m.train(config, env_id=T.ENV_ID, steps=steps, seed=seed, noise=noise, agent=trace_agent(m, weights),
                      update=T.recording_update(trace), buffer=buffer)
    returns = getattr(out, "episode_returns", None)
    return {"events": trace.events, "returns": C.seen(list(returns) if isinstance(returns, list | tuple) else returns)}


def _v(e: dict, key: str) -> np.ndarray:
    return np.asarray(e[key], dtype=np.float64).reshape(-1)


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=np.float64).reshape(-1), np.asarray(b, dtype=np.float64).reshape(-1)
    return a.shape == b.shape and bool(np.allclose(a, b, atol=ATOL, rtol=0))


def _f(x) -> str:
    return C.fmt(np.asarray(x, dtype=np.float64).reshape(-1))


def first_difference(got: dict, expected: dict, config: DDPGConfig, steps: int) -> str | None:
    """What differs first between the student's trace and the reference's, in words (None: nothing)."""
    mine, ref, extra = T.by_step(got["events"], steps), T.by_step(expected["events"], steps), expected["extra"]
    starts, batch = config.learning_starts, config.batch_size
    last_obs = None  # the obs stored with the previous transition (the student's)
    for c in range(steps + 1):
        m, r, t = mine[c], ref[c], c - 1
        where = "before the first step" if c == 0 else f"after step {t}"
        ended = ""
        if c > 0:
            ref_step = ref[t].get("step", [{}])[0]
            ended = "terminated" if ref_step.get("terminated") else "truncated by the time limit" if ref_step.get(
                "truncated") else ""
        # 1. env resets
        mr, rr = m.get("reset", []), r.get("reset", [])
        if len(mr) != len(rr):
            if not mr:
                return f"the episode ended at step {t} ({ended}) but the env was not reset: the next step would act " \
                       "in a finished episode"
            if not rr:
                return f"{where} the env was reset, though the episode had not ended"
            return f"{where} the env was reset {len(mr)} times; once is enough"
        for a, b in zip(mr, rr):
            if a["seed"] != b["seed"]:
                if c == 0:
                    return f"the run's first env.reset had seed={a['seed']}; expected seed={b['seed']} (train's seed)"
                return f"{where} the env was reset with seed={a['seed']}: only the run's first reset is seeded " \
                       "(seeding every reset would start every episode from the same state)"
        # 2. noise resets
        mn, rn = len(m.get("noise_reset", [])), len(r.get("noise_reset", []))
        if mn != rn:
            if mn < rn:
                return f"the episode ended at step {t} ({ended}) but the noise was not reset: a new episode starts " \
                       "the noise afresh (OU noise would carry its drift over)"
            return f"{where} the noise was reset {mn} time(s); expected {rn} (once at each episode end)"
        # 3. the transition of step t
        if c > 0:
            ma, ra = m.get("add", []), r.get("add", [])
            if len(ma) != len(ra):
                return f"{len(ma)} transitions were stored after step {t}; expected exactly one per env step"
            if ma:
                a, b = ma[0], ra[0]
                executed = mine[t]["step"][0]["action"]
                if not _same(a["obs"], b["obs"]):
                    stale = last_obs is not None and _same(a["obs"], last_obs)
                    after_end = t > 0 and bool(ref[t].get("reset"))
                    if stale:
                        return f"step {t}'s transition was stored with the same obs as step {t - 1}'s: the loop did " \
                               "not move on to s' (the agent keeps acting in a state it has left)"
                    if after_end:
                        return f"step {t}'s transition has obs {_f(a['obs'])}, not the observation of the reset " \
                               f"after the episode end at step {t - 1}: a new episode starts where env.reset() puts it"
                    return f"step {t}'s transition has obs {_f(a['obs'])}; the env was in {_f(b['obs'])} when it " \
                           "acted (s must be the state the action was chosen in)"
                if not _same(a["action"], executed):
                    noisy = extra[t]["noisy"]
                    pre = noisy is not None and _same(a["action"], noisy)
                    return f"step {t}'s stored action is {_f(a['action'])} but the env executed {_f(executed)}" + (
                        ": that is the noisy action BEFORE clipping; store the action the env received" if pre else
                        ": store the action that was executed")
                if not _same(a["reward"], b["reward"]):
                    return f"step {t}'s stored reward is {_f(a['reward'])}; the env gave {_f(b['reward'])}"
                if not _same(a["next_obs"], b["next_obs"]):
                    return f"step {t}'s stored next_obs is {_f(a['next_obs'])}; the env returned {_f(b['next_obs'])}" \
                           " (store s' as the env returned it, also at an episode end)"
                flag, want = float(_v(a, "terminated")[0]), float(_v(b, "terminated")[0])
                if flag != want:
                    if want == 0 and ended:
                        return f"at step {t} the stored terminated flag is {flag:g} but the env only truncated (its " \
                               "time limit): s' still has a value, so the TD target must bootstrap from it"
                    if want == 1:
                        return f"at step {t} the env terminated but the stored flag is {flag:g}: s' is terminal, so " \
                               "the TD target must not bootstrap from it"
                    return f"at step {t} the stored terminated flag is {flag:g}, though the episode went on"
                last_obs = a["obs"]
        # 4. updates after step t
        mu_, ru = len(m.get("update", [])), len(r.get("update", []))
        if mu_ != ru:
            size = c
            if mu_ > ru and c < starts:
                return f"train() updated after step {t}, before learning starts: with learning_starts = {starts} the " \
                       f"first update comes once {starts} steps are done, after step {starts - 1} (steps count from 0)"
            if mu_ > ru and size < batch:
                return f"train() updated after step {t} with {size} transitions stored, fewer than a minibatch " \
                       f"(batch_size = {batch})"
            if ru and not mu_:
                first = next(k for k in range(c + 1) if ref[k].get("update"))
                if first == c:
                    return f"no update after step {t}: the first update comes once learning_starts = {starts} steps " \
                           f"are done and a minibatch of {batch} is stored, i.e. after step {t} (steps count from 0)"
                return f"no update after step {t}: once learning has started, every step updates"
            return f"{mu_} updates after step {t}; expected {ru}"
        for a, b in zip(m.get("sample", []), r.get("sample", [])):
            if a["batch_size"] != b["batch_size"]:
                return f"after step {t} a minibatch of {a['batch_size']} was sampled; expected config.batch_size = " \
                       f"{b['batch_size']}"
        if c == steps:
            break
        # 5. the noise drawn for step c, and the action executed at step c
        md, rd = len(m.get("noise", [])), len(r.get("noise", []))
        if md != rd:
            if md and c < starts:
                return f"the noise was drawn at step {c}, during the warm-up (steps 0 to {starts - 1}): warm-up " \
                       "actions are uniform from the action space, and drawing the noise then shifts all its later " \
                       "draws"
            if not md:
                return f"the noise was not drawn at step {c}" + (
                    f", the first step after the warm-up (learning_starts = {starts})" if c == starts else "") + \
                    ": after the warm-up every action is the actor's plus noise"
            return f"the noise was drawn {md} times at step {c}; once per step after the warm-up"
        ms, rs = m.get("step", []), r.get("step", [])
        if len(ms) != 1:
            return f"the env was stepped {len(ms)} times between two stores (at step {c})"
        a, b = ms[0]["action"], rs[0]["action"]
        if not _same(a, b):
            mu, noisy = extra[c]["mu"], extra[c]["noisy"]
            if c < starts:
                if _same(a, mu):
                    return f"at step {c}, during the warm-up (learning_starts = {starts}), the action executed is " \
                           "the actor's mu(s): warm-up actions are uniform draws from the action space"
                return f"at step {c} (warm-up) the action executed is {_f(a)}; expected {_f(b)}, the draw of the " \
                       "env's action space (train() has seeded it)"
            if _same(a, mu):
                return f"at step {c} the action executed is the actor's mu(s) without its noise"
            if noisy is not None and _same(a, noisy):
                return f"at step {c} the action executed is {_f(a)}, outside the bounds [{T.LOW:g}, {T.HIGH:g}]: the " \
                       "noisy action must be clipped to the bounds"
            return f"at step {c} the action executed is {_f(a)}; the reference's is {_f(b)} (mu(s) = {_f(mu)}, plus " \
                   "the scaled noise, clipped)"
        if ms[0].get("after_end"):
            return f"at step {c} the env was stepped after its episode had ended, without a reset"
    return None


def judge_trace(got: dict, expected: dict, config: DDPGConfig, steps: int) -> None:
    problem = first_difference(got, expected, config, steps)
    if problem:
        C.fail(f"train()'s trace differs from the reference loop's: {problem}")
    returns = got["returns"]
    if returns.kind != "sequence":
        C.fail(f"TrainOutput.episode_returns is {C.describe(returns)}; expected a list of floats")
    mine, want = C.to_numpy(returns).reshape(-1).tolist(), expected["returns"]
    if len(mine) != len(want):
        C.fail(f"TrainOutput.episode_returns has {len(mine)} entries; {len(want)} episodes ended in this run")
    for k, (a, b) in enumerate(zip(mine, want)):
        if abs(a - b) > 1e-3:
            leaked = k > 0 and abs(a - sum(want[:k + 1])) < 1e-3
            C.fail(f"episode {k}'s return is {a:.6g}; expected {b:.6g}" + (
                ": it includes the rewards of the episodes before, so the running return was not restarted from 0"
                if leaked else " (the sum of that episode's rewards)"))


@graded(EX, 3, "train() step by step: actions, stored transitions, resets, noise and updates as the reference's",
        hint="The loop of the pseudocode, one step at a time: act (uniform during the warm-up, then the actor plus "
             "noise), step the env, store the transition, move on (resetting env and noise at an episode end), "
             "update once learning has started. The message names the first step where yours does something else.",
        code_hint="train() is given: the step it names points at one of your pieces (explore_action, "
                  "store_transition, end_of_step, should_update) or at an edit of train() itself.",
        timeout=LOOP_TIMEOUT)
class test_loop_trace:
    def reference(config: DDPGConfig = TRACE, steps: int = TRACE_STEPS, seed: int = TRACE_SEED):
        """The reference loop on the trace's instruments: its events, episode returns, and per step the actor's mu(s)
        and the noisy action before clipping (also the hidden test's, with its config, steps and seed)."""
        import gymnasium as gym

        weights = trace_weights()
        actor = probe_nets(weights, (T.LOW,), (T.HIGH,))["actor"]
        low, high = np.float32([T.LOW]), np.float32([T.HIGH])
        with T.Trace() as trace:
            noise, buffer = T.RecordingNoise(trace, seed=NOISE_SEED), T.RecordingBuffer(trace, Batch)
            update = T.recording_update(trace)
            env = gym.make(T.ENV_ID)
            env.action_space.seed(seed)
            obs, _ = env.reset(seed=seed)
            episode_return, returns, extra = 0.0, [], []
            for step in range(steps):
                with torch.no_grad():
                    mu = actor(torch.as_tensor(np.asarray(obs, dtype=np.float32))[None])[0].numpy()
                if step < config.learning_starts:
                    action, noisy = env.action_space.sample(), None
                else:
                    noisy = mu + (high - low) / 2 * noise()
                    action = np.clip(noisy, low, high).astype(np.float32)
                extra.append({"mu": mu.tolist(), "noisy": None if noisy is None else noisy.tolist()})
                next_obs, reward, terminated, truncated, _ = env.step(action)
                buffer.add(obs, action, reward, next_obs, terminated)
                episode_return += float(reward)
                obs = next_obs
                if terminated or truncated:
                    returns.append(episode_return)
                    episode_return = 0.0
                    obs, _ = env.reset()
                    noise.reset()
                if step + 1 >= config.learning_starts and len(buffer) >= config.batch_size:
                    for _ in range(config.updates_per_step):
                        update(None, buffer.sample(config.batch_size), config)
            env.close()
        return {"weights": weights}, {"events": trace.events, "returns": returns, "extra": extra}

    def run(m, given):
        return run_trace(m, given["weights"], TRACE, TRACE_STEPS, TRACE_SEED)

    def judge(got, given, expected):
        judge_trace(got, expected, TRACE, TRACE_STEPS)


@graded(EX, 1, "evaluate() plays whole episodes of the noiseless policy from the seeds seed + i",
        hint="An evaluation measures the policy itself: no exploration noise, whole episodes (until the env says "
             "terminated or truncated), and the same start states for every agent (episode i reset with seed + i).",
        code_hint="One env.reset with seed + i per episode, select_action without noise at every step, and a sum of "
                  "the rewards until the episode ends.")
class test_evaluate:
    def reference():
        import gymnasium as gym

        weights = trace_weights()
        actor = probe_nets(weights, (T.LOW,), (T.HIGH,))["actor"]
        with T.Trace() as trace:
            env = gym.make(T.ENV_ID)
            returns = []
            for i in range(EVAL_EPISODES):
                obs, _ = env.reset(seed=EVAL_SEED + i)
                total, done = 0.0, False
                while not done:
                    with torch.no_grad():
                        action = actor(torch.as_tensor(np.asarray(obs, dtype=np.float32))[None])[0].numpy()
                    obs, reward, terminated, truncated, _ = env.step(action)
                    total += float(reward)
                    done = terminated or truncated
                returns.append(total)
            env.close()
        return {"weights": weights}, {"events": trace.events, "returns": returns}

    def run(m, given):
        with T.Trace() as trace:
            returns = m.evaluate(trace_agent(m, given["weights"]), env_id=T.ENV_ID, episodes=EVAL_EPISODES,
                                 seed=EVAL_SEED)
        return {"events": trace.events, "returns": C.seen(returns)}

    def judge(got, given, expected):
        mine = [e for e in got["events"] if e["kind"] in ("reset", "step")]
        ref = [e for e in expected["events"] if e["kind"] in ("reset", "step")]
        seeds = [e["seed"] for e in mine if e["kind"] == "reset"]
        want_seeds = [e["seed"] for e in ref if e["kind"] == "reset"]
        if seeds != want_seeds:
            C.fail(f"evaluate(episodes={EVAL_EPISODES}, seed={EVAL_SEED}) reset the env with seeds {seeds}; expected "
                   f"{want_seeds}: episode i starts from the seed seed + i, the same start states for every agent")
        episode, k = -1, 0
        for a, b in zip(mine, ref):
            if a["kind"] != b["kind"]:
                if a["kind"] == "step":
                    C.fail(f"evaluate stepped episode {episode} past its end (it ended after {k} steps): an episode "
                           "runs until the env says terminated or truncated, then the next one is reset")
                C.fail(f"evaluate reset the env after {k} steps of episode {episode}, before the episode ended: play "
                       "each episode to its end (terminated or truncated)")
            if a["kind"] == "reset":
                episode, k = episode + 1, 0
                continue
            if not _same(a["action"], b["action"]):
                C.fail(f"at step {k} of evaluation episode {episode} the action was {_f(a['action'])}; the actor's "
                       f"mu(s) is {_f(b['action'])}: evaluate the deterministic policy, without exploration noise")
            k += 1
        if len(mine) != len(ref):
            C.fail(f"evaluate made {len(mine)} env calls (resets and steps); the {EVAL_EPISODES} whole episodes take "
                   f"{len(ref)}")
        if got["returns"].kind != "sequence":
            C.fail(f"evaluate returned {C.describe(got['returns'])}; return a list of the episodes' returns")
        C.expect_close(got["returns"], expected["returns"], f"evaluate's returns of {EVAL_EPISODES} episodes",
                       atol=1e-3, hint="Each is the undiscounted sum of its episode's rewards.")


@graded(EX, 1, "train() with your own agent and update learns (the actor moves) and is reproducible for a seed",
        hint="A run is a function of its seed: the same seed must give the same returns and weights. And once "
             "learning has started, every update moves the actor.",
        code_hint="train() seeds the env, its action space, the agent, buffer and noise from `seed`; a piece that "
                  "draws random numbers from elsewhere (an unseeded generator) breaks reproducibility.",
        timeout=LOOP_TIMEOUT)
class test_loop_learns_reproducibly:
    def run(m, given):
        runs = [m.train(SMOKE, env_id="Pendulum-v1", steps=SMOKE_STEPS, seed=0) for _ in range(2)]
        return {"returns": [C.seen(list(r.episode_returns)) for r in runs],
                "actor": [C.params(r.agent.actor) for r in runs], "actor_target": C.params(runs[0].agent.actor_target),
                "stored": len(runs[0].buffer)}

    def judge(got, given, expected):
        first, second = (C.to_numpy(r).reshape(-1).tolist() for r in got["returns"])
        if got["stored"] != SMOKE_STEPS:
            C.fail(f"after train(steps={SMOKE_STEPS}) the buffer holds {got['stored']} transitions; one per step")
        if first != second:
            C.fail(f"two train() runs with seed 0 gave episode returns {first} and {second}: the run is not "
                   "reproducible")
        if C.max_diff(got["actor"][0], got["actor_target"]) == 0:
            C.fail("after train() the actor still equals its target (both at their initial weights): nothing was "
                   "learned")
        if C.max_diff(got["actor"][0], got["actor"][1]) > 0:
            C.fail("two train() runs with seed 0 end with different actor weights: the run is not reproducible")
