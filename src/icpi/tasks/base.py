"""The task interface: a distribution P(tau) over hidden task parameters, and rollouts.

Paper Sec. 3: a task tau ~ P(tau) is solved by a parametric policy pi_theta; a rollout gives
the state trajectory s_1..T, the cost C_tau(s_1..T) and the error e = s_t - tau_g (Sec. 4.2)
that ICPI tokenizes. Everything that crosses into `data/`, `methods/` and `experiments/` is
one of the plain data classes below.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from icpi.errors import InputError
from icpi.errors import SimulationError as SimulationError  # re-exported: tasks raise it
from icpi.tasks.numerics import EXACT, Tolerance


class TaskError(InputError):
    """A bad input to a task (unknown name, non-finite policy, bad seed)."""


@dataclass(frozen=True)
class PolicySpace:
    """Box bounds of the policy parameters theta, with a name and a unit for each."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=float)
        high = np.asarray(self.high, dtype=float)
        if not (len(self.names) == len(self.units) == low.size == high.size):
            raise ValueError("names, units, low and high must have one entry per parameter")
        if np.any(high <= low):
            raise ValueError(f"every upper bound must exceed its lower bound: {low} vs {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def dim(self) -> int:
        return self.low.size

    @property
    def width(self) -> np.ndarray:
        """theta_max - theta_min, per parameter (the paper's Delta theta_max)."""
        return self.high - self.low

    def check(self, theta: object) -> tuple[np.ndarray, np.ndarray, bool]:
        """Validate theta: refuse wrong shapes and non-finite values, clip the rest to bounds.

        Returns (requested, clipped, was_clipped).
        """
        try:
            requested = np.asarray(theta, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise TaskError(
                f"theta must be {self.dim} numbers {self.names}, got {theta!r}"
            ) from exc
        if requested.size != self.dim:
            raise TaskError(
                f"theta must have {self.dim} values {self.names}, got {requested.size}: {theta!r}"
            )
        if not np.all(np.isfinite(requested)):
            raise TaskError(f"theta must be finite, got {requested.tolist()} for {self.names}")
        clipped = np.clip(requested, self.low, self.high)
        return requested, clipped, bool(np.any(clipped != requested))

    def describe(self) -> str:
        return ", ".join(
            f"{n} in [{lo:g}, {hi:g}] {u}"
            for n, u, lo, hi in zip(self.names, self.units, self.low, self.high, strict=True)
        )


@dataclass
class Rollout:
    """The outcome of executing one policy on one task instance.

    `theta` is what was executed (after clipping to bounds); `requested_theta` is what was asked
    for and `clipped` says whether the two differ. `states` is the tracked state s_1..T
    (T x 2, task units, e.g. metres on the table plane) sampled at `times` (seconds).
    `error` is e = s_t - tau_g with t chosen by the task (Sec. 4.2); `cost` is C_tau.
    """

    theta: np.ndarray
    requested_theta: np.ndarray
    clipped: bool
    states: np.ndarray
    times: np.ndarray
    goal: np.ndarray
    error: np.ndarray
    cost: float
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class GoalMarker:
    """How renders draw the goal tau_g in the scene (`TaskInstance.goal_marker`): a disc
    lying on a surface (a goal on the table) or a sphere in the air (a goal the rope tip
    passes), centred at `position` (world x, y, z, m) with radius `radius` (m)."""

    position: np.ndarray
    radius: float
    shape: str = "disc"  #: "disc" | "sphere"

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=float).reshape(-1)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ValueError(f"a goal marker's position is a finite 3-D point, got {position}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"a goal marker's radius must be > 0 m, got {self.radius}")
        if self.shape not in ("disc", "sphere"):
            raise ValueError(f"a goal marker is a 'disc' or a 'sphere', got {self.shape!r}")
        object.__setattr__(self, "position", position)


@dataclass
class Recording:
    """A rollout together with its full physics, for rendering (`TaskInstance.record`).

    `states` are full-physics state vectors (`mujoco.mj_getState` with mjSTATE_FULLPHYSICS,
    what `icpi.tasks.render.Renderer.render_state` takes) of the compiled `model`, sampled at
    `rate` Hz from the start of the rollout through its last state (included), at `times` (s);
    `camera` names the scene's camera to render from, and `fit_camera` says whether renders
    may re-aim it to frame the rollout tightly (`Task.fit_camera`); `goal` is how to draw the
    goal (`TaskInstance.goal_marker`, None: not drawn). `rollout` is the same (bit for bit) as
    `rollout(theta)` would return.
    """

    rollout: Rollout
    model: Any  #: mujoco.MjModel
    states: np.ndarray  #: (F, nstate)
    times: np.ndarray  #: (F,) s
    camera: str
    rate: float  #: Hz
    goal: GoalMarker | None = None
    fit_camera: bool = True


#: seeds from here on are training instances (datasets are built from them); seeds below are
#: held-out instances (benchmarks run on them). A task may draw the two from disjoint sets
#: (rope-swing-gc does: its goals are a finite set of cells)
TRAINING_SEED_START = 1_000_000
#: two task parameters are the same when they differ by at most this, relative to the larger
#: magnitude (absolute below 1): `same_task`
SAME_TASK_TOLERANCE = 1e-6


class TaskInstance(ABC):
    """One draw tau ~ P(tau): hidden parameters fixed, policy free."""

    task: Task
    seed: int
    tau: dict[str, float]
    goal: np.ndarray

    @abstractmethod
    def rollout(self, theta: object) -> Rollout:
        """Execute policy theta (clipped to bounds, refused if non-finite) and score it."""

    def task_parameters(self) -> dict[str, float]:
        """The task this instance poses, by name, in task units: its hidden parameters `tau`
        and its goal tau_g (``goal[0]``, ``goal[1]``, ...; a goal-conditioned task's `tau`
        also names it). Two instances whose task parameters agree (`same_task`) are the same
        task whatever their seeds: a benchmark refuses to hold one out while its dataset was
        built from the other. Override it when `tau` and `goal` do not hold everything that
        makes an instance what it is."""
        goal = [] if self.goal is None else np.asarray(self.goal, dtype=float).reshape(-1)
        return {
            **{name: float(value) for name, value in self.tau.items()},
            **{f"goal[{i}]": float(g) for i, g in enumerate(goal)},
        }

    def record(self, theta: object, rate: float = 30.0) -> Recording:
        """Execute theta like `rollout` and keep its physics at `rate` Hz, for rendering.

        Optional: enables ``icpi render`` and the frames of ``icpi figure qualitative``
        (without it the figure draws the state panels alone). MuJoCo tasks get it from
        `SimulatedInstance`; others refuse, naming the task.
        """
        raise TaskError(f"task {self.task.name!r} cannot record its rollouts for rendering")

    @property
    def recordable(self) -> bool:
        """Whether this instance implements `record` (rendering)."""
        return type(self).record is not TaskInstance.record

    def goal_marker(self) -> GoalMarker | None:
        """Where the goal tau_g is in the rendered scene (world m), so that renders and the
        qualitative figure draw it; None (the default): renders show no goal."""
        return None


class SimulatedInstance(TaskInstance):
    """An instance whose rollouts run in a compiled MuJoCo scene.

    A subclass implements `execute`: the rollout of theta and, with `keep_physics`, every
    full-physics state of it (rows of ``mj_getState(FULLPHYSICS)``, time first); `rollout`
    and `record` are built on it. The default constructor and `sim` fit a task whose
    ``simulation(tau)`` compiles one scene per hidden parameters (slide, rope-swing).
    """

    def __init__(self, task: Task, seed: int, tau: dict[str, float], goal: np.ndarray) -> None:
        self.task = task
        self.seed = seed
        self.tau = tau
        self.goal = np.asarray(goal, dtype=float)

    @cached_property
    def sim(self) -> Any:
        """The compiled scene of this instance (a goal-conditioned task shares one)."""
        return self.task.simulation(self.tau)

    @property
    def physics_model(self) -> Any:
        """The `mujoco.MjModel` that `record`'s states belong to."""
        return self.sim.model

    @abstractmethod
    def execute(self, theta: object, keep_physics: bool = False) -> tuple[Rollout, Any]:
        """The rollout of theta and (with `keep_physics`) its full-physics states."""

    def rollout(self, theta: object) -> Rollout:
        return self.execute(theta)[0]

    def record(self, theta: object, rate: float = 30.0) -> Recording:
        rate = check_rate(rate)
        rollout, physics = self.execute(theta, keep_physics=True)
        picks = sample_indices(physics[:, 0], rate)
        return Recording(
            rollout=rollout,
            model=self.physics_model,
            states=physics[picks],
            times=physics[picks, 0],
            camera=self.task.camera,
            rate=rate,
            goal=self.goal_marker(),
            fit_camera=self.task.fit_camera,
        )


class Task(ABC):
    """A family of task instances sharing a policy space, a cost and an error encoding.

    This is the whole interface that datasets, methods, the runner, the report and the command
    line use: nothing else is read from a task. Required (no default: a subclass that leaves one
    out cannot be instantiated): `name`, `goal_conditioned`, `space`, `theta_0`, `error_bound`
    and `sample`; a task declares the data members as class attributes (or properties, for a
    value computed per object, as `roll-gc-real`'s `error_bound`). Optional: the attributes and
    methods below with a default, each saying what it enables (DEVELOPERS.md, "Writing a
    task"; docs/your-own-task.md). `icpi.tasks.check` (``icpi tasks --check NAME``) names
    every missing or malformed piece of a task in one report; a goal-conditioned task must
    implement `instance` (goal, seed), a real one `attach`.
    """

    # ------------------------------------------------------------------------- required

    @property
    @abstractmethod
    def name(self) -> str:
        """Registry name, e.g. "slide" (records, config.json, datasets, the command line)."""

    @property
    @abstractmethod
    def goal_conditioned(self) -> bool:
        """True when tau includes the goal tau_g (the "-gc" variants): `instance(goal)` then
        builds an instance for any goal (``icpi improve --goal``, hindsight datasets)."""

    @property
    @abstractmethod
    def space(self) -> PolicySpace:
        """The policy space of theta: bounds, names and units."""

    @property
    @abstractmethod
    def theta_0(self) -> np.ndarray:
        """The policy every method starts from (paper Sec. 5.1.2: same start for fair
        comparison)."""

    @property
    @abstractmethod
    def error_bound(self) -> float:
        """Bound on |e| per axis, in `cost_unit` (the Gymnasium observation box), chosen so that
        every error the task's rollouts can produce lies inside."""

    @abstractmethod
    def sample(self, seed: int) -> TaskInstance:
        """Draw the hidden task parameters deterministically from `seed` (a non-negative int)."""

    # ----------------------------------------------------- optional, with their defaults

    #: dimension of the state s_t and of the error e
    state_dim: int = 2
    #: the physics version, starting with a word that ends in its number ("slide-2: ..."):
    #: datasets built with another version are refused, and the Gymnasium id carries the number
    version: str = "1"
    #: unit of the cost and of each error component ("m"; a camera-based task "px"): tables,
    #: plots, the live display and the datasets' metadata name it
    cost_unit: str = "m"
    #: True when the same theta on the same instance always gives the same rollout (simulation);
    #: False for a real system, whose recorded outcomes are taken as they are on resume and
    #: never executed again, and which needs an executor (`attach`)
    deterministic: bool = True
    #: how far two executions of one policy may differ on other numerics (another CPU, BLAS
    #: kernel or library version) and still be the same outcome: cost, error and states within
    #: ``outcome_tolerance.atol`` (`cost_unit`). Measured per task with
    #: ``benchmarks/numerics_spread.py`` (docs/reproducibility.md); resume, the qualitative
    #: figure and the tests against shipped data compare with it. The default, bit for bit,
    #: suits a task whose spread nobody measured: its runs then resume only on the numerics
    #: that recorded them
    outcome_tolerance: Tolerance = EXACT
    #: the scene camera that rendering uses by default (`TaskInstance.record`, ``icpi render``,
    #: the qualitative figure)
    camera: str = "overview"
    #: whether renders keep `camera`'s direction but re-aim and zoom it to frame what moves in
    #: the rollout and the goal (`icpi.tasks.render.fit_view`); False: the camera exactly as
    #: the scene defines it (a tracking camera whose pixels are the task's state)
    fit_camera: bool = True
    #: names of the state coordinates (s_t, `state_dim` of them), for the qualitative
    #: figure's axes; None: the figure says "first / second ... coordinate"
    state_labels: tuple[str, ...] | None = None
    #: how ``icpi dataset build`` builds the task's dataset by default: "brute-force" (theta*
    #: searched per training instance, `icpi.data.build`) or "hindsight" (paper Sec. 4.4,
    #: `icpi.data.hindsight`; a goal-conditioned task whose `instance(None)` has no goal)
    dataset_builder: str = "brute-force"
    #: the box goals are drawn from, (lowest corner, highest corner) in task units; enables
    #: ``--in-goal-region`` (hindsight guides kept to it). None: the task declares none
    goal_region: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    #: whether ``icpi dataset build`` keeps hindsight guides to `goal_region` by default
    hindsight_in_goal_region: bool = False
    #: registry tags that presets select by: "simulated" or "real", "goal-conditioned",
    #: "paper" (a task of the paper's Table 1, Sec. 3.1), "quickstart" (the quickstart preset)
    tags: tuple[str, ...] = ()

    @property
    def theta_min(self) -> np.ndarray:
        return self.space.low

    @property
    def theta_max(self) -> np.ndarray:
        return self.space.high

    @property
    def param_names(self) -> tuple[str, ...]:
        return self.space.names

    @property
    def param_units(self) -> tuple[str, ...]:
        return self.space.units

    def instance(self, *args: Any, seed: int = 0, **kwargs: Any) -> TaskInstance:
        """An instance with explicit hidden parameters instead of sampled ones: sweeps, and for
        a goal-conditioned task ``instance(goal, seed=...)`` (``icpi improve --goal``,
        hindsight relabelling; ``instance(None)`` is an instance without a goal, whose rollout's
        goal is its own outcome, where the task supports it). A task without it refuses,
        naming itself."""
        raise TaskError(f"task {self.name!r} builds no instance from explicit parameters")

    def describe(self, goal: np.ndarray) -> str:
        """The In-Weights task text (paper appendix, "In-Weights Reasoning") for goal `goal`.

        Everything from the scene paragraph through the paragraph explaining what each
        interaction line holds, paragraphs separated by one line break (how the appendix box
        reads, `icpi.methods.in_weights`), written from the task module's own constants so that
        no number can drift from the simulation. Enables the In-Weights baseline. A task
        without a description refuses, naming itself.
        """
        raise TaskError(
            f"task {self.name!r} has no In-Weights description (Task.describe is not implemented)"
        )

    def implements(self, member: str) -> bool:
        """Whether the task implements the optional method `member` ("instance",
        "describe", "attach") instead of inheriting the refusal declared here."""
        if member not in ("instance", "describe", "attach"):
            raise TaskError(f"{member!r} is not an optional method of the task interface")
        return getattr(type(self), member) is not getattr(Task, member)

    def attach(self, spec: str, *, timeout_s: float | None = None) -> Any:
        """Attach the executor named by `spec` ("manual" or a command line, ``--executor``) that
        runs this real system's rollouts (`deterministic` False); returns it. A simulated task
        refuses, naming itself."""
        raise TaskError(f"task {self.name!r} cannot take an executor")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


def same_task(a: dict[str, float], b: dict[str, float]) -> bool:
    """Whether two `TaskInstance.task_parameters` are the same task: the same names, and
    every value within `SAME_TASK_TOLERANCE` (relative; absolute for magnitudes below 1)."""
    if a.keys() != b.keys():
        return False
    return all(abs(a[k] - b[k]) <= SAME_TASK_TOLERANCE * max(1.0, abs(a[k]), abs(b[k])) for k in a)


def check_seed(seed: object) -> int:
    """Seeds are non-negative integers; anything else is refused by name."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise TaskError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


#: the In-Weights paragraph before the interaction lines, the same for every task (appendix)
PREVIOUS_INTERACTIONS = (
    "The robot has already interacted with the system several times. You will receive a set of "
    "descriptions of these interactions. You should consider the previous interactions and how "
    "to improve upon them when selecting the next action to attempt."
)


def interactions_paragraph(outcome: str) -> str:
    """The In-Weights paragraph saying what each interaction line holds: the action taken and
    `outcome` (what the error e is, e.g. "the final position of the puck relative to the goal
    location"), as in the paper's appendix."""
    return (
        "The previous interactions will be provided with one interaction per line. Each line will "
        f"describe the interaction as the action taken and {outcome}, separated by a semi-colon. "
        "Each item is provided as a space-separated list of values."
    )


def check_goal(goal: object, dim: int = 2) -> np.ndarray:
    """A goal as `dim` finite task-unit coordinates; anything else is refused by value."""
    try:
        point = np.asarray(goal, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise TaskError(f"goal must be {dim} finite coordinates, got {goal!r}") from exc
    if point.size != dim or not np.all(np.isfinite(point)):
        raise TaskError(f"goal must be {dim} finite coordinates, got {goal!r}")
    return point


def coordinates(point: np.ndarray) -> str:
    """A point as the In-Weights text writes it: "(0.100, 0.000)" (3 decimals, task units)."""
    return "(" + ", ".join(f"{float(v):.3f}" for v in np.asarray(point).reshape(-1)) + ")"


def check_rate(rate: object) -> float:
    """A recording rate: a finite number of frames per second > 0."""
    try:
        value = float(rate)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise TaskError(f"the recording rate must be a positive number of Hz, got {rate!r}")
    return value


def sample_indices(times: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the rows of a trajectory at `times` (s, increasing) nearest to t0, t0 + 1 /
    rate, ..., and always the last row (instead of a row less than half a frame before it):
    the frames of a recording at `rate` Hz."""
    times = np.asarray(times, dtype=float)
    wanted = times[0] + np.arange(int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1) / rate
    right = np.clip(np.searchsorted(times, wanted), 1, len(times) - 1)
    nearer_left = wanted - times[right - 1] <= times[right] - wanted
    picks = np.where(nearer_left, right - 1, right) if len(times) > 1 else np.zeros(1, int)
    picks = np.unique(picks)
    if len(picks) > 1 and times[-1] - times[picks[-1]] < 0.5 / rate:
        picks = picks[:-1]
    return np.append(picks, len(times) - 1) if picks[-1] != len(times) - 1 else picks
