"""ddpg_ref/PymunkPendulum-v0 in the student edition (autograder/student_pendulum.py): it runs the student's own ex01.

The edition is built into a temporary folder, with tools/run_notebooks.py's `prepare` putting exercises/ beside it
(the solutions, or blank exercises generated afresh). A `python -S` process with only site-packages on its path (the
course's editable ddpg_ref is invisible, as in the bundle) runs the env there and prints what it saw; this process,
with the full ddpg_ref, computes what it should have seen: the reference env's steps, or Pendulum-v1's.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ddpg_ref.envs  # noqa: F401  (registers the reference's ddpg_ref/PymunkPendulum-v0 here)
from autograder import edition
from ddpg_ref.envs.pendulum import PymunkPendulumEnv
from tools import run_notebooks as runner

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "ddpg_ref/PymunkPendulum-v0"
SEED = 7
ACTIONS = np.random.default_rng(3).uniform(-3.0, 3.0, size=(200, 1))  # float64; some beyond the torque limit
STATE = (2.0, -1.5)  # for set_state


# Run in the student root: one episode per action dtype, a second env (the fallback warns once per process),
# set_state + render, and the errors of malformed actions.
PROBE = r"""
import json, sys, warnings
import numpy as np
import gymnasium as gym
import ddpg_ref
assert ddpg_ref.EDITION == "student", ddpg_ref.__file__
ENV_ID = "ddpg_ref/PymunkPendulum-v0"
args = json.loads(sys.argv[1])
actions = np.array(args["actions"])
out = {"file": sys.modules["ddpg_ref.envs.pendulum"].__file__}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    for dtype in ("float64", "float32"):
        env = gym.make(ENV_ID)
        obs, _ = env.reset(seed=args["seed"])
        steps = [env.step(a.astype(dtype)) for a in actions]
        out[dtype] = {"first": obs.tolist(), "obs": [s[0].tolist() for s in steps],
                      "rewards": [float(s[1]) for s in steps], "terminated": [bool(s[2]) for s in steps],
                      "truncated": [bool(s[3]) for s in steps], "obs_dtype": str(steps[0][0].dtype)}
        out["your_mdp"] = env.unwrapped.using_your_mdp
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.unwrapped.set_state(*args["state"])
    state = env.unwrapped.state.tolist()
    obs, reward, *_ = env.step(np.array([1.5]))
    frame = env.render()
    np.save(args["frame"], frame)
    out["set_state"] = {"obs": first.tolist(), "state": state, "next": obs.tolist(), "reward": float(reward),
                        "frame": [list(frame.shape), str(frame.dtype)]}
    errors = {}
    for name, action in (("nan", [float("nan")]), ("two", [0.5, 0.5])):
        try:
            env.step(np.array(action))
            errors[name] = None
        except Exception as e:
            errors[name] = [type(e).__name__, str(e)]
    out["errors"] = errors
out["warnings"] = [str(w.message) for w in caught if "ddpg_ref/PymunkPendulum-v0 runs on" in str(w.message)]
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    """The student edition of ddpg_ref with blank exercises beside it: what tools/run_notebooks.py --bundle takes."""
    folder = tmp_path_factory.mktemp("student-env") / "bundle"
    edition.build(ROOT / "ddpg_ref", folder / "ddpg_ref")
    (folder / "notebooks").mkdir()
    runner._blank_exercises(folder / "exercises")
    return folder


def _probe(bundle: Path, against: str, tmp: Path) -> dict:
    workdir = tmp / against
    runner.prepare(workdir, against, bundle)  # exercises/: the solutions, or blank ones
    spec = json.loads((workdir / ".kernels" / runner.BUNDLE_KERNEL / "kernel.json").read_text())
    args = {"seed": SEED, "actions": ACTIONS.tolist(), "state": STATE, "frame": str(tmp / f"{against}-frame.npy")}
    proc = subprocess.run([*spec["argv"][:2], "-c", PROBE, json.dumps(args)], cwd=workdir, env=spec["env"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve() == (workdir / "ddpg_ref" / "envs" / "pendulum.py").resolve()
    out["frame"] = np.load(args["frame"])
    return out


@pytest.fixture(scope="module")
def solved(bundle, tmp_path_factory) -> dict:
    return _probe(bundle, "solutions", tmp_path_factory.mktemp("solved"))


@pytest.fixture(scope="module")
def blank(bundle, tmp_path_factory) -> dict:
    return _probe(bundle, "blank", tmp_path_factory.mktemp("blank"))


def _episode(env_id: str, dtype: str) -> dict:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=SEED)
    steps = [env.step(a.astype(dtype)) for a in ACTIONS]
    return {"first": obs.tolist(), "obs": [s[0].tolist() for s in steps], "rewards": [float(s[1]) for s in steps]}


def test_the_edition_ships_the_adapter_and_the_drawing(bundle):
    envs = bundle / "ddpg_ref" / "envs"
    assert (envs / "pendulum.py").read_text() == (ROOT / "autograder" / "student_pendulum.py").read_text()
    assert (envs / "drawing.py").read_text() == (ROOT / "ddpg_ref" / "envs" / "drawing.py").read_text()
    assert "space.step(" not in (envs / "pendulum.py").read_text() and edition.env_problems(bundle / "ddpg_ref") == []


def test_with_the_solutions_it_is_the_reference_env(solved):
    assert solved["your_mdp"] is True and solved["warnings"] == []
    want = _episode(ENV_ID, "float64")
    got = solved["float64"]
    assert got["first"] == want["first"]
    assert got["obs"] == want["obs"]  # exactly: the same Pymunk model, stepped the same way
    assert got["rewards"] == want["rewards"]
    assert got["obs_dtype"] == "float32"
    # float32 torques: the same states; the reference sums 0.001 u^2 in float32 (NumPy 2), the solution in float64
    want32, got32 = _episode(ENV_ID, "float32"), solved["float32"]
    assert got32["obs"] == want32["obs"]
    np.testing.assert_allclose(got32["rewards"], want32["rewards"], rtol=0, atol=1e-8)


@pytest.mark.parametrize("case", ["solved", "blank"])
def test_episodes_are_truncated_at_200_steps(case, request):
    got = request.getfixturevalue(case)["float64"]
    assert len(got["truncated"]) == 200
    assert got["truncated"] == [False] * 199 + [True]
    assert not any(got["terminated"])


def test_blank_exercises_fall_back_to_pendulum_v1_and_warn_once(blank):
    assert blank["your_mdp"] is False
    assert len(blank["warnings"]) == 1, blank["warnings"]  # three envs, one warning
    message = blank["warnings"][0]
    assert "exercises/ex01_mdp.py" in message and "reset raised NotImplementedError" in message
    assert "Pendulum-v1" in message and "Finish exercise 1" in message
    for dtype in ("float64", "float32"):
        want, got = _episode("Pendulum-v1", dtype), blank[dtype]
        assert got["first"] == want["first"], dtype
        assert got["obs"] == want["obs"], dtype
        assert got["rewards"] == want["rewards"], dtype


def test_set_state_and_render_follow_the_reference(solved):
    ref = PymunkPendulumEnv(render_mode="rgb_array")
    first = ref.set_state(*STATE)
    state = ref.state.tolist()
    obs, reward, *_ = ref.step(np.array([1.5]))
    frame = ref.render()
    got = solved["set_state"]
    assert got["obs"] == first.tolist() and got["state"] == state == list(STATE)
    assert got["next"] == obs.tolist() and got["reward"] == float(reward)
    assert got["frame"] == [[256, 256, 3], "uint8"]
    assert np.array_equal(solved["frame"], frame)  # the same rod angle and torque arrow
    assert (frame < 200).any()  # (not a blank frame)


def test_set_state_and_render_work_on_the_fallback(blank):
    want = gym.make("Pendulum-v1").unwrapped
    want.reset(seed=0)
    want.state = np.array(STATE)
    first = want._get_obs()
    obs, reward, *_ = want.step(np.array([1.5]))
    got = blank["set_state"]
    assert got["obs"] == first.tolist() and got["state"] == list(STATE)
    assert got["next"] == obs.tolist() and got["reward"] == float(reward)
    assert got["frame"] == [[256, 256, 3], "uint8"] and (blank["frame"] < 200).any()


@pytest.mark.parametrize("case", ["solved", "blank"])
def test_malformed_actions_raise_clear_errors(case, request):
    errors = request.getfixturevalue(case)["errors"]
    assert errors["nan"] is not None and errors["nan"][0] == "ValueError" and "NaN" in errors["nan"][1], errors
    assert errors["two"] is not None and errors["two"][0] == "ValueError" and "shape (1,)" in errors["two"][1], errors


def test_the_edition_refuses_to_ship_the_reference_simulation(tmp_path, monkeypatch):
    fake = tmp_path / "ddpg_ref"
    shutil.copytree(ROOT / "ddpg_ref", fake, ignore=shutil.ignore_patterns("__pycache__"))
    (fake / "plots.py").write_text((fake / "plots.py").read_text() + "\nimport pymunk  # noqa\n")
    with pytest.raises(edition.EditionError, match=r"ddpg_ref/plots.py simulates the pendulum with Pymunk"):
        edition.build(fake, tmp_path / "out1" / "ddpg_ref")
    monkeypatch.setitem(edition.REPLACED, "envs/pendulum.py", ROOT / "ddpg_ref" / "envs" / "pendulum.py")
    with pytest.raises(edition.EditionError, match=r"envs/pendulum.py is not the student edition's"):
        edition.build(ROOT / "ddpg_ref", tmp_path / "out2" / "ddpg_ref")


def test_building_from_a_student_edition_gives_the_same_files(bundle, tmp_path):
    again = tmp_path / "ddpg_ref"
    edition.build(bundle / "ddpg_ref", again)
    first = {p.relative_to(bundle / "ddpg_ref"): p.read_bytes() for p in (bundle / "ddpg_ref").rglob("*.py")}
    second = {p.relative_to(again): p.read_bytes() for p in again.rglob("*.py")}
    assert first == second
