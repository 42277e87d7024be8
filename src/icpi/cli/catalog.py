"""What icpi knows: its tasks (``icpi tasks``, ``--check`` against the task interface), its
methods and their options (``icpi methods``), and one policy executed and rendered
(``icpi render``)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import typer

from icpi.cli.console import (
    console,
    print_table,
    renamed,
    say,
    split_values,
    user_errors,
)
from icpi.cli.options import (
    Camera,
    Fps,
    MethodName,
    OldSeed,
    Opt,
    TaskCheck,
)


def tasks_command(check: TaskCheck = None) -> None:
    """List the registered tasks (built-in and plugins) with their policy bounds, units and
    source; --check checks tasks against the task interface."""
    import icpi.tasks

    with user_errors():
        if check is not None:
            check_tasks(split_values([check]) or ["all"])
            return
        rows, versions = [], []
        for name in icpi.tasks.names():
            entry = icpi.tasks.spec(name)
            try:
                task = entry.build()
                eid = icpi.tasks.env_id(task)
            except Exception as exc:  # a plugin's task that cannot be built: say so, go on
                say(f"task {name!r} ({entry.source.describe()}) cannot be built: "
                    f"{type(exc).__name__}: {exc}", prefix="[yellow]warning:[/yellow] ",
                    err=True)  # fmt: skip
                continue
            s = task.space
            bounds = [f"{n} [{lo:g}, {hi:g}] {u}" for n, u, lo, hi in zip(s.names, s.units,
                      s.low, s.high, strict=True)]  # fmt: skip
            goal = "conditioned" if task.goal_conditioned else "fixed"
            theta_0 = "\n".join(f"{v:g}" for v in task.theta_0)
            state = f"{task.state_dim} {task.cost_unit}"
            rows.append((name, goal, "\n".join(bounds), theta_0, state, eid))
            versions.append(f"{name}: version {task.version}; from {entry.source.describe()}")
        columns = ("task", "goal", "policy theta: bounds, units", "theta_0", "state",
                   "gymnasium id")  # fmt: skip
        print_table(
            "icpi tasks",
            columns,
            rows,
            caption="theta_0: the start of every method; "
            "state: dimension and unit; icpi tasks --check NAME: the task interface",
        )
        for line in versions:
            say(line, style="dim")


def check_tasks(references: list[str]) -> None:
    """`icpi tasks --check`: each task's report (`icpi.tasks.check`), one line per kind of
    finding; exit status 1 when a task has an error or is incomplete. The warnings of loading
    a plugin's incomplete task are not shown: its report says the same."""
    import icpi.tasks

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", icpi.tasks.PluginWarning)
        chosen = icpi.tasks.names() if references == ["all"] else references
        failures = icpi.tasks.plugin_failures()
    failed = False
    for failure in failures:
        say(failure.message, prefix="[bold red]error:[/bold red] ")
        failed = True
    for reference in chosen:
        with console.status(f"checking {reference} ..."), warnings.catch_warnings():
            warnings.simplefilter("ignore", icpi.tasks.PluginWarning)
            try:
                task = icpi.tasks.make(reference)
            except icpi.tasks.TaskError:
                raise
            except Exception as exc:
                report = icpi.tasks.TaskReport(reference, errors=[
                    f"cannot be built: {type(exc).__name__}: {exc}"])  # fmt: skip
            else:
                report = icpi.tasks.check(task)
        for line in report.lines():
            say(line)
        failed = failed or not report.ok
    if failed:
        raise typer.Exit(1)


def methods_command(name: MethodName = None) -> None:
    """List the registered methods (Table 1 order) with their options (`--option NAME=VALUE`)."""
    with user_errors():
        import icpi.methods

        if name is not None:
            entry = icpi.methods.spec(name)
            if not entry.options:
                console.print(f"{entry.name} accepts no options")
                return
            rows = []
            for option in entry.options:
                default = repr(option.default)
                if option.choices is not None:
                    default += "\none of " + ", ".join(repr(c) for c in option.choices)
                rows.append((option.name, option.type.__name__, default, option.help))
            title = f"options of {entry.name} ({entry.label})"
            print_table(title, ("option", "type", "default", "help"), rows)
            return
        yes = {True: "yes", False: "no"}
        rows = [(e.name, e.label, e.group, yes[e.needs_dataset], yes[e.uses_llm],
                 ", ".join(sorted(e.tags)), ", ".join(o.name for o in e.options), e.source)
                for e in icpi.methods.specs()]  # fmt: skip
        columns = ("method", "label", "group", "dataset", "LLM", "tags", "options", "from")
        print_table("icpi methods", columns, rows, caption="icpi methods NAME: a method's options")


def render_command(
    task: Annotated[str, Opt("--task", "-t", help="Task to render.")],
    theta: Annotated[str, Opt(help="The policy, comma-separated: V1,V2,V3.")],
    out: Annotated[Path, Opt(help="File to write: .mp4, .gif or .png (key frames).")],
    instance: Annotated[int, Opt(help="Instance (seed) whose hidden parameters to use.")] = 0,
    width: Annotated[int, Opt(help="Frame width, pixels.")] = 640,
    height: Annotated[int, Opt(help="Frame height, pixels.")] = 480,
    fps: Fps = 30.0,
    camera: Camera = None,
    frames: Annotated[int, Opt(help="Key frames of a .png strip.")] = 6,
    old_seed: OldSeed = None,
) -> None:
    """Execute one policy on one instance and render it offscreen (MuJoCo's renderer; set
    MUJOCO_GL=egl or osmesa on a headless machine): a video, or a .png strip of key frames."""
    import icpi.tasks
    from icpi.experiments import check_count, parse_theta, progress_bar

    seed = renamed("--seed", "--instance", old_seed, instance)
    with user_errors():
        check_count("--instance", seed, 0)
        check_count("--frames", frames, 1)
        icpi.tasks.output_format(out)
        values = parse_theta(theta)
        the_task = icpi.tasks.make(task)
        sampled = the_task.sample(seed)
        with progress_bar(f"{task}: simulating", console, working=f"{task}: rendering") as report:
            rendered = icpi.tasks.render_rollout(
                sampled, values, out, width=width, height=height, fps=fps, camera=camera,
                key_frames=frames, progress=report,
            )  # fmt: skip
    say(rendered.summary(the_task.cost_unit, the_task.space))
