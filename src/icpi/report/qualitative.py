"""The paper's qualitative figure (Fig. 4) for one recorded episode: `icpi figure qualitative`.

For one (task, method, model, instance) episode of a run folder, every iteration's rollout is
re-executed from its recorded theta (the tasks are deterministic; each re-executed cost and
error must equal the record, bit for bit on the numerics that recorded it and within the
task's tolerance on others, as a resume checks them, else the figure refuses: it would not
show the run), and drawn in one picture:

* left: the state path s_1..T of every iteration -- the puck's centre on the table plane for
  the slide tasks, the rope tip in the swing plane for the rope tasks -- coloured by
  iteration (a colour bar), the point the error is measured at (s_t = tau_g + e, the puck's
  rest position or the tip's closest approach) as a dot, the goal tau_g as a star, the best
  iteration drawn thick and named in the legend with its cost; failed iterations are listed
  (they have no path). A 1-D state is drawn against time (the goal a line), a state of 3 or
  more coordinates in 3-D (the first three); the middle panel, around the goal, is the plane
  of the offsets for a 2-D state and each coordinate of s_t - tau_g against the iteration
  otherwise. Any policy dimension: theta is written out in full;
* right: rendered key frames, evenly spaced in time, of the first rollout (iteration 0,
  theta_0) and of the best one.

Frames come from the task's recording of a rollout (``TaskInstance.record``: the compiled
model and full-physics states) rendered offscreen with ``icpi.tasks.render`` from the
task's camera; without a working GL backend the figure fails with the renderer's error
naming ``MUJOCO_GL``, unless it is asked for without frames (``--frames 0``). A task whose
instances do not record (no scene: ``TaskInstance.recordable`` False) is drawn without frames
and a warning says so. A real system (``Task.deterministic`` False) cannot be re-executed and
is refused. A plugin's or a module's task is found as the run's config records it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from icpi.errors import InputError
from icpi.experiments.episodes import ResumeError, check_reexecution, recorded_rollout
from icpi.experiments.store import to_jsonable
from icpi.report.plot import save_figure
from icpi.report.style import check_format, figure_path
from icpi.report.summary import Run, display_name, load_run, run_models
from icpi.tasks.base import TaskError
from icpi.tasks.render import GOAL_COLOR

#: (frame times s, frames (H, W, 3) uint8) of `n` key frames of the rollout of `theta` on
#: `instance`
FrameSource = Callable[[Any, np.ndarray, int], tuple[np.ndarray, list[np.ndarray]]]

#: key frames per rendered rollout, and their size in pixels
FRAMES = 4
FRAME_SIZE = (320, 240)


class FigureError(InputError):
    """A figure that cannot be drawn as asked (no such episode, a task that cannot replay)."""


@dataclass
class Iteration:
    """One re-executed iteration of the episode (rollout None: it failed)."""

    iteration: int
    theta: np.ndarray
    cost: float | None
    rollout: Any | None
    failure: str | None = None


@dataclass
class Replayed:
    """An episode re-executed from its records (a real system's: as recorded)."""

    task: Any
    instance: Any
    method: str
    model: str | None
    iterations: list[Iteration]

    @property
    def best(self) -> Iteration:
        done = [it for it in self.iterations if it.rollout is not None]
        return min(done, key=lambda it: (it.cost, it.iteration))

    @property
    def first(self) -> Iteration:
        return self.iterations[0]


def episode_records(
    run: Run, task: str, instance: int, method: str, model: str | None = None
) -> tuple[list[dict], str | None]:
    """The records of one episode of `run` (in iteration order) and its model; an episode
    that is not there is refused, naming what the run holds."""
    records = [r for r in run.records if r["task"] == task]
    if not records:
        held = sorted({r["task"] for r in run.records})
        raise FigureError(f"the run holds no task {task!r}; its tasks: {', '.join(held)}")
    records = [r for r in records if r["method"] == method]
    if not records:
        held = sorted({r["method"] for r in run.records if r["task"] == task})
        raise FigureError(
            f"the run holds no method {method!r} on task {task!r}; its methods there: "
            f"{', '.join(held)} (choose one with --method)"
        )
    models = [m for m in run_models(run.records, run.config) if any(r.get("model") == m
              for r in records)]  # fmt: skip
    if model is None:
        model = models[0] if models else None
    elif model not in models:
        raise FigureError(
            f"method {method!r} did not run with model {model!r} on task {task!r}; its "
            f"models: {', '.join(models) or 'none'}"
        )
    records = [r for r in records if r.get("model") == model]
    episode = sorted(
        (r for r in records if int(r["instance"]) == instance), key=lambda r: int(r["iteration"])
    )
    if not episode:
        held = sorted({int(r["instance"]) for r in records})
        shown = ", ".join(map(str, held[:20])) + (" ..." if len(held) > 20 else "")
        raise FigureError(
            f"the run holds no episode of {method!r} on {task!r} for instance {instance}; its "
            f"instances: {shown}"
        )
    return episode, model


def replay_episode(
    records: Sequence[Mapping[str, Any]], task: Any, method: str, model: str | None
) -> Replayed:
    """Re-execute every recorded iteration; each result must agree with its record (bit for
    bit on the recording numerics, within the task's tolerance on others). A real system's
    (not deterministic) iterations are taken as recorded: nothing is executed again."""
    if not task.deterministic:
        return _as_recorded(records, task, method, model)
    seed = int(records[0]["instance"])
    instance = task.sample(seed)
    where = f"task {task.name!r}, method {method!r}, instance {seed}"
    if "tau" in records[0] and to_jsonable(records[0]["tau"]) != to_jsonable(instance.tau):
        raise FigureError(
            f"{where}: task.sample({seed}) now gives tau={instance.tau}, the record has "
            f"{records[0]['tau']}; the task changed since the run"
        )
    iterations = []
    for record in records:
        number = int(record["iteration"])
        if record.get("failed"):
            theta = np.asarray(record.get("theta") or [], dtype=float)
            iterations.append(Iteration(number, theta, None, None, record.get("failure")))
            continue
        # the executed (in-bounds) theta: executing it again gives the recorded rollout
        rollout = instance.rollout(record["theta"])
        try:
            check_reexecution(task, record, rollout.cost, rollout.error, where,
                              ending="the figure would not show the run")  # fmt: skip
        except ResumeError as exc:
            raise FigureError(str(exc)) from None
        # the recorded cost (on other numerics the re-executed one is within the tolerance)
        iterations.append(Iteration(number, rollout.theta, float(record["cost"]), rollout))
    if not any(it.rollout is not None for it in iterations):
        raise FigureError(f"{where}: no rollout of the episode succeeded; nothing to draw")
    return Replayed(task, instance, method, model, iterations)


def _as_recorded(
    records: Sequence[Mapping[str, Any]], task: Any, method: str, model: str | None
) -> Replayed:
    """The episode of a real system as its records hold it (states, times, goal, error)."""
    seed = int(records[0]["instance"])
    where = f"task {task.name!r}, method {method!r}, instance {seed}"
    goal = np.asarray(records[0]["goal"], dtype=float)
    try:
        # the recorded goal (icpi improve --goal fixes it; a sample would draw another)
        instance = task.instance(goal, seed=seed)
    except TaskError as exc:
        raise FigureError(
            f"{where}: the task refuses the recorded goal {goal.tolist()}: {exc}"
        ) from None
    iterations = []
    for record in records:
        number = int(record["iteration"])
        if record.get("failed"):
            theta = np.asarray(record.get("theta") or [], dtype=float)
            iterations.append(Iteration(number, theta, None, None, record.get("failure")))
            continue
        try:
            rollout = recorded_rollout(task.name, record, where)
        except ResumeError as exc:
            raise FigureError(str(exc)) from None
        iterations.append(Iteration(number, rollout.theta, float(record["cost"]), rollout))
    if not any(it.rollout is not None for it in iterations):
        raise FigureError(f"{where}: no rollout of the episode succeeded; nothing to draw")
    return Replayed(task, instance, method, model, iterations)


def outcome_time(rollout: Any) -> float:
    """The time (s) of the state sample nearest to s_t = goal + error: when the puck came to
    rest, or when the rope tip passed closest to the goal."""
    outcome = np.asarray(rollout.goal, dtype=float) + np.asarray(rollout.error, dtype=float)
    states = np.asarray(rollout.states, dtype=float)
    return float(rollout.times[int(np.argmin(np.linalg.norm(states - outcome, axis=1)))])


def key_frame_times(rollout: Any, n: int) -> np.ndarray:
    """`n` times over the rollout (s): evenly spaced from its first to its last state, the
    one nearest to the outcome's time (`outcome_time`) moved onto it."""
    times = np.asarray(rollout.times, dtype=float)
    keys = np.linspace(times[0], times[-1], n)
    if n > 1:
        keys[int(np.argmin(np.abs(keys - outcome_time(rollout))))] = outcome_time(rollout)
    return np.sort(keys)


def _task_frames(instance: Any, theta: np.ndarray, n: int) -> tuple[np.ndarray, list]:
    """`n` key frames of the rollout of `theta`, evenly spaced in time, from the task's
    recording of it (`TaskInstance.record`: the compiled model and its full-physics states)
    rendered with ``icpi.tasks.render`` from the recording's camera, aimed at what the key
    frames show and the goal where the task allows it (`Task.fit_camera`), with the goal
    drawn (`TaskInstance.goal_marker`)."""
    from icpi.tasks import TaskError
    from icpi.tasks.render import Renderer, fit_view

    try:
        recording = instance.record(theta)
    except TaskError as exc:  # e.g. a real system: `TaskInstance.record` refuses by name
        raise FigureError(f"{exc}; draw the figure without frames (--frames 0)") from exc
    times = np.asarray(recording.times, dtype=float)
    keys = key_frame_times(recording.rollout, n)
    picks = np.unique([int(np.argmin(np.abs(times - t))) for t in keys])
    width, height = FRAME_SIZE
    goal = recording.goal
    view: Any = recording.camera
    if recording.fit_camera:
        at = None if goal is None else goal.position
        view = fit_view(recording.model, recording.states[picks], recording.camera, points=at,
                        aspect=width / height)  # fmt: skip
    markers = [goal] if goal is not None else []
    with Renderer(recording.model, width=width, height=height) as renderer:
        frames = [
            np.array(renderer.render_state(recording.states[i], view, markers=markers))
            for i in picks
        ]
    return times[picks], frames


def _theta_text(task: Any, theta: np.ndarray) -> str:
    """theta under the policy parameters' names and units: "angle 0.000 rad, distance ..."."""
    values = np.asarray(theta, dtype=float)
    space = task.space
    if space.dim != values.size:
        return "(" + ", ".join(f"{v:.3f}" for v in values) + ")"
    return ", ".join(
        f"{n} {v:.3f} {u}" for n, u, v in zip(space.names, space.units, values, strict=True)
    )


def _state_labels(task: Any, dim: int) -> list[str]:
    """Axis names of the state coordinates: the task's `state_labels` when it declares
    `dim` of them, else "s_t, first coordinate", ..."""
    labels, unit = task.state_labels, task.cost_unit
    if labels is not None and len(labels) == dim:
        return [f"{label} [{unit}]" for label in labels]
    ordinals = ("first", "second", "third")
    return [f"s_t, {ordinals[i] if i < 3 else f'coordinate {i + 1}'}"
            + (" coordinate" if i < 3 else "") + f" [{unit}]" for i in range(dim)]  # fmt: skip


def draw(
    replayed: Replayed,
    path: str | Path,
    *,
    frames: FrameSource | None = _task_frames,
    n_frames: int = FRAMES,
    models: Sequence[str] = (),
) -> Path:
    """Save the qualitative figure of `replayed` at `path` (PNG, PDF or SVG by its suffix;
    `frames` None: the state panels alone; a task whose instances cannot record is drawn
    without frames, with a warning). The state panel depends on the state dimension k: the
    plane of the two coordinates for k = 2, the coordinate against time for k = 1, a 3-D view
    of the first three for k >= 3; the panel around the goal shows the offset s_t - tau_g (the
    plane for k = 2, each coordinate against the iteration otherwise)."""
    path = Path(path)
    task, its = replayed.task, replayed.iterations
    unit = task.cost_unit
    best, first = replayed.best, replayed.first
    if frames is _task_frames and not replayed.instance.recordable:
        why = ("is a real system: the figure shows its recorded states" if not task.deterministic
               else "does not record its rollouts (TaskInstance.record): the figure shows its "
               "states")  # fmt: skip
        warnings.warn(f"task {task.name!r} {why} without rendered frames", stacklevel=2)
        frames = None
    rendered: list[tuple[str, np.ndarray, list[np.ndarray], float]] = []
    if frames is not None:
        for it in [first] if first is best else [first, best]:
            if it.rollout is None:
                continue
            times, images = frames(replayed.instance, it.theta, n_frames)
            name = "first (theta_0)" if it is first else "best"
            title = (f"{name}: iteration {it.iteration}, cost {it.cost:.4f} {unit}\n"
                     f"{_theta_text(task, it.theta)}")  # fmt: skip
            rendered.append((title, np.asarray(times), list(images), outcome_time(it.rollout)))

    goal = np.asarray(replayed.instance.goal, dtype=float).reshape(-1)
    dim = goal.size
    columns = max((len(images) for _, _, images, _ in rendered), default=0)
    fig = Figure(figsize=(10.5 + 2.0 * columns, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    rows = max(len(rendered), 1)
    grid = fig.add_gridspec(rows, 2 + columns, width_ratios=[3.2, 2.4] + [1.25] * columns)
    ax = fig.add_subplot(grid[:, 0], projection="3d" if dim >= 3 else None)
    zoom = fig.add_subplot(grid[:, 1])

    cmap = colormaps["viridis"]
    norm = Normalize(vmin=0, vmax=max(max(it.iteration for it in its), 1))
    scale, zoom_unit = (1000.0, "mm") if unit == "m" else (1.0, unit)
    labels = _state_labels(task, dim)
    panel = {1: _line_panel, 2: _plane_panel}.get(dim, _space_panel)
    panel(ax, replayed, goal, cmap, norm, labels)
    if dim == 2:
        _plane_zoom(zoom, its, goal, best, cmap, norm, scale)
        zoom.set_xlabel(f"offset from the goal [{zoom_unit}]")
    else:
        _offset_zoom(zoom, its, goal, best, cmap, norm, scale, labels)
        zoom.set_xlabel("iteration")
        zoom.xaxis.set_major_locator(MaxNLocator(integer=True))
        zoom.set_ylabel(f"s_t - goal [{zoom_unit}]")
    ax.plot(
        [], [], color=cmap(norm(best.iteration)), lw=2.6,
        label=f"best: iteration {best.iteration}, cost {best.cost:.4f} {unit}",
    )  # fmt: skip
    ax.plot([], [], "o", color="0.5", ms=4, ls="none", label="s_t = goal + error")
    failed = [it.iteration for it in its if it.rollout is None]
    if failed:
        ax.plot([], [], ls="none", label=f"failed (no path): {', '.join(map(str, failed))}")
    ax.legend(fontsize="small", loc="best")
    name = display_name(replayed.method, replayed.model, models)
    ax.set_title(f"{task.name}, instance {replayed.instance.seed}: {name}, "
                 f"{len(its) - 1} iterations", fontsize="medium")  # fmt: skip
    zoom.grid(alpha=0.3)
    zoom.set_title("around the goal", fontsize="medium")
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=zoom, label="iteration", shrink=0.8)
    bar.ax.yaxis.set_major_locator(MaxNLocator(integer=True))

    for row, (title, times, images, t_outcome) in enumerate(rendered):
        at_outcome = int(np.argmin(np.abs(times - t_outcome)))
        for col, (t, image) in enumerate(zip(times, images, strict=True)):
            frame_ax = fig.add_subplot(grid[row, 2 + col])
            frame_ax.imshow(image)
            frame_ax.set_xticks([])
            frame_ax.set_yticks([])
            marked = " (s_t)" if col == at_outcome else ""
            frame_ax.set_xlabel(f"t = {t:.2f} s{marked}", fontsize="small")
            if col == 0:
                frame_ax.set_title(title, fontsize="small", loc="left")
    return save_figure(fig, path)


def _drawn(
    its: Sequence[Iteration], goal: np.ndarray
) -> Iterator[tuple[Iteration, np.ndarray, np.ndarray]]:
    """(iteration, its states (T, k), its outcome s_t) of every iteration with a rollout."""
    for it in its:
        if it.rollout is not None:
            states = np.asarray(it.rollout.states, dtype=float).reshape(len(it.rollout.states), -1)
            yield it, states, goal + np.asarray(it.rollout.error, dtype=float).reshape(-1)


def _style(it: Iteration, best: Iteration) -> dict[str, Any]:
    wide = it is best
    return {"lw": 2.6 if wide else 1.0, "alpha": 1.0 if wide else 0.75, "zorder": 3 if wide else 2}


def _dot(it: Iteration, best: Iteration, color: Any) -> dict[str, Any]:
    wide = it is best
    return {"color": color, "ms": 7 if wide else 4, "mec": "k" if wide else color, "zorder": 4}


GOAL_STYLE = {"marker": "*", "color": GOAL_COLOR, "ms": 16, "mec": "k", "ls": "none"}


def _plane_panel(ax: Any, replayed: Replayed, goal: np.ndarray, cmap: Any, norm: Any,
                 labels: list[str]) -> None:  # fmt: skip
    """k = 2: the state paths in the plane of the two coordinates."""
    best = replayed.best
    for it, states, outcome in _drawn(replayed.iterations, goal):
        color = cmap(norm(it.iteration))
        ax.plot(states[:, 0], states[:, 1], color=color, **_style(it, best))
        ax.plot(*outcome, "o", **_dot(it, best, color))
    ax.plot(*goal, zorder=3.5, label="goal", **GOAL_STYLE)
    first = replayed.first
    if first.rollout is not None:
        ax.plot(*np.asarray(first.rollout.states[0], dtype=float)[:2], marker="s", color="0.3",
                ms=7, ls="none", zorder=5, label="start")  # fmt: skip
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)


def _line_panel(ax: Any, replayed: Replayed, goal: np.ndarray, cmap: Any, norm: Any,
                labels: list[str]) -> None:  # fmt: skip
    """k = 1: the state against time, the goal a horizontal line."""
    best = replayed.best
    for it, states, outcome in _drawn(replayed.iterations, goal):
        color = cmap(norm(it.iteration))
        times = np.asarray(it.rollout.times, dtype=float)
        ax.plot(times, states[:, 0], color=color, **_style(it, best))
        ax.plot(outcome_time(it.rollout), outcome[0], "o", **_dot(it, best, color))
    ax.axhline(goal[0], color=GOAL_COLOR, ls="--", lw=1.2, zorder=1)
    ax.plot([], [], color=GOAL_COLOR, ls="--", label=f"goal ({goal[0]:.4g})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(labels[0])
    ax.grid(alpha=0.3)


def _space_panel(ax: Any, replayed: Replayed, goal: np.ndarray, cmap: Any, norm: Any,
                 labels: list[str]) -> None:  # fmt: skip
    """k >= 3: the state paths in 3-D (the first three coordinates)."""
    best = replayed.best
    for it, states, outcome in _drawn(replayed.iterations, goal):
        color = cmap(norm(it.iteration))
        ax.plot(states[:, 0], states[:, 1], states[:, 2], color=color, **_style(it, best))
        ax.plot(*outcome[:3], "o", **_dot(it, best, color))
    ax.plot(*goal[:3], label="goal", **GOAL_STYLE)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_zlabel(labels[2])
    ax.set_box_aspect(None, zoom=0.82)  # room for the z label beside the next panel
    if goal.size > 3:
        ax.text2D(0.0, 0.0, f"the first 3 of {goal.size} coordinates", transform=ax.transAxes,
                  fontsize="small")  # fmt: skip


def _plane_zoom(zoom: Any, its: Sequence[Iteration], goal: np.ndarray, best: Iteration,
                cmap: Any, norm: Any, scale: float) -> None:  # fmt: skip
    """k = 2: the paths and outcomes around the goal, in the plane."""
    for it, states, outcome in _drawn(its, goal):
        color = cmap(norm(it.iteration))
        points, end = (states - goal) * scale, (outcome - goal) * scale
        zoom.plot(points[:, 0], points[:, 1], color=color, **_style(it, best))
        zoom.plot(*end, "o", **_dot(it, best, color))
    zoom.plot(0, 0, zorder=3.5, **GOAL_STYLE)
    radius = _zoom_radius(its) * scale
    zoom.set_xlim(-radius, radius)
    zoom.set_ylim(-radius, radius)
    zoom.set_aspect("equal")


def _offset_zoom(zoom: Any, its: Sequence[Iteration], goal: np.ndarray, best: Iteration,
                 cmap: Any, norm: Any, scale: float, labels: list[str]) -> None:  # fmt: skip
    """k != 2: each coordinate of s_t - goal against the iteration (0: on the goal)."""
    drawn = list(_drawn(its, goal))
    numbers = np.array([it.iteration for it, _, _ in drawn])
    offsets = np.array([(outcome - goal) * scale for _, _, outcome in drawn])
    markers = "osD^v<>"
    for j in range(offsets.shape[1]):
        name = labels[j].rsplit(" [", 1)[0]
        zoom.plot(numbers, offsets[:, j], color="0.6", lw=0.8, zorder=1)
        if offsets.shape[1] > 1:
            zoom.plot([], [], color="0.4", lw=0.8, marker=markers[j % len(markers)], label=name)
        for (it, _, _), value in zip(drawn, offsets[:, j], strict=True):
            zoom.plot(it.iteration, value, markers[j % len(markers)],
                      **_dot(it, best, cmap(norm(it.iteration))))  # fmt: skip
    zoom.axhline(0.0, color=GOAL_COLOR, ls="--", lw=1.2, zorder=0.5)
    radius = _zoom_radius(its) * scale
    largest = float(np.max(np.abs(offsets))) if offsets.size else radius
    zoom.set_ylim(-max(radius, min(largest, 10 * radius)) * 1.1,
                  max(radius, min(largest, 10 * radius)) * 1.1)  # fmt: skip
    if offsets.shape[1] > 1:
        zoom.legend(fontsize="small", loc="best")


def _zoom_radius(its: Sequence[Iteration]) -> float:
    """Half-width of the panel around the goal: wide enough for the three best outcomes
    (where good iterations differ, often by millimetres, the full panel shows one dot)."""
    costs = sorted(it.cost for it in its if it.cost is not None)
    return max(1.5 * costs[min(2, len(costs) - 1)], 1e-3)


def default_path(run: Run, task: str, instance: int, method: str, fmt: str = "png") -> Path:
    return run.folder / f"qualitative-{task}-{method}-{instance}.{fmt}"


def qualitative_figure(
    results: str | Path,
    *,
    task: str,
    instance: int,
    method: str = "icpi",
    model: str | None = None,
    out: str | Path | None = None,
    frames: FrameSource | None = _task_frames,
    n_frames: int = FRAMES,
    fmt: str | None = None,
) -> Path:
    """Draw the qualitative figure of one episode of a run folder; returns the file's path
    (default: ``qualitative-TASK-METHOD-INSTANCE.png`` in the run folder). `fmt` ("png",
    "pdf", "svg") sets the format (and the suffix of `out`); without it, the suffix of `out`
    does, PNG by default."""
    import icpi.tasks
    from icpi.experiments.config import task_references
    from icpi.tasks.registry import split_reference

    run = load_run(results)
    task = split_reference(task)[1]  # "MODULE:NAME" names the run's task NAME
    records, model = episode_records(run, task, instance, method, model)
    reference = task_references(run.config).get(task, task) if run.config else task
    try:
        the_task = icpi.tasks.make(reference)
    except icpi.tasks.TaskError as exc:
        raise FigureError(
            f"task {task!r} of the run cannot be built here, so its rollouts cannot be "
            f"re-executed: {exc}"
        ) from None
    replayed = replay_episode(records, the_task, method, model)
    if out is None:
        target = default_path(run, task, instance, method, check_format(fmt or "png"))
    else:
        target = figure_path(out, fmt)
    return draw(
        replayed, target, frames=frames, n_frames=n_frames, models=run_models(run.records,
        run.config)
    )  # fmt: skip
