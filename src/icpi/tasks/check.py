"""Checking a task against the task interface: every missing or malformed piece in one message.

`Task` (:mod:`icpi.tasks.base`) declares what a task must and may have. A task written outside
the package can still get a piece wrong in ways Python does not catch at class definition: a
policy start outside its bounds, a goal region of the wrong dimension, a goal-conditioned
task without ``instance(goal, seed)`` (hindsight datasets and ``icpi improve --goal`` need it),
a rollout whose states do not have `Task.state_dim` columns. `check` finds them all at once:

* **errors**: the task cannot work as declared (a required member missing or of the wrong
  type or shape, a declared value that contradicts another, a rollout of the wrong shape);
  a plugin's task with an error is not registered (`icpi.tasks.registry`);
* **incomplete**: a capability the task's own declarations promise but it does not provide
  (goal-conditioned without ``instance(goal, seed)``, a real system without ``attach``, a
  hindsight builder without a goal-less instance); the commands that need it refuse, naming
  this;
* **optional**: members the task leaves at their defaults, with what each would enable (the
  In-Weights text, rendering, the figure's axis names).

``icpi tasks --check NAME`` prints the report (and executes ``theta_0`` on instance 0 of a
simulated task to check the rollout's shapes); the registry runs the declaration part on
every task of a plugin as it loads it.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field

import numpy as np

from icpi.tasks.base import PolicySpace, Rollout, Task, TaskInstance
from icpi.tasks.numerics import Tolerance

#: the builders a task may name as `Task.dataset_builder`
BUILDERS = ("brute-force", "hindsight")

#: what each optional method of the interface enables, for the report
ENABLES = {
    "instance": "explicit instances: hindsight datasets (icpi dataset build --builder "
    "hindsight, icpi dataset collect) and icpi improve --goal",
    "describe": "the In-Weights baseline (method in-weights)",
    "attach": "an executor (--executor) for a real system",
    "record": "rendering: icpi render and the frames of icpi figure qualitative",
    "state_labels": "named axes in icpi figure qualitative",
    "goal_region": "--in-goal-region (hindsight guides kept to the goal region)",
}


@dataclass
class TaskReport:
    """The findings of `check` for one task (or task class)."""

    name: str
    errors: list[str] = field(default_factory=list)
    incomplete: list[str] = field(default_factory=list)
    optional: list[str] = field(default_factory=list)
    #: what the check executed (e.g. "rollout of theta_0 on instance 0: cost 0.41 m")
    executed: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No error and nothing incomplete."""
        return not self.errors and not self.incomplete

    def lines(self) -> list[str]:
        """One line per kind of finding (errors, incomplete, optional), each naming every
        piece; "NAME: ok ..." when there is neither an error nor a gap."""
        lines = []
        if self.errors:
            lines.append(f"{self.name}: error: {'; '.join(self.errors)}")
        if self.incomplete:
            lines.append(f"{self.name}: incomplete: {'; '.join(self.incomplete)}")
        if self.ok:
            done = f" ({'; '.join(self.executed)})" if self.executed else ""
            lines.append(f"{self.name}: ok: every required member is declared{done}")
        if self.optional:
            lines.append(f"{self.name}: optional, not declared: {'; '.join(self.optional)}")
        return lines


def implements(task: Task | type[Task], member: str) -> bool:
    """Whether the task (or task class) overrides the optional method `member` of `Task`."""
    cls = task if isinstance(task, type) else type(task)
    return inspect.getattr_static(cls, member) is not inspect.getattr_static(Task, member)


def _abstract(cls: type[Task]) -> list[str]:
    shown = {"sample": "sample(seed)"}
    return [shown.get(n, n) for n in sorted(getattr(cls, "__abstractmethods__", ()))]


def check(task: Task | type[Task], *, execute: bool = True) -> TaskReport:
    """Check a task (or a task class, built once) against the task interface; with `execute`,
    also sample instance 0 and, for a simulated task, execute ``theta_0`` on it."""
    cls = task if isinstance(task, type) else type(task)
    report = TaskReport(name=cls.__name__)
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        report.errors.append(f"{cls!r} is not a subclass of icpi.tasks.Task")
        return report
    missing = _abstract(cls)
    if missing:
        report.errors.append(
            "lacks the required member(s) " + ", ".join(missing) + " (Task declares them: "
            "name, goal_conditioned, space, theta_0, error_bound, sample(seed))"
        )
        return report
    if isinstance(task, type):
        try:
            task = cls()
        except Exception as exc:
            report.errors.append(f"cannot be built without arguments: {_text(exc)}")
            return report
    _declarations(task, report)
    if execute and not report.errors:
        _behaviour(task, report)
    return report


def _text(exc: BaseException) -> str:
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def _read(task: Task, member: str, report: TaskReport) -> tuple[bool, object]:
    try:
        return True, getattr(task, member)
    except Exception as exc:
        report.errors.append(f"{member} cannot be read: {_text(exc)}")
        return False, None


def _declarations(task: Task, report: TaskReport) -> None:
    """The declared members: types, shapes, and what they promise."""
    errors, incomplete, optional = report.errors, report.incomplete, report.optional
    ok, name = _read(task, "name", report)
    if ok:
        if not isinstance(name, str) or not name or any(c in name for c in ":,= \t\n"):
            errors.append(f"name must be a non-empty text without ':', ',', '=' or spaces, got "
                          f"{name!r}")  # fmt: skip
        else:
            report.name = name
    values = {m: _read(task, m, report) for m in (
        "goal_conditioned", "space", "theta_0", "error_bound", "state_dim", "version",
        "cost_unit", "deterministic", "camera", "state_labels", "dataset_builder",
        "goal_region", "hindsight_in_goal_region", "tags", "outcome_tolerance")}  # fmt: skip
    get = {m: v for m, (ok, v) in values.items() if ok}
    for member in ("goal_conditioned", "deterministic", "hindsight_in_goal_region"):
        if member in get and not isinstance(get[member], bool | np.bool_):
            errors.append(f"{member} must be True or False, got {get[member]!r}")
    space = get.get("space")
    if "space" in get and not isinstance(space, PolicySpace):
        errors.append(f"space must be an icpi.tasks.PolicySpace, got {type(space).__name__}")
        space = None
    if space is not None and "theta_0" in get:
        try:
            theta_0 = np.asarray(get["theta_0"], dtype=float).reshape(-1)
        except (TypeError, ValueError):
            theta_0 = None
        if theta_0 is None or theta_0.size != space.dim or not np.all(np.isfinite(theta_0)):
            errors.append(f"theta_0 must be {space.dim} finite numbers {space.names}, got "
                          f"{get['theta_0']!r}")  # fmt: skip
        elif np.any(theta_0 < space.low) or np.any(theta_0 > space.high):
            errors.append(f"theta_0 {theta_0.tolist()} lies outside the policy bounds "
                          f"({space.describe()})")  # fmt: skip
    bound = get.get("error_bound")
    if "error_bound" in get and not (_number(bound) and np.isfinite(bound) and bound > 0):
        errors.append(f"error_bound must be a positive finite number, got {bound!r}")
    dim = get.get("state_dim")
    if "state_dim" in get and not (isinstance(dim, int | np.integer) and not isinstance(
            dim, bool) and dim >= 1):  # fmt: skip
        errors.append(f"state_dim must be an integer >= 1, got {dim!r}")
        dim = None
    if "version" in get:
        from icpi.tasks.registry import version_number

        try:
            version_number(task)
        except Exception:
            errors.append(f"version {get['version']!r} must start with a word ending in its "
                          "number, e.g. 'throw-1: ...' (datasets and the Gymnasium id carry "
                          "it)")  # fmt: skip
    if "outcome_tolerance" in get and not isinstance(get["outcome_tolerance"], Tolerance):
        errors.append(f"outcome_tolerance must be an icpi.tasks.numerics.Tolerance, got "
                      f"{get['outcome_tolerance']!r}")  # fmt: skip
    for member in ("cost_unit", "camera"):
        if member in get and not (isinstance(get[member], str) and get[member]):
            errors.append(f"{member} must be a non-empty text, got {get[member]!r}")
    labels = get.get("state_labels")
    if labels is None and "state_labels" in get:
        optional.append(f"state_labels ({ENABLES['state_labels']})")
    elif labels is not None and dim is not None and (
        not isinstance(labels, tuple | list) or len(labels) != dim
        or not all(isinstance(x, str) for x in labels)
    ):  # fmt: skip
        errors.append(f"state_labels must be {dim} texts (one per state coordinate), got "
                      f"{labels!r}")  # fmt: skip
    region = get.get("goal_region")
    if region is not None and dim is not None:
        try:
            low, high = (np.asarray(c, dtype=float).reshape(-1) for c in region)
            good = low.size == high.size == dim and np.all(high > low)
        except (TypeError, ValueError):
            good = False
        if not good:
            errors.append(f"goal_region must be (lowest corner, highest corner) of {dim} "
                          f"coordinates each, low < high, got {region!r}")  # fmt: skip
    if get.get("hindsight_in_goal_region") and region is None:
        errors.append("hindsight_in_goal_region is True but the task declares no goal_region")
    tags = get.get("tags")
    if "tags" in get and (not isinstance(tags, tuple | list | frozenset | set)
                          or not all(isinstance(t, str) for t in tags)):  # fmt: skip
        errors.append(f"tags must be a tuple of texts, got {tags!r}")
        tags = ()
    deterministic, goal_conditioned = get.get("deterministic"), get.get("goal_conditioned")
    tags = set(tags or ())
    if "simulated" in tags and deterministic is False:
        errors.append("tag 'simulated' contradicts deterministic = False (a real system: tag "
                      "it 'real')")  # fmt: skip
    if "real" in tags and deterministic is True:
        errors.append("tag 'real' contradicts deterministic = True")
    if "goal-conditioned" in tags and goal_conditioned is False:
        errors.append("tag 'goal-conditioned' contradicts goal_conditioned = False")
    builder = get.get("dataset_builder")
    if "dataset_builder" in get and builder not in BUILDERS:
        errors.append(f"dataset_builder must be one of {', '.join(BUILDERS)}, got {builder!r}")
    if builder == "hindsight" and goal_conditioned is False:
        errors.append("dataset_builder 'hindsight' needs a goal-conditioned task")
    if goal_conditioned and not implements(task, "instance"):
        incomplete.append(
            "instance(goal, seed) is not implemented: a goal-conditioned task needs it for "
            f"{ENABLES['instance']}"
        )
    if deterministic is False and not implements(task, "attach"):
        incomplete.append(
            "attach(spec) is not implemented: a real system (deterministic = False) needs it "
            "to take the executor that runs its rollouts (--executor)"
        )
    if not implements(task, "describe"):
        optional.append(f"describe(goal) ({ENABLES['describe']})")
    if region is None and "goal_region" in get and goal_conditioned:
        optional.append(f"goal_region ({ENABLES['goal_region']})")


def _number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _behaviour(task: Task, report: TaskReport) -> None:
    """Sample instance 0 (and, when simulated, execute theta_0 on it): shapes and values."""
    errors = report.errors
    try:
        instance = task.sample(0)
    except Exception as exc:
        errors.append(f"sample(0) raised {_text(exc)}")
        return
    if not isinstance(instance, TaskInstance):
        errors.append(f"sample(0) returned {type(instance).__name__}, not an "
                      "icpi.tasks.TaskInstance")  # fmt: skip
        return
    dim = int(task.state_dim)
    goal = instance.goal
    if goal is not None and np.asarray(goal, dtype=float).reshape(-1).size != dim:
        errors.append(f"sample(0).goal has {np.asarray(goal).size} coordinates, state_dim is "
                      f"{dim}")  # fmt: skip
    if not instance.recordable:
        report.optional.append(f"TaskInstance.record ({ENABLES['record']})")
    if task.goal_conditioned and implements(task, "instance") and goal is not None:
        try:
            again = task.instance(np.asarray(goal, dtype=float), seed=0)
            same = np.allclose(np.asarray(again.goal, dtype=float), goal)
        except Exception as exc:
            errors.append(f"instance(goal, seed=0) raised {_text(exc)}")
        else:
            if not same:
                errors.append(f"instance(goal, seed=0) has goal {again.goal!r}, not the goal "
                              f"{goal!r} it was given")  # fmt: skip
    if not task.deterministic:
        report.executed.append("instance 0 sampled; a real system's rollout is not executed")
        return
    try:
        rollout = instance.rollout(task.theta_0)
    except Exception as exc:
        errors.append(f"rollout(theta_0) on instance 0 raised {_text(exc)}")
        return
    if not isinstance(rollout, Rollout):
        errors.append(f"rollout(theta_0) returned {type(rollout).__name__}, not an "
                      "icpi.tasks.Rollout")  # fmt: skip
        return
    _rollout_shapes(task, rollout, dim, errors)
    if not errors:
        report.executed.append(
            f"rollout of theta_0 on instance 0: cost {rollout.cost:.4g} {task.cost_unit}, "
            f"{len(rollout.states)} states"
        )


def _rollout_shapes(task: Task, rollout: Rollout, dim: int, errors: list[str]) -> None:
    states = np.asarray(rollout.states, dtype=float)
    if states.ndim != 2 or states.shape[1] != dim or len(states) < 1:
        errors.append(f"rollout states have shape {states.shape}, expected (T >= 1, {dim}) "
                      "(state_dim columns)")  # fmt: skip
    times = None if rollout.times is None else np.asarray(rollout.times, dtype=float)
    if times is None or times.shape != (len(states),):
        errors.append(f"rollout times must be {len(states)} seconds (one per state), got "
                      f"shape {None if times is None else times.shape}")  # fmt: skip
    for member in ("error", "goal"):
        value = np.asarray(getattr(rollout, member), dtype=float).reshape(-1)
        if value.size != dim or not np.all(np.isfinite(value)):
            errors.append(f"rollout {member} must be {dim} finite numbers, got "
                          f"{getattr(rollout, member)!r}")  # fmt: skip
    cost = rollout.cost
    if not (_number(cost) and np.isfinite(cost) and cost >= 0):
        errors.append(f"rollout cost must be a finite number >= 0, got {cost!r}")
    error = np.asarray(rollout.error, dtype=float).reshape(-1)
    if error.size == dim and np.any(np.abs(error) > float(task.error_bound)):
        errors.append(f"rollout error {error.tolist()} exceeds error_bound "
                      f"{task.error_bound} (the bound must hold for every rollout)")  # fmt: skip
    theta = np.asarray(rollout.theta, dtype=float).reshape(-1)
    if theta.size != task.space.dim:
        errors.append(f"rollout theta has {theta.size} values, the policy space "
                      f"{task.space.dim}")  # fmt: skip
