"""The rope-swing tasks (paper Sec. 3.1.3-3.1.4), after Chi et al.'s IRP (RSS 2022).

A UR5e (``icpi.tasks.arms.ur5e``) holds a rod along its tool axis; a rope hangs from the rod tip
(scene ``rope_swing.xml`` beside this module; arm, rod and rope ``arms/ur5e.xml``).
theta = (speed, elbow offset, wrist-1 offset) is executed as one synchronised move-j with a
trapezoidal velocity profile from IRP's start pose, then held; the rope tip is logged for 4 s
at 100 Hz in the world Y-Z plane (the swing plane) as s_t, and the cost is the smallest distance
from the tip path to the goal tau_g (paper Eq. 3); the error is e = s_t* - tau_g at the closest
approach t* (paper Sec. 4.2).

Physics (IRP's constants where published; docs/simulation.md, "Rope swing constants"):

- timestep 1 ms, 4.0 s, tip logged every 10 steps; start pose [0, -70, 150, -170, -90, 0] deg;
  speed 1.0-3.14 rad/s, joint-2 offset -60..-180 deg, joint-3 offset +60..-120 deg,
  acceleration 10 rad/s^2.
- Rope: ``ROPE_LINKS`` = 25 capsules of width 0.02 m joined by ball joints (IRP's 25 nodes, link
  length = rope length / 25), 0.1 kg/m. MuJoCo 4 has neither ``<composite>`` nor the cable
  plugin, and a ``flexcomp`` rope stretched 24 % and drifted 40 mm out of plane
  (docs/simulation.md); a chain of ball joints is inextensible by construction. Bending
  stiffness per joint follows IRP's scaling with the linear density (0.01 N m/rad per 0.015
  kg/m); damping is 10x IRP's (0.05 N m s/rad per 0.015 kg/m), the least we found that keeps the
  swing in its plane (see ``ROPE_DAMPING``). Air: ``option density=1.2 viscosity=2e-5`` (IRP;
  inertia-box drag).
- No contacts at all (contact is disabled): IRP discarded swings that touched anything, and the
  arm, rod and rope never meet a floor or table here.
- Integrator: Euler, which integrates joint damping implicitly (the rope's and the servos'
  velocity term, see `ur5e.actuator_xml`). `implicitfast` differentiates the fluid forces at
  every step and ran 11x slower (1.1 k vs 13 k steps/s) for a tip path within 3 mm of Euler's.

The swing plane: the arm base is turned +90 deg about world z, so the shoulder, elbow and wrist-1
axes are parallel to world X and the rod, which lies along the flange axis (pointing straight
down at the start pose), moves in a plane x = const. By symmetry the rope stays in that plane,
but the chain's out-of-plane mode is unstable when the rope folds over the rod after a fast
swing: it amplified the rod tip's ~1e-4 m servo wobble (the plane is 0.133 m off the base axis,
so the swing twists the base joint) to 9-28 cm of tip drift. Two measures keep the drift in the
millimetres (tested < 1 cm): the joints that hold still are servoed stiffly (``ur5e.KP``), and
the rope is damped 10x more than IRP's value (``ROPE_DAMPING``).

Hidden parameters and goals: `rope-swing` draws rod and rope lengths uniformly from
``ROD_RANGE`` x ``ROPE_RANGE`` and has a fixed goal ``SWING_GOAL``; `rope-swing-gc` fixes IRP's
0.48 m rod and a 1 m rope and draws the goal from ``REACHABLE_GOALS`` (see
`sweep_reachable_goals` for how they were found and how to regenerate them): held-out
instances from ``HELD_OUT_GOALS``, training instances from ``TRAINING_GOALS``, the two halves
of a checkerboard over those cells (`split_goals`), so that no held-out goal is a training goal.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from icpi.tasks import sim
from icpi.tasks.arms import ur5e
from icpi.tasks.base import (
    PREVIOUS_INTERACTIONS,
    TRAINING_SEED_START,
    GoalMarker,
    PolicySpace,
    Rollout,
    SimulatedInstance,
    Task,
    TaskError,
    check_goal,
    check_seed,
    coordinates,
    interactions_paragraph,
)
from icpi.tasks.numerics import Tolerance

#: the scene (beside this module); the arm, rod and rope are arms/ur5e.xml
SCENE = "rope_swing.xml"
#: simulated time, s (IRP; the scene's timestep is IRP's 1 ms)
DURATION = 4.0
#: tip logging rate, Hz (IRP: every 10th step of 1 ms)
LOG_RATE = 100.0
#: IRP's start pose, rad (UR controller angles)
START_POSE = np.deg2rad([0.0, -70.0, 150.0, -170.0, -90.0, 0.0])
#: the two joints theta moves (0-based: elbow, wrist 1)
MOVED_JOINTS = (2, 3)
#: move-j acceleration of the leading joint, rad/s^2 (IRP)
ACCELERATION = 10.0

#: rope links (IRP's 25 nodes), rope width m (IRP)
ROPE_LINKS = 25
ROPE_WIDTH = 0.02
#: linear density of the rope, kg/m (our choice: a soft 2 cm rope; IRP varied it)
ROPE_LINEAR_DENSITY = 0.1
#: per-joint bending stiffness N m/rad, scaled with density as in IRP
ROPE_STIFFNESS = 0.01 / 0.015 * ROPE_LINEAR_DENSITY
#: per-joint damping N m s/rad: 10x IRP's per-density value. With IRP's value the chain's
#: out-of-plane mode grew the arm's servo wobble into 0.1-0.28 m of tip drift on fast swings; at
#: 3x and 5x some swings of a 4x6x6 theta grid still drifted 0.17-0.21 m. At 10x, with the stiff
#: holding joints of ``ur5e.KP``, the worst drift over 4x5x5 grids at the four corners of
#: `rope-swing`'s ranges was 1.5 mm, and 1.0 mm over the 486 swings of the gc goal sweep.
ROPE_DAMPING = 10 * 0.005 / 0.015 * ROPE_LINEAR_DENSITY
#: rod (IRP's stick): capsule radius m, mass kg
ROD_RADIUS = 0.01
ROD_MASS = 0.1
#: what the UR5e of arms/ur5e.xml holds (its header comment)
TOOL_SUMMARY = "IRP's rod with a rope of 25 ball-jointed capsules hanging from its tip"

POLICY_SPACE = PolicySpace(
    names=("speed", "elbow_offset", "wrist1_offset"),
    units=("rad/s", "rad", "rad"),
    # IRP: speed 1.0-3.14 rad/s; joint 2 offset -180..-60 deg; joint 3 offset -120..+60 deg
    low=np.array([1.0, -np.pi, -2.0 * np.pi / 3.0]),
    high=np.array([3.14, -np.pi / 3.0, np.pi / 3.0]),
)

#: `rope-swing`'s hidden parameter ranges, m: IRP's 0.48 m rod and a 1 m rope, each +-30 %
ROD_RANGE = (0.35, 0.65)
ROPE_RANGE = (0.7, 1.3)
#: radius of the goal's sphere in renders, m
GOAL_MARKER_RADIUS = 0.05

#: `rope-swing`'s fixed goal (Y, Z) in the swing plane, m: a point that a 4 x 5 x 5 theta sweep
#: of each corner of the ranges passed within 1 cm (with different theta at each corner), in the
#: widest region where that holds; brute force reaches it for every sampled instance (slow test)
SWING_GOAL = np.array([-1.5, 0.55])
#: `rope-swing-gc`'s fixed lengths, m: IRP's stick and a 1 m rope (also the nominal lengths
#: written into arms/ur5e.xml)
GC_ROD_LENGTH = 0.48
GC_ROPE_LENGTH = 1.0


@dataclass(frozen=True)
class Swing:
    """One simulated swing, logged at ``LOG_RATE``. Positions are world coordinates, m."""

    times: np.ndarray  #: (T,) s
    tip: np.ndarray  #: (T, 3) rope tip (end of the last link)
    rod_tip: np.ndarray  #: (T, 3) rod tip (the rope's anchor)
    nodes: np.ndarray  #: (T, ROPE_LINKS + 1, 3) rope joints from the anchor to the tip
    joints: np.ndarray  #: (T, 6) arm joint angles, rad
    q_ref: np.ndarray  #: (T, 6) commanded joint angles, rad
    plane_x: float  #: x of the swing plane (rod tip at rest), m
    #: every full-physics state, initial state first (only when asked for: rendering)
    physics: np.ndarray | None = None

    @property
    def states(self) -> np.ndarray:
        """Tip in the swing plane, (T, 2) = (Y, Z), m: the task state s_t."""
        return self.tip[:, 1:3]

    @property
    def out_of_plane(self) -> float:
        """Largest |x - plane_x| of the rope tip, m."""
        return float(np.max(np.abs(self.tip[:, 0] - self.plane_x)))

    @property
    def rope_length(self) -> np.ndarray:
        """Rope length along its nodes at each log time, (T,) m."""
        return np.linalg.norm(np.diff(self.nodes, axis=1), axis=2).sum(axis=1)


#: the arm's element names in the scene
_ARM = ur5e.PREFIX


def _f(x: float) -> str:
    return f"{x:.9g}"


def tool_lines(rod_length: float = GC_ROD_LENGTH, rope_length: float = GC_ROPE_LENGTH) -> list[str]:
    """MJCF lines of the rod and the rope hanging from its tip (lengths in m), placed inside
    the UR5e's flange by `python -m icpi.tasks.arms.generate`. The rod lies along the flange axis
    (IRP's stick along the tool axis), held rigidly; the rope is `ROPE_LINKS` capsules joined by
    ball joints, each joint with a site ``node<i>``, the tip a site ``rope_tip``."""
    link = rope_length / ROPE_LINKS
    mass = ROPE_LINEAR_DENSITY * link
    lines = [
        '<body name="rod" gravcomp="1">',
        f'  <geom name="rod" type="capsule" fromto="0 0 0 0 0 {_f(rod_length)}" '
        f'size="{_f(ROD_RADIUS)}" mass="{_f(ROD_MASS)}" rgba="0.16 0.65 0.16 1"/>',
        f'  <site name="rod_tip" pos="0 0 {_f(rod_length)}" size="0.006"/>',
    ]
    for i in range(ROPE_LINKS):
        pad = "  " * (i + 1)
        lines += [
            f'{pad}<body name="rope{i}" pos="0 0 {_f(rod_length if i == 0 else link)}">',
            f'{pad}  <joint name="rope{i}" type="ball" stiffness="{_f(ROPE_STIFFNESS)}" '
            f'damping="{_f(ROPE_DAMPING)}"/>',
            f'{pad}  <geom name="rope{i}" type="capsule" fromto="0 0 0 0 0 {_f(link)}" '
            f'size="{_f(ROPE_WIDTH / 2)}" mass="{_f(mass)}" rgba="0.8 0.25 0.1 1"/>',
            f'{pad}  <site name="node{i}" size="0.004"/>',
        ]
    lines.append("  " * ROPE_LINKS + f'  <site name="rope_tip" pos="0 0 {_f(link)}" size="0.006"/>')
    lines += ["  " * i + "</body>" for i in range(ROPE_LINKS, -1, -1)]
    return lines


def scene_spec(
    rod_length: float, rope_length: float, timestep: float | None = None
) -> mujoco.MjSpec:
    """The rope-swing scene (`SCENE`) with a rod and a rope of these lengths (m).

    The edits mirror `tool_lines`, rounded to 9 significant digits as version 1 wrote them into
    its MJCF (`sim.mjcf_number`); `timestep` (s) None keeps the scene's 1 ms.
    """
    spec = sim.load_scene(SCENE)
    rod = sim.mjcf_number(rod_length, 9)
    link = rope_length / ROPE_LINKS
    length = sim.mjcf_number(link, 9)
    mass = sim.mjcf_number(ROPE_LINEAR_DENSITY * link, 9)
    spec.geom(_ARM + "rod").fromto = [0.0, 0.0, 0.0, 0.0, 0.0, rod]
    spec.site(_ARM + "rod_tip").pos = [0.0, 0.0, rod]
    for i in range(ROPE_LINKS):
        spec.body(f"{_ARM}rope{i}").pos = [0.0, 0.0, rod if i == 0 else length]
        geom = spec.geom(f"{_ARM}rope{i}")
        geom.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, length]
        geom.mass = mass
    spec.site(_ARM + "rope_tip").pos = [0.0, 0.0, length]
    if timestep is not None:
        spec.option.timestep = sim.mjcf_number(timestep, 9)
    return spec


def commanded_path(theta: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_ref (rad) and qdot_ref (rad/s) at `times` (s) for theta = (speed, d_q2, d_q3)."""
    end = START_POSE.copy()
    end[MOVED_JOINTS[0]] += theta[1]
    end[MOVED_JOINTS[1]] += theta[2]
    q, qdot, _ = ur5e.movej_profile(START_POSE, end, float(theta[0]), ACCELERATION, times)
    return q, qdot


class RopeSwingSim:
    """A compiled rope-swing model for one (rod, rope) pair; `swing(theta)` simulates one swing."""

    def __init__(
        self,
        rod_length: float,
        rope_length: float,
        timestep: float | None = None,
        duration: float = DURATION,
    ) -> None:
        _check_lengths(rod_length, rope_length)
        self.rod_length = float(rod_length)
        self.rope_length = float(rope_length)
        self.model = scene_spec(rod_length, rope_length, timestep).compile()
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)
        steps_per_log = 1.0 / (LOG_RATE * self.timestep)
        if abs(steps_per_log - round(steps_per_log)) > 1e-9 or steps_per_log < 1:
            raise ValueError(
                f"timestep {self.timestep} s must divide the log period {1 / LOG_RATE} s"
            )
        self.every = int(round(steps_per_log))
        self.nstep = int(round(duration / self.timestep))
        m, d = self.model, self.data
        #: control columns of the servo references (rad) and feed-forward torques (N m)
        self.q_ref_columns = [m.actuator(f"{_ARM}{j}_pos").id for j in ur5e.JOINT_NAMES]
        self.ff_columns = [m.actuator(f"{_ARM}{j}_ff").id for j in ur5e.JOINT_NAMES]
        # IRP's start pose, servos holding it; rope joints at identity: hanging straight down
        for joint, column, q in zip(ur5e.JOINT_NAMES, self.q_ref_columns, START_POSE, strict=True):
            d.joint(_ARM + joint).qpos[0] = q
            d.ctrl[column] = q
        mujoco.mj_forward(m, d)
        self.initial_state = sim.get_state(m, d)
        #: x of the swing plane (the rod tip at rest), m
        self.plane_x = float(d.site(_ARM + "rod_tip").xpos[0])
        self._tip = sim.sensor_columns(m, "rope_tip")
        self._rod_tip = sim.sensor_columns(m, "rod_tip")
        self._nodes = [sim.sensor_columns(m, f"node{i}") for i in range(ROPE_LINKS)]
        self._joints = [sim.sensor_columns(m, j).start for j in ur5e.JOINT_NAMES]

    def controls(self, theta: np.ndarray) -> np.ndarray:
        """Open-loop controls per step (nstep+1 x nu): servo references and feed-forward."""
        times = np.arange(self.nstep + 1) * self.timestep
        q_ref, qdot_ref = commanded_path(theta, times)
        control = np.zeros((times.size, self.model.nu))
        servo = ur5e.servo_controls(q_ref, qdot_ref)
        control[:, self.q_ref_columns] = servo[:, :6]
        control[:, self.ff_columns] = servo[:, 6:]
        return control

    def swing(self, theta: np.ndarray, *, keep_physics: bool = False) -> Swing:
        """Simulate theta = (speed rad/s, elbow offset rad, wrist-1 offset rad) for the duration.

        Raises SimulationError naming the MuJoCo warning if the simulation went unstable.
        `keep_physics` keeps every full-physics state in the result (for rendering).
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (3,) or not np.all(np.isfinite(theta)):
            raise TaskError(f"theta must be 3 finite numbers, got {theta!r}")
        control = self.controls(theta)
        # sensors are evaluated before each step's integration: sample k is at t = k * dt;
        # nstep + 1 steps give samples t = 0 .. duration inclusive
        states, sensors, _ = sim.native_rollout(
            self.model,
            self.data,
            self.initial_state,
            control,
            context=f"rope swing theta={theta.tolist()}",
        )
        log = sensors[:: self.every]
        times = np.arange(control.shape[0])[:: self.every] * self.timestep
        tip = log[:, self._tip]
        nodes = np.stack([log[:, c] for c in self._nodes], axis=1)
        return Swing(
            times=times,
            tip=tip,
            rod_tip=log[:, self._rod_tip],
            nodes=np.concatenate([nodes, tip[:, None, :]], axis=1),
            joints=log[:, self._joints],
            q_ref=control[:: self.every][:, self.q_ref_columns],
            plane_x=self.plane_x,
            physics=np.vstack([self.initial_state, states]) if keep_physics else None,
        )


def _check_lengths(rod_length: float, rope_length: float) -> None:
    for name, value in (("rod_length", rod_length), ("rope_length", rope_length)):
        if not (np.isfinite(value) and value > 0):
            raise TaskError(f"{name} must be a positive length in metres, got {value!r}")


@cache
def flange_start() -> np.ndarray:
    """The arm's end (tool flange) at the start pose in the swing plane, (Y, Z) m, read from the
    compiled scene (nominal lengths; the flange does not depend on them)."""
    nominal = RopeSwingSim(GC_ROD_LENGTH, GC_ROPE_LENGTH)
    return nominal.data.body(_ARM + ur5e.FLANGE_BODY).xpos[1:].copy()


def base_position() -> np.ndarray:
    """The arm's base in the swing plane, (Y, Z) m, from the scene's mount."""
    return np.asarray(sim.load_scene(SCENE).frame("ur5e_mount").pos[1:], dtype=float)


def closest_approach(
    states: np.ndarray, times: np.ndarray, goal: np.ndarray
) -> tuple[float, float, np.ndarray]:
    """min over t of ||s_t - goal|| along the logged path (paper Eq. 3).

    The path is taken piecewise linear between the 100 Hz samples (as IRP rasterised the tip
    path into a drawn trajectory), so a fast tip (up to ~15 m/s, 15 cm between samples) cannot
    slip past the goal between two samples. Returns (distance m, t* s, s_t* (2,) m).
    """
    a, b = states[:-1], states[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    u = np.clip(np.einsum("ij,ij->i", goal - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    points = a + u[:, None] * ab
    dist = np.linalg.norm(points - goal, axis=1)
    k = int(np.argmin(dist))
    t_star = float(times[k] + u[k] * (times[k + 1] - times[k]))
    return float(dist[k]), t_star, points[k]


class RopeSwingInstance(SimulatedInstance):
    """One draw of a rope-swing task: rod and rope lengths (m), a goal in the swing plane (m),
    and (compiled on first use) the simulation that executes its rollouts."""

    sim: RopeSwingSim

    def goal_marker(self) -> GoalMarker:
        """The goal as a sphere (radius `GOAL_MARKER_RADIUS`) at (Y, Z) = tau_g in the swing
        plane x = `RopeSwingSim.plane_x`."""
        return GoalMarker(np.array([self.sim.plane_x, *self.goal]), GOAL_MARKER_RADIUS, "sphere")

    def execute(self, theta: object, keep_physics: bool = False) -> tuple[Rollout, np.ndarray]:
        requested, executed, clipped = self.task.space.check(theta)
        swing = self.sim.swing(executed, keep_physics=keep_physics)
        states = swing.states
        cost, t_star, closest = closest_approach(states, swing.times, self.goal)
        rollout = Rollout(
            theta=executed,
            requested_theta=requested,
            clipped=clipped,
            states=states,
            times=swing.times,
            goal=self.goal.copy(),
            error=closest - self.goal,
            cost=cost,
            info={
                "t_star": t_star,
                "out_of_plane_m": swing.out_of_plane,
                "rope_length_change": float(
                    np.max(np.abs(swing.rope_length - self.sim.rope_length)) / self.sim.rope_length
                ),
            },
        )
        return rollout, swing.physics

    def __repr__(self) -> str:
        return f"RopeSwingInstance(task={self.task.name!r}, seed={self.seed}, tau={self.tau})"


#: In-Weights scene paragraph of both rope tasks
DESCRIBE_SCENE = (
    "A robot arm stands next to an open space. A rigid rod is attached to the end of the arm, "
    "along the axis of its last link, and a rope hangs freely from the tip of the rod. The task "
    "is to use the robot arm to swing the rope so that the tip of the rope passes through a goal "
    "position. The arm moves in a vertical plane and the rope swings in that plane; nothing else "
    "is in the way. The robot has a single action to complete the task - it cannot take multiple "
    "actions."
)


#: the physics both rope tasks share, as their versions name it
_PHYSICS = (
    f"mujoco {mujoco.__version__}, {ROPE_LINKS} ball-jointed capsules, Euler 1 ms, {DURATION:g} s"
)
VERSION = f"rope-2 {_PHYSICS}"
#: `rope-swing-gc`'s version: the same physics as `VERSION`, its own goal set since rope-3,
#: held-out and training goals disjoint since rope-4
GC_VERSION = (
    f"rope-4 {_PHYSICS}, goals hit by 3-20 % of a 7x11x11 sweep, "
    "held-out and training goals on the two colours of a checkerboard"
)


class _RopeSwingBase(Task):
    space = POLICY_SPACE
    # the centre of IRP's action box ([0.5, 0.5, 0.5] in its normalised actions)
    theta_0 = 0.5 * (POLICY_SPACE.low + POLICY_SPACE.high)
    state_dim = 2
    state_labels = ("swing plane Y", "height Z")
    #: bound on |e| per axis, m (for Gymnasium observation boxes): the tip stays within the arm's
    #: reach (~1.2 m) plus the longest rod and rope (~2 m) of the base, the goals within 2.1 m
    error_bound = 6.0
    version = VERSION
    #: m: other BLAS kernels and CPUs left outcomes identical; a 1e-12 relative change of the
    #: start state (or of theta) moved the tip path by up to 7.4e-11 m after the 4 s swing (the
    #: rope amplifies it ~50x, it does not blow it up); 10 times that, rounded up
    #: (docs/reproducibility.md)
    outcome_tolerance = Tolerance(1e-9)

    @abstractmethod
    def simulation(self, tau: dict[str, float]) -> RopeSwingSim:
        """The compiled scene for hidden parameters `tau` (validated by `instance`)."""

    def describe(self, goal: np.ndarray) -> str:
        """In-Weights text for goal `goal` ((Y, Z) m in the swing plane), as specific as the
        paper's `slide` text; the hidden rod and rope lengths are not told."""
        lo, hi = self.space.low, self.space.high
        elbow, wrist = (START_POSE[j] for j in MOVED_JOINTS)
        goal = check_goal(goal)
        return "\n".join(
            [
                DESCRIBE_SCENE,
                "Positions are given in meters in the plane of the swing as (horizontal, "
                "vertical), with the vertical axis pointing up. The base of the robot is at "
                f"{coordinates(base_position())} and the arm reaches out towards negative "
                "horizontal values. The arm starts with its end at "
                f"{coordinates(flange_start())}, the rod pointing straight down from it and the "
                "rope hanging straight down from the tip of the rod. The goal is for the tip of "
                f"the rope to pass through {coordinates(goal)}.",
                "The action space of the robot is a single motion of the elbow and wrist joints "
                "of the arm, which rotate in the plane of the swing, start and stop together and "
                "then hold still; the other joints do not move. The first term is the speed of "
                "the motion: the joint that rotates further accelerates at "
                f"{ACCELERATION:.3f} radians per second squared up to this angular speed and "
                "decelerates to stop at its end angle, and the other joint is slowed to finish "
                "at the same time. The second term is the rotation of the elbow joint from its "
                f"starting angle of {elbow:.3f} radians; the more negative, the higher the arm is "
                "raised, up to above the base of the robot. The third term is the rotation of the "
                f"wrist joint from its starting angle of {wrist:.3f} radians; negative values turn "
                "the rod upwards relative to the arm, positive values downwards. The rope is "
                f"observed for {DURATION:.3f} seconds from the start of the motion.",
                f"The actions are bounded. The speed must lie between {lo[0]:.3f} and "
                f"{hi[0]:.3f} radians per second. The elbow rotation must be between "
                f"{lo[1]:.3f} and {hi[1]:.3f} radians. The wrist rotation must be between "
                f"{lo[2]:.3f} and {hi[2]:.3f} radians. The provided actions will be clipped into "
                "this range. The action is executed on the system as one synchronized motion of "
                "the two joints with a trapezoidal velocity profile.",
                PREVIOUS_INTERACTIONS,
                interactions_paragraph(
                    "the position of the rope tip relative to the goal location at the moment of "
                    "the swing when the tip passed closest to the goal"
                ),
            ]
        )


class RopeSwingTask(_RopeSwingBase):
    """`rope-swing` (paper Sec. 3.1.3): swing a rope of unknown rod and rope length through a
    fixed goal.

    ## Description
    A UR5e holds a rod with a rope hanging from its tip (scene ``rope_swing.xml``, after Chi et
    al.'s IRP; physics in this module's docstring) and swings it in the world Y-Z plane.

    ## Policy space
    theta = (speed rad/s, elbow offset rad, wrist-1 offset rad) in [1.0, 3.14] x [-pi, -pi/3] x
    [-2 pi/3, pi/3] (`POLICY_SPACE`, IRP's action box): one synchronised move-j of the elbow
    and wrist 1 from IRP's start pose by the two offsets, the leading joint at `speed` with a
    10 rad/s^2 trapezoid, then held. Outside the box: clipped and recorded; non-finite:
    refused (TaskError).

    ## State, error and cost
    s_t = the rope tip (Y, Z) in m, logged at 100 Hz for 4 s; cost = the smallest distance of
    the (piecewise linear) tip path from tau_g (Eq. 3), error e = s_t* - tau_g at that closest
    approach (Sec. 4.2); `error_bound` = 6 m per axis.

    ## Start
    IRP's start pose [0, -70, 150, -170, -90, 0] deg, rope hanging straight down, at rest;
    tau_g = `SWING_GOAL` = (-1.5, 0.55). theta_0 = the middle of the box.

    ## Hidden parameters
    tau = {"rod_length", "rope_length"} (m), uniform in `ROD_RANGE` x `ROPE_RANGE` from
    `sample(seed)`; `instance(rod_length, rope_length)` builds any other (validated there:
    positive, finite).

    ## End of a rollout
    After 4 s (IRP); SimulationError on any MuJoCo warning or a non-finite state.

    ## Version history
    - rope-1: MuJoCo 4.0.1, UR5e from DH parameters, 25 ball-jointed capsules, Euler 1 ms, 4 s.
    - rope-2: the same physics, bit for bit; its dataset rebuilt with theta* searched 5 % inside
      the bounds first (`icpi.data.search`), so no theta* sits on a bound.
    """

    name = "rope-swing"
    goal_conditioned = False
    tags = ("simulated", "paper")

    def sample(self, seed: int) -> RopeSwingInstance:
        seed = check_seed(seed)
        rng = np.random.default_rng([seed, 3])
        rod = float(rng.uniform(*ROD_RANGE))
        rope = float(rng.uniform(*ROPE_RANGE))
        return self.instance(rod, rope, seed=seed)

    def instance(
        self, rod_length: float, rope_length: float, *, seed: int = 0
    ) -> RopeSwingInstance:
        """An instance with explicit hidden lengths (m), for sweeps."""
        _check_lengths(rod_length, rope_length)
        tau = {"rod_length": float(rod_length), "rope_length": float(rope_length)}
        return RopeSwingInstance(self, seed, tau, SWING_GOAL.copy())

    def simulation(self, tau: dict[str, float]) -> RopeSwingSim:
        return RopeSwingSim(tau["rod_length"], tau["rope_length"])


class RopeSwingGoalTask(_RopeSwingBase):
    """`rope-swing-gc` (paper Sec. 3.1.4): swing a known rope through a goal that varies.

    ## Description
    The scene of `rope-swing` with IRP's 0.48 m rod and a 1 m rope (`GC_ROD_LENGTH`,
    `GC_ROPE_LENGTH`); the goal varies.

    ## Policy space, state, error and cost, start, end of a rollout
    As `rope-swing`.

    ## Goals
    tau = {"rod_length", "rope_length", "goal_y", "goal_z"}: the goal (Y, Z) m is drawn
    uniformly by `sample(seed)` from the cells of `REACHABLE_GOALS` (goals a theta sweep
    passes, as IRP chose them; see `sweep_reachable_goals`), split into two disjoint halves
    like the colours of a checkerboard (`split_goals`): a held-out seed (below
    `TRAINING_SEED_START`) draws from `HELD_OUT_GOALS` (59 cells), a training seed from
    `TRAINING_GOALS` (62 cells). Every held-out cell has training cells beside it (0.1 m
    away) and both halves cover the whole region, so held-out goals are new tasks of the same
    difficulty (docs/simulation.md). `instance(goal)` builds any other goal.

    ## Version history
    - rope-1, rope-2: as `rope-swing`'s; goals: every 10 cm cell that 3 of 486 sweep swings
      passed (497 goals over 3.4 x 3.5 m).
    - rope-3: the same physics, bit for bit; goals only where the sweep hits reliably (121 cells
      that 3-20 % of 847 swings pass, `reachable_goals`), as IRP chose its goals; dataset
      rebuilt. With the wide rope-2 set, 30 training goals could not cover the held-out ones
      (docs/paper-comparison.md).
    - rope-4: the same physics and cells; held-out and training seeds draw from the two halves
      of the cells (`split_goals`), so that a held-out instance is never a training instance
      (at rope-3, 19 of held-out seeds 0-99 drew a training goal); dataset rebuilt.
    """

    name = "rope-swing-gc"
    goal_conditioned = True
    tags = ("simulated", "goal-conditioned", "paper")
    version = GC_VERSION

    def __init__(self) -> None:
        # the lengths are fixed: every instance shares one compiled scene
        self._sim: RopeSwingSim | None = None

    def sample(self, seed: int) -> RopeSwingInstance:
        """The instance of `seed`: a goal drawn from `HELD_OUT_GOALS` for a held-out seed,
        from `TRAINING_GOALS` for a training seed (>= `TRAINING_SEED_START`)."""
        seed = check_seed(seed)
        goals = TRAINING_GOALS if seed >= TRAINING_SEED_START else HELD_OUT_GOALS
        rng = np.random.default_rng([seed, 4])
        goal = np.array(goals[int(rng.integers(len(goals)))], dtype=float)
        return self.instance(goal, seed=seed)

    def instance(self, goal: np.ndarray, *, seed: int = 0) -> RopeSwingInstance:
        """An instance with an explicit goal (Y, Z) m in the swing plane."""
        goal = check_goal(goal)
        tau = {
            "rod_length": GC_ROD_LENGTH,
            "rope_length": GC_ROPE_LENGTH,
            "goal_y": float(goal[0]),
            "goal_z": float(goal[1]),
        }
        return RopeSwingInstance(self, seed, tau, goal)

    def simulation(self, tau: dict[str, float]) -> RopeSwingSim:
        if self._sim is None:
            self._sim = RopeSwingSim(GC_ROD_LENGTH, GC_ROPE_LENGTH)
        return self._sim


#: the tasks of this module, registered by `icpi.tasks.registry` (names and tags: class attributes)
TASKS = (RopeSwingTask, RopeSwingGoalTask)


def sweep_thetas(n_speed: int, n_offset: int) -> np.ndarray:
    """A full grid over the policy box: n_speed speeds x n_offset x n_offset joint offsets."""
    lo, hi = POLICY_SPACE.low, POLICY_SPACE.high
    axes = [np.linspace(lo[0], hi[0], n_speed)] + [
        np.linspace(lo[i], hi[i], n_offset) for i in (1, 2)
    ]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def reachable_goals(
    paths: list[np.ndarray],
    cell: float = 0.1,
    tol: float = 0.01,
    min_fraction: float = 0.03,
    max_fraction: float = 0.2,
) -> np.ndarray:
    """Goal candidates the swept tip paths actually pass (IRP chose its goals the same way).

    `paths` are tip paths (T x 2, m) from a sweep over theta. A goal is the centre of a square
    grid cell of side `cell` (m, on a grid aligned with multiples of `cell`) that at least a
    fraction `min_fraction` of the swings pass within `tol` (m) of, the paths taken piecewise
    linear between samples as in `closest_approach`: "reliably hit" in IRP's sense, so that a
    goal is reached from a broad set of theta rather than by a few swings at the edge of the box.
    Goals that more than `max_fraction` of the swings pass are dropped as trivial (e.g. the
    rope's rest position, which every swing passes at t = 0). Returns the goals (n x 2, m),
    sorted by Y then Z.
    """
    from scipy.spatial import cKDTree

    every = np.concatenate(paths)
    lo = np.floor(every.min(axis=0) / cell) * cell + cell / 2
    hi = np.ceil(every.max(axis=0) / cell) * cell
    gy, gz = np.meshgrid(np.arange(lo[0], hi[0], cell), np.arange(lo[1], hi[1], cell))
    centres = np.column_stack([gy.ravel(), gz.ravel()])
    tree = cKDTree(centres)
    hits = np.zeros(len(centres), dtype=int)
    for path in paths:
        # densify each segment to <= tol / 4 so a ball query of radius tol sees the polyline
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        n = np.maximum(1, np.ceil(seg / (tol / 4)).astype(int))
        dense = np.concatenate(
            [
                path[i]
                + np.linspace(0.0, 1.0, n[i], endpoint=False)[:, None] * (path[i + 1] - path[i])
                for i in range(len(seg))
            ]
            + [path[-1:]]
        )
        near = np.unique(
            np.concatenate([np.asarray(h, dtype=int) for h in tree.query_ball_point(dense, tol)])
        )
        hits[near] += 1
    keep = (hits >= min_fraction * len(paths)) & (hits <= max_fraction * len(paths))
    goals = np.round(centres[keep], 6)
    return goals[np.lexsort((goals[:, 1], goals[:, 0]))]


def sweep_reachable_goals(
    rod_length: float = GC_ROD_LENGTH,
    rope_length: float = GC_ROPE_LENGTH,
    n_speed: int = 7,
    n_offset: int = 11,
    **kwargs: float,
) -> np.ndarray:
    """Regenerate `REACHABLE_GOALS`: sweep theta on a grid, keep the goals the tip passes.

    ``python -c "from icpi.tasks.rope_swing import sweep_reachable_goals as s; print(s())"``
    (847 swings, about 4 minutes on one core). `kwargs` go to `reachable_goals`.
    """
    sim = RopeSwingSim(rod_length, rope_length)
    paths = [sim.swing(theta).states for theta in sweep_thetas(n_speed, n_offset)]
    return reachable_goals(paths, **kwargs)


#: goals (Y, Z) m of `rope-swing-gc`: ``sweep_reachable_goals()`` with its defaults (rod 0.48 m,
#: rope 1.0 m, a 7 x 11 x 11 theta grid = 847 swings; the 10 cm cells that 3-20 % of the swings
#: pass within 1 cm of), computed once offline (121 goals, Y -1.85..-0.05 m, Z -1.25..1.65 m:
#: the outward arc of the swing and the bottom of its loop); regenerate with the command in its
#: docstring after any change to the physics, and bump `version`. rope-1/rope-2 kept every cell
#: that 3 of 486 swings passed (497 goals over 3.4 x 3.5 m), most of which only a few swings at
#: the edge of the box reach (docs/paper-comparison.md, rope-swing-gc).
# fmt: off
REACHABLE_GOALS: tuple[tuple[float, float], ...] = (
    (-1.85, 0.25), (-1.85, 0.35), (-1.85, 0.45), (-1.85, 0.55), (-1.85, 0.65), (-1.85, 0.75),
    (-1.85, 0.85), (-1.85, 0.95), (-1.75, -0.15), (-1.75, -0.05), (-1.75, 0.05), (-1.75, 0.15),
    (-1.75, 0.25), (-1.75, 0.35), (-1.75, 0.45), (-1.75, 0.55), (-1.75, 0.65), (-1.75, 0.95),
    (-1.75, 1.05), (-1.75, 1.15), (-1.75, 1.25), (-1.65, -0.35), (-1.65, -0.25), (-1.65, -0.15),
    (-1.65, -0.05), (-1.65, 0.05), (-1.65, 0.15), (-1.65, 1.35), (-1.65, 1.45), (-1.55, -0.55),
    (-1.55, -0.45), (-1.55, -0.35), (-1.55, -0.25), (-1.55, -0.15), (-1.55, -0.05), (-1.55, 1.55),
    (-1.55, 1.65), (-1.45, -0.65), (-1.45, -0.55), (-1.45, -0.45), (-1.45, -0.35), (-1.45, -0.25),
    (-1.45, -0.15), (-1.35, -0.75), (-1.35, -0.65), (-1.35, -0.55), (-1.35, -0.45),
    (-1.35, -0.35), (-1.35, -0.25), (-1.25, -0.85), (-1.25, -0.75), (-1.25, -0.65),
    (-1.25, -0.55), (-1.25, -0.45), (-1.25, -0.35), (-1.15, -0.95), (-1.15, -0.85),
    (-1.15, -0.75), (-1.15, -0.65), (-1.15, -0.55), (-1.15, -0.45), (-1.05, -1.05),
    (-1.05, -0.95), (-1.05, -0.85), (-1.05, -0.75), (-1.05, -0.65), (-1.05, -0.55),
    (-1.05, -0.45), (-1.05, 0.35), (-0.95, -0.95), (-0.95, -0.85), (-0.95, -0.75), (-0.95, -0.55),
    (-0.95, 0.45), (-0.85, -1.05), (-0.85, -0.95), (-0.85, -0.85), (-0.85, -0.75), (-0.85, -0.65),
    (-0.85, -0.55), (-0.85, 0.35), (-0.75, -1.15), (-0.75, -1.05), (-0.75, -0.95), (-0.75, -0.85),
    (-0.75, -0.75), (-0.75, -0.65), (-0.75, 0.35), (-0.65, -1.15), (-0.65, -1.05), (-0.65, -0.95),
    (-0.65, -0.85), (-0.65, -0.75), (-0.55, -1.15), (-0.55, -1.05), (-0.55, -0.95),
    (-0.55, -0.85), (-0.55, 0.35), (-0.55, 0.45), (-0.55, 0.55), (-0.55, 0.65), (-0.45, -1.15),
    (-0.45, -1.05), (-0.45, -0.95), (-0.45, 0.35), (-0.45, 0.45), (-0.45, 0.55), (-0.45, 0.65),
    (-0.35, -1.25), (-0.35, -1.15), (-0.35, -1.05), (-0.35, 0.35), (-0.35, 0.45), (-0.35, 0.55),
    (-0.35, 0.65), (-0.25, 0.55), (-0.25, 0.65), (-0.15, 0.45), (-0.15, 0.55), (-0.15, 0.65),
    (-0.05, 0.65),
)
# fmt: on


def split_goals(
    goals: np.ndarray, cell: float = 0.1
) -> tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]]:
    """Split goal cells (centres on the grid of `reachable_goals`, side `cell` m) into
    (training, held-out) like the colours of a checkerboard: a cell whose grid indices
    (i, j) have an even sum trains, an odd one is held out. Every held-out cell has training
    cells beside it (one cell away) and both halves reach over the whole region, so a held-out
    goal is a new task, near the training goals and no harder to reach."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 2)
    index = np.round(goals / cell - 0.5).astype(int)
    even = index.sum(axis=1) % 2 == 0
    as_tuples = [tuple(float(v) for v in g) for g in goals]
    return (
        tuple(g for g, e in zip(as_tuples, even, strict=True) if e),
        tuple(g for g, e in zip(as_tuples, even, strict=True) if not e),
    )


#: `rope-swing-gc`'s goal cells of training instances (62) and of held-out instances (59):
#: `split_goals(REACHABLE_GOALS)`, disjoint (since rope-4)
TRAINING_GOALS, HELD_OUT_GOALS = split_goals(np.array(REACHABLE_GOALS))
