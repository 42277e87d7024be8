"""Tasks from outside the package: installed plugins (entry points ``icpi.tasks``), modules
named as ``MODULE:NAME``, and plugins that fail (one line each, the others unaffected)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import uuid
import warnings
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import icpi.tasks  # noqa: E402
from icpi.tasks import PluginWarning, TaskError  # noqa: E402
from icpi.tasks import registry as reg  # noqa: E402
from plugin_site import PluginSite, icpi_command  # noqa: E402

#: a small valid task; {name}, {cls} and {extra} are filled in per plugin
TASK_SOURCE = """
import numpy as np
from icpi.tasks import PolicySpace, Rollout, Task, TaskInstance
from icpi.tasks.base import check_seed


class Point(TaskInstance):
    def __init__(self, task, seed, goal):
        self.task, self.seed, self.tau, self.goal = task, seed, {{"goal": goal}}, np.array([goal])

    def rollout(self, theta):
        requested, executed, clipped = self.task.space.check(theta)
        state = executed[:1] * 2.0
        error = state - self.goal
        return Rollout(executed, requested, clipped, state[None, :], np.zeros(1),
                       self.goal.copy(), error, float(abs(error[0])))


class {cls}(Task):
    name = "{name}"
    goal_conditioned = False
    tags = ("simulated",)
    space = PolicySpace(("x",), ("m",), np.array([0.0]), np.array([1.0]))
    theta_0 = np.array([0.5])
    error_bound = 5.0
    state_dim = 1
{extra}
    def sample(self, seed):
        return Point(self, check_seed(seed), 1.5)


TASKS = ({cls},)
"""


def task_module(name: str, cls: str = "Mine", extra: str = "") -> str:
    return TASK_SOURCE.format(name=name, cls=cls, extra=textwrap.indent(extra, "    "))


@pytest.fixture
def fresh_registry(monkeypatch):
    """The registry as a process has it after loading the built-in tasks, restored after the
    test; returns a function that loads the entry points of `site` into it."""
    icpi.tasks.names()
    monkeypatch.setattr(reg, "_REGISTRY", dict(reg._REGISTRY))
    monkeypatch.setattr(reg, "_FAILURES", [])
    monkeypatch.setattr(reg, "_modules_loaded", set())

    def load(site: PluginSite) -> list[str]:
        site.activate(monkeypatch)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reg.load_entry_points()
        return [str(w.message) for w in caught if issubclass(w.category, PluginWarning)]

    return load


def unique(prefix: str) -> str:
    """A module name no other test uses (modules stay imported for the session)."""
    return f"{prefix}_{uuid.uuid4().hex[:8]}"


def test_an_installed_plugin_adds_its_tasks_with_their_source(tmp_path, fresh_registry):
    module = unique("lab_tasks")
    site = PluginSite(tmp_path).add(
        "my-lab-tasks", "2.3", {"icpi.tasks": {"lab": module}},
        {f"{module}.py": task_module("lab-reach")},
    )  # fmt: skip
    assert fresh_registry(site) == []
    assert "lab-reach" in icpi.tasks.names()
    entry = icpi.tasks.spec("lab-reach")
    assert entry.source.as_json() == {
        "kind": "entry-point", "module": module, "distribution": "my-lab-tasks",
        "version": "2.3", "entry_point": f"lab = {module}",
    }  # fmt: skip
    assert entry.reference == "lab-reach"  # a fresh process loads the same entry points
    assert icpi.tasks.make("lab-reach").sample(0).rollout([0.5]).cost == pytest.approx(0.5)
    assert entry.tags == {"simulated"}


def test_a_plugin_naming_one_task_class_registers_it(tmp_path, fresh_registry):
    module = unique("one_class")
    site = PluginSite(tmp_path).add(
        "one-class", "1.0", {"icpi.tasks": {"x": f"{module}:Reach"}},
        {f"{module}.py": task_module("one-reach", cls="Reach")},
    )  # fmt: skip
    assert fresh_registry(site) == []
    assert icpi.tasks.spec("one-reach").source.distribution == "one-class"


def test_a_broken_plugin_is_one_line_and_the_others_load(tmp_path, fresh_registry):
    good, bad, wrong, taken = (unique(p) for p in ("good", "bad", "wrong", "taken"))
    site = (
        PluginSite(tmp_path)
        .add("good-tasks", "1.0", {"icpi.tasks": {"good": good}},
             {f"{good}.py": task_module("good-reach")})
        .add("bad-tasks", "0.1", {"icpi.tasks": {"bad": bad}},
             {f"{bad}.py": "import numpy\nraise RuntimeError('no robot\\nconnected')\n"})
        .add("wrong-tasks", "0.2", {"icpi.tasks": {"wrong": f"{wrong}:helper"}},
             {f"{wrong}.py": "def helper():\n    pass\n"})
        .add("taken-tasks", "0.3", {"icpi.tasks": {"taken": taken}},
             {f"{taken}.py": task_module("slide")})
    )  # fmt: skip
    messages = fresh_registry(site)
    assert len(messages) == 3 and all("\n" not in m for m in messages)
    by_plugin = {m.split(" (")[0]: m for m in messages}
    assert "RuntimeError: no robot connected" in by_plugin["plugin bad-tasks 0.1"]
    assert f"entry point icpi.tasks: bad = {bad}" in by_plugin["plugin bad-tasks 0.1"]
    assert "neither a module with a TASKS tuple nor a Task class" in by_plugin[
        "plugin wrong-tasks 0.2"]  # fmt: skip
    assert "task 'slide' is already registered (by icpi" in by_plugin["plugin taken-tasks 0.3"]
    assert "good-reach" in icpi.tasks.names()
    assert icpi.tasks.spec("slide").source.kind == "builtin"
    with pytest.raises(TaskError, match="unknown task 'bad-reach'.*plugin bad-tasks 0.1"):
        icpi.tasks.make("bad-reach")


def test_a_plugin_task_that_fails_the_check_names_every_problem_and_is_not_registered(
    tmp_path, fresh_registry
):
    module = unique("sloppy")
    extra = ('theta_0 = np.array([2.0])\nstate_labels = ("a", "b")\nversion = "beta"\n'
             'tags = ("simulated", "paper")\n')  # fmt: skip
    site = PluginSite(tmp_path).add(
        "sloppy", "0.0.1", {"icpi.tasks": {"sloppy": module}},
        {f"{module}.py": task_module("sloppy-reach", extra=extra)},
    )  # fmt: skip
    (message,) = fresh_registry(site)
    assert "plugin sloppy 0.0.1 (entry point icpi.tasks: sloppy" in message
    for needle in (
        "theta_0 [2.0] lies outside the policy bounds",
        "state_labels must be 1 texts",
        "version 'beta' must start with a word",
    ):
        assert needle in message  # fmt: skip
    assert "sloppy-reach" not in icpi.tasks.names()


def test_an_incomplete_plugin_task_is_registered_with_a_warning_naming_the_gap(
    tmp_path, fresh_registry
):
    module = unique("gc_no_instance")
    site = PluginSite(tmp_path).add(
        "gc-tasks", "1.0", {"icpi.tasks": {"gc": module}},
        {f"{module}.py": task_module("gc-reach", extra="goal_conditioned = True\n")},
    )  # fmt: skip
    (message,) = fresh_registry(site)
    assert "task 'gc-reach' is incomplete: instance(goal, seed) is not implemented" in message
    assert "gc-reach" in icpi.tasks.names()


def test_module_colon_name_imports_the_module_from_the_current_directory(
    tmp_path, monkeypatch, fresh_registry
):
    module = unique("my_tasks")
    (tmp_path / f"{module}.py").write_text(task_module("here-reach"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    task = icpi.tasks.make(f"{module}:here-reach")
    assert task.name == "here-reach"
    entry = icpi.tasks.spec("here-reach")
    assert entry.source.kind == "module" and entry.source.module == module
    assert entry.reference == f"{module}:here-reach"
    assert icpi.tasks.make(f"{module}:here-reach").name == "here-reach"  # imported once
    with pytest.raises(TaskError, match=f"module '{module}' registers no task 'there'; it "
                       "registers: here-reach"):  # fmt: skip
        icpi.tasks.make(f"{module}:there")


def test_module_colon_name_refuses_a_missing_or_broken_module_in_one_line(
    tmp_path, monkeypatch, fresh_registry
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TaskError, match="cannot import module 'no_such_tasks_xyz' .*PYTHONPATH"):
        icpi.tasks.make("no_such_tasks_xyz:reach")
    module = unique("broken")
    (tmp_path / f"{module}.py").write_text("import numpy\n1 / 0\n")
    with pytest.raises(TaskError, match=f"module '{module}' failed to import: ZeroDivisionError"):
        icpi.tasks.make(f"{module}:reach")


def test_the_command_line_lists_plugins_and_reports_a_broken_one_without_a_traceback(tmp_path):
    good, bad = unique("cli_good"), unique("cli_bad")
    site = (
        PluginSite(tmp_path)
        .add("cli-good", "1.2", {"icpi.tasks": {"good": good}},
             {f"{good}.py": task_module("cli-reach")})
        .add("cli-bad", "0.9", {"icpi.tasks": {"bad": bad}},
             {f"{bad}.py": "raise ImportError('needs the vendor SDK')\n"})
    )  # fmt: skip
    run = subprocess.run([*icpi_command(), "tasks"], capture_output=True, text=True,
                         env=site.env(COLUMNS="250"), cwd=tmp_path)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "cli-reach" in run.stdout
    assert "cli-reach: version 1; from cli-good 1.2 (plugin good)" in run.stdout
    assert "slide-gc" in run.stdout
    assert "Traceback" not in run.stderr
    (line,) = [s for s in run.stderr.splitlines() if "cli-bad" in s]
    assert f"plugin cli-bad 0.9 (entry point icpi.tasks: bad = {bad}) was not loaded: " \
           "ImportError: needs the vendor SDK" in line  # fmt: skip
