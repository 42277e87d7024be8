"""The task registry and the declared task interface: registration beside each task's code,
tags that say what a task is, laziness, and required members that a task cannot leave out."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import icpi.tasks
from icpi.tasks import PolicySpace, Task, TaskError
from icpi.tasks.registry import BUILTIN_MODULES

PAPER_ORDER = ["slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc", "roll-gc-real"]


def test_importing_the_package_imports_no_task_module_and_no_mujoco():
    code = (
        "import sys, icpi.tasks; "
        "print(sorted(m for m in sys.modules if m == 'mujoco' or m.startswith('icpi.tasks.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = eval(out.stdout)
    assert "mujoco" not in loaded
    assert not [m for m in loaded if m in BUILTIN_MODULES or m.endswith((".slide", ".roll"))]


def test_every_task_module_declares_its_tasks_and_they_are_registered_in_its_order():
    # (an installed plugin's tasks may come after them: the built-in ones are these)
    builtin = [n for n in icpi.tasks.names() if icpi.tasks.spec(n).source.kind == "builtin"]
    assert builtin == sorted(PAPER_ORDER)
    assert icpi.tasks.names("paper") == PAPER_ORDER  # with tags: registration order


@pytest.mark.parametrize("name", PAPER_ORDER)
def test_the_tags_say_what_the_task_is(name):
    task, tags = icpi.tasks.make(name), icpi.tasks.spec(name).tags
    assert ("goal-conditioned" in tags) == task.goal_conditioned
    assert ("simulated" in tags) == task.deterministic and ("real" in tags) != task.deterministic
    assert tags == set(type(task).tags)


def test_tags_select_tasks_as_the_presets_read_them():
    def builtin(*tags: str) -> list[str]:  # an installed plugin's tasks may carry them too
        return [n for n in icpi.tasks.names(*tags) if icpi.tasks.spec(n).source.kind == "builtin"]

    assert icpi.tasks.names("paper", "simulated") == PAPER_ORDER[:-1]
    assert icpi.tasks.names("quickstart") == ["slide", "slide-gc"]
    assert builtin("real") == ["roll-gc-real"]
    assert builtin("goal-conditioned", "simulated") == ["slide-gc", "rope-swing-gc", "roll-gc"]
    assert icpi.tasks.names("no-such-tag") == []


class Mine(Task):
    name = "mine"
    goal_conditioned = False
    space = PolicySpace(("a",), ("m",), np.zeros(1), np.ones(1))
    theta_0 = np.full(1, 0.5)
    error_bound = 1.0

    def sample(self, seed: int):
        raise NotImplementedError


def test_a_task_registered_elsewhere_joins_with_its_tags():
    icpi.tasks.register("mine", Mine, tags=("simulated", "paper"))
    try:
        assert icpi.tasks.names("paper", "simulated")[-1] == "mine"
        assert isinstance(icpi.tasks.make("mine"), Mine)
        with pytest.raises(ValueError, match="'mine' is already registered"):
            icpi.tasks.register("mine", Mine)
        icpi.tasks.register("mine-lazily", "test_registration:Mine")
        assert isinstance(icpi.tasks.make("mine-lazily"), Mine)
    finally:
        icpi.tasks.registry._REGISTRY.pop("mine", None)
        icpi.tasks.registry._REGISTRY.pop("mine-lazily", None)


def test_an_unknown_task_lists_the_known_ones():
    # plugin or module tasks registered by other tests may stand among the built-in ones
    with pytest.raises(
        TaskError, match="unknown task 'slid'; known tasks: (.*, )?roll-gc, .*slide-gc"
    ):
        icpi.tasks.make("slid")


@pytest.mark.parametrize("member", ["name", "goal_conditioned", "space", "theta_0",
                                    "error_bound", "sample"])  # fmt: skip
def test_a_task_without_a_required_member_cannot_be_built(member):
    body = {k: v for k, v in vars(Mine).items() if k != member and not k.startswith("__")}
    Incomplete = type("Incomplete", (Task,), body)
    with pytest.raises(TypeError, match=f"abstract.*{member}"):
        Incomplete()


def test_optional_members_have_their_documented_defaults_and_refusals():
    task = Mine()
    assert (task.state_dim, task.version, task.cost_unit, task.camera) == (2, "1", "m", "overview")
    assert task.deterministic and task.state_labels is None and task.goal_region is None
    assert task.dataset_builder == "brute-force" and not task.hindsight_in_goal_region
    assert task.tags == ()
    with pytest.raises(TaskError, match="'mine' builds no instance from explicit parameters"):
        task.instance(np.zeros(2), seed=0)
    with pytest.raises(TaskError, match="'mine' cannot take an executor"):
        task.attach("manual")
    with pytest.raises(TaskError, match="'mine' has no In-Weights description"):
        task.describe(np.zeros(2))
