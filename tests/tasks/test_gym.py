"""The Gymnasium wrapper: API conformance (env_checker), one-step episodes, registration."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from experiment_fakes import FakeTask, register_task  # noqa: E402

import icpi.tasks  # noqa: E402
from icpi.tasks.gym import ENV_IDS, PolicyImprovementEnv, env_id, register_envs  # noqa: E402

#: the real registered tasks, as the registry lists them at collection time, less those that
#: run on hardware (``deterministic = False``, roll-gc-real: they need an executor)
REAL_TASKS = [
    name
    for name in icpi.tasks.names()
    if icpi.tasks.spec(name).source.kind == "builtin" and icpi.tasks.make(name).deterministic
]
#: check_env's advice for RL libraries; our action space is the policy's physical bounds
NORMALISATION_ADVICE = "symmetric and normalized"


def checked(env: gymnasium.Env) -> None:
    """check_env must pass with no warning but the action-normalisation advice."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    others = [str(w.message) for w in caught if NORMALISATION_ADVICE not in str(w.message)]
    assert others == []


def test_env_ids_follow_the_paper_names_and_the_task_versions():
    assert env_id("slide") == "icpi/Slide-v2"
    assert env_id("slide-gc") == "icpi/SlideGC-v2"
    assert env_id("rope-swing") == "icpi/RopeSwing-v2"
    assert env_id("rope-swing-gc") == "icpi/RopeSwingGC-v4"
    assert env_id("roll-gc") == "icpi/RollGC-v1"
    assert env_id("roll-gc-real") == "icpi/RollGCReal-v1"


def test_the_ids_the_docs_list_are_the_registered_ones():
    import re

    import icpi.tasks.gym as gym_module

    builtin = [n for n in icpi.tasks.names() if icpi.tasks.spec(n).source.kind == "builtin"]
    rows = re.findall(r"^``([\w-]+)``\s+(\S+)\s+``(icpi/\S+)``$", gym_module.__doc__, re.M)
    assert sorted(rows) == sorted(
        (n, icpi.tasks.make(n).version.split(":")[0].split()[0], env_id(n)) for n in builtin
    )
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    listed = re.search(r"Gymnasium: .*?(?=\n\n)", readme, re.S).group(0)
    assert set(re.findall(r"icpi/\w+-v\d+", listed)) == {env_id(n) for n in builtin}


def test_a_version_without_a_number_is_refused_by_name():
    class Unversioned(FakeTask):
        version = "mujoco 4.0.1 and a new puck"

    with pytest.raises(icpi.tasks.TaskError, match="fake.*'mujoco 4.0.1 and a new puck'"):
        env_id(Unversioned())


def test_the_unversioned_ids_of_earlier_releases_point_at_the_current_ones():
    with (
        pytest.warns(DeprecationWarning, match="out of date"),
        pytest.raises(gymnasium.error.DeprecatedEnv, match="icpi/Slide-v2"),
    ):
        gymnasium.make("icpi/Slide-v0")


def test_fake_task_env_passes_the_checker():
    checked(PolicyImprovementEnv(FakeTask()))


def test_one_step_episode_reward_is_minus_cost_and_info_is_the_rollout():
    task = FakeTask()
    env = PolicyImprovementEnv(task)
    obs, info = env.reset(seed=3)
    instance = task.sample(info["instance_seed"])
    start = instance.rollout(task.theta_0)
    assert obs.dtype == np.float32 and np.allclose(obs, start.error)
    assert info["theta_0_rollout"]["cost"] == start.cost
    obs, reward, terminated, truncated, info = env.step(np.array([0.3, -0.4]))
    expected = instance.rollout([0.3, -0.4])
    assert terminated is True and truncated is False
    assert reward == -expected.cost
    assert np.array_equal(info["theta"], expected.theta) and info["cost"] == expected.cost
    assert set(info) >= {"requested_theta", "clipped", "states", "times", "goal", "error", "tau"}
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.array([0.3, -0.4]))


def test_reset_is_deterministic_in_its_seed_and_samples_new_instances():
    env = PolicyImprovementEnv(FakeTask())
    seeds = {env.reset(seed=s)[1]["instance_seed"] for s in range(5)}
    assert len(seeds) == 5
    assert env.reset(seed=1)[1]["instance_seed"] == env.reset(seed=1)[1]["instance_seed"]


def test_errors_beyond_the_bound_are_clipped_into_the_box_and_flagged():
    env = PolicyImprovementEnv(FakeTask(), error_bound=0.05)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["observation_clipped"]
    obs, *_, info = env.step(np.array([0.9, 0.9]))
    assert env.observation_space.contains(obs) and info["observation_clipped"]
    assert np.max(np.abs(info["error"])) > 0.05


def test_clipped_actions_are_recorded():
    env = PolicyImprovementEnv(FakeTask())
    env.reset(seed=0)
    *_, info = env.step(np.array([2.0, 0.0]))
    assert info["clipped"] and info["theta"][0] == 1.0 and info["requested_theta"][0] == 2.0


def test_registration_is_idempotent_and_covers_new_tasks(monkeypatch):
    register_task(monkeypatch, "fake-gc", FakeTask)
    try:
        ids = register_envs()
        assert register_envs() == ids
        assert ids["fake-gc"] == "icpi/FakeGC-v1"
        env = gymnasium.make("icpi/FakeGC-v1")
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
    finally:
        gymnasium.registry.pop("icpi/FakeGC-v1", None)


def test_slide_tasks_are_registered():
    assert {"icpi/Slide-v2", "icpi/SlideGC-v2"} <= set(gymnasium.registry)
    assert ENV_IDS["slide"] == "icpi/Slide-v2" and ENV_IDS["slide-gc"] == "icpi/SlideGC-v2"


@pytest.mark.parametrize("name", REAL_TASKS)
def test_real_task_env_passes_the_checker(name):
    env = gymnasium.make(env_id(name))
    checked(env.unwrapped)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(env.unwrapped.task.theta_0)
    assert terminated and reward == -info["cost"] and env.observation_space.contains(obs)


def test_a_real_system_is_made_with_its_executor_and_refused_without_one(tmp_path):
    robot = tmp_path / "robot.py"  # an executor that lands the ball 10 px right of the goal
    robot.write_text(
        "import json, sys\n"
        "request = json.load(sys.stdin)\n"
        "goal = request['goal'] or [300.0, 180.0]\n"
        "print(json.dumps({'states': [[100.0, 180.0], [goal[0] + 10.0, goal[1]]]}))\n"
    )
    eid = env_id("roll-gc-real")
    assert eid in gymnasium.registry
    with pytest.raises(ValueError, match=f"{eid} runs on a real system: give the executor"):
        gymnasium.make(eid)
    env = gymnasium.make(eid, executor=f"{sys.executable} {robot}", disable_env_checker=True)
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [10.0, 0.0]
    obs, reward, terminated, _, info = env.step(np.array([0.1, 0.3, 1.0]))
    assert terminated and reward == -10.0 and info["info"]["executor"].endswith("robot.py")
