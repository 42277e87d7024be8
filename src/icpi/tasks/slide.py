"""The `slide` and `slide-gc` tasks (paper Sec. 3.1.1-3.1.2): a Panda strikes a puck to a goal.

Scene (MuJoCo 4.0.1, ``slide.xml`` beside this module, the arm ``arms/panda.xml``). A Franka
Panda (`icpi.tasks.arms.panda`) stands on a table, base at the world origin; a cylindrical tool
(radius 0.015 m, 0.35 m long) points down at the table, its tip 4 mm above it. All positions
below are *table-plane coordinates* (metres): the world x-y plane shifted by the puck body's
frame, (0.30, 0) m, so x points away from the robot. A puck (a cylinder
0.02 m tall, density 1400 kg/m^3) lies on the table; it moves in the plane only (slide x, y, z +
hinge z: a free-joint cylinder hops between rims, docs/simulation.md). Only tool-puck and
puck-table collide (explicit contact pairs); the tool-puck contact is overdamped (solref 0.005
4, an inelastic push; the default 0.02 1 re-contacts and makes jumps; with 0.005 2 the puck
left a fast push 3 % faster than the tool and, on slide-2's slippery table, was caught again
near the stop, which made the outcome 4 % timestep-sensitive) and uses a sphere of the
tool's radius at the puck's mid-plane (`panda.Tool`). implicitfast, 1 ms, elliptic cones.

Policy theta = (angle rad, distance m, duration s) (Sec. 3.1.1): the tool's contact centre
follows the paper's linear interpolation p(t) = p0 + (t / theta_t) theta_d (cos theta_a, sin
theta_a) for t in [0, theta_t], then holds; its two velocity steps are softened by a
`trajectory.CORNER_BLEND` = 60 ms moving average (`trajectory.path_timing`: same speed, same
distance, bounded acceleration; without it the tool whipped into the puck at the stop and the
outcome moved 14 % when the timestep was doubled). The arm realises the path through IK
(`panda.ArmKinematics`) at `trajectory.IK_KNOTS` points of the path parameter s in [0, 1], a
cubic spline q(s), and per-joint position + velocity servos fed q(t) and qdot(t) = q'(s) ds/dt;
the splined path's Cartesian error from the line is checked (< 1 mm) on every rollout. Bounds:
angle in [-0.464, 0.464] rad
(+-26.6 deg), distance in [0.112, 0.35] m, duration in [0.5, 5.0] s, so the tool speed is
0.022-0.7 m/s. The tool-puck contact is frictionless (condim 1): tool friction pushed the puck
vertically and made it hop on the table.

The rollout runs natively (`mujoco.rollout`) until the puck is at rest, i.e. after the push (t
>= theta_t + CORNER_BLEND) its planar speed is below `REST_SPEED` = 1 mm/s (it then slides < 3
um more), or fails with SimulationError after `REST_CAP` = 12 s past the push. The state s_t is
the puck centre in table-plane coordinates, sampled at 100 Hz; cost = ||s_T - tau_g|| (Eq. 2)
and error e = s_T - tau_g (Sec. 4.2).

`slide` (SlideTask): tool starts at (0, 0), puck at (0.1, 0), goal tau_g = (0.8, 0) m. Hidden
tau = (puck radius, puck-table friction coefficient), uniform:

- radius in [0.025, 0.045] m: sets the tool-puck gap (0.04-0.06 m) before contact, so where the
  push starts, and the puck mass. Its effect is small (measured: 2 % in the duration theta*).
- friction mu in [0.007, 0.02] (`SLIDE_FRICTION`; a waxed, shuffleboard-like table).

`slide-gc` (SlideGoalTask): radius 0.035 m and mu 0.012 fixed; tau_g uniform in the rectangle
x in [0.45, 0.85] m, y in [-0.15, 0.15] m. theta_a is the approach angle to the puck: the tool
starts 0.1 m behind the puck centre along theta_a (the same centre distance as in `slide`) and
moves through it, so contact is always made and the puck leaves along theta_a. The rectangle is
0.35-0.77 m from the puck at bearings within +-0.405 rad.

Calibration (version slide-2). In slide-1, with mu in [0.02, 0.05] and gc mu 0.035, 11 of 30
`slide` and 17 of 30 `slide-gc` solutions theta* sat on a bound (the fastest push). The push
is inelastic: the tool carries the puck for theta_d - gap at v = theta_d / theta_t, and the puck
then slides v^2 / (2 mu g), so reaching the goal 0.7 m away needs v = sqrt(2 mu g (0.7 -
theta_d + gap)). The paper's appendix examples imply theta* of about 0.22-0.28 m in 0.54-0.77 s,
v = 0.3-0.5 m/s: with this push, mu = v^2 / (2 g (0.7 - theta_d + gap)) = 0.007-0.025.
slide-1's mu = 0.05 needed v = 0.7 m/s, the bound. So the calibration lowers the friction and
keeps everything the paper fixes (policy bounds, start positions, the `slide` goal):

- mu_max = 0.02: the required speed is then at most 0.45 m/s (measured: the solution family at
  mu 0.02 runs from theta_d 0.25 m in 0.55 s to 0.338 m in 0.83 s), so solutions lie at least 5 %
  of every range inside the bounds; at mu 0.025 only the corner (0.338 m, 0.73 s) was left.
- mu_min = 0.007: slower pushes (0.26-0.30 m/s, theta_t* 0.67-1.33 s), so theta* varies ~2x in
  duration across instances; lower would make the fastest push slide for more than `REST_CAP`
  (0.7 / (mu g) s) and the outcome ever more sensitive to the speed.
- `slide-gc`: mu 0.012 (the middle of that range, geometrically): every goal of the rectangle
  has solutions inside (measured: theta_d 0.2-0.338 m at theta_t 0.52-2.7 s, nearest and
  farthest goals), where mu 0.035 needed the fastest push for the far goals.
- The strike itself was left inelastic: the paper strikes the puck, but a bouncy MuJoCo
  contact made the outcome a periodic +-7 % sawtooth in the puck radius (contact phase vs
  timestep; docs/simulation.md), and with a restitution the launch speed, (1 + e) v, depends
  on the soft contact's parameters and the timestep. A lower friction gives the paper's
  launch speeds with the smooth, timestep-independent push.

`tests/tasks/test_slide_solvable.py` verifies by brute force that every sampled instance is
solvable to 1 cm with theta* inside the bounds and varying across instances.

theta_0 (both tasks) = the middle of the bounds, (0 rad, 0.231 m, 2.75 s): a straight, slow
push that leaves the puck well short of every goal.

Speed (CPU time, one core; `benchmarks/rollout_speed.py`): a rollout costs about 1.1x the raw
`mj_step` time of its own steps; ~1.5 ms of it is the IK of the 41 knots (one damped
Gauss-Newton step each, warm-started from the previous two knots' solutions extrapolated along
the line), ~1 ms the spline and its path check. The steps run in chunks that end at the
predicted rest (Coulomb deceleration mu g), and plans are cached by (tool start, angle,
distance), which searches and methods repeat with other durations.

Joint tracking error <= 5.4 mrad and tool deviation from the line <= 0.64 mm during the push
at the fastest theta (0.7 m/s), <= 2.3 mm while braking after it. Known limit: the model does
not enforce the Panda's joint *speed* limits; above ~0.48 m/s the joint speed references exceed
them (by 1.47x at 0.7 m/s, reported as `info["max_joint_speed_ratio"]`).
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from icpi.tasks import sim
from icpi.tasks.arms import panda
from icpi.tasks.base import (
    PREVIOUS_INTERACTIONS,
    GoalMarker,
    Rollout,
    SimulatedInstance,
    SimulationError,
    Task,
    TaskError,
    check_goal,
    check_seed,
    coordinates,
    interactions_paragraph,
)
from icpi.tasks.numerics import Tolerance
from icpi.tasks.trajectory import (
    IK_KNOTS,
    POLICY_SPACE,
    THETA_0,
    joint_reference,
    tracking_error,
)

#: the scene (beside this module): the puck's body frame is the table-plane origin
SCENE = "slide.xml"
#: tool start of `slide`, table-plane m
TOOL_START = np.array([0.0, 0.0])
#: puck start (both tasks), table-plane m
PUCK_START = np.array([0.1, 0.0])
#: goal of `slide`, table-plane m
SLIDE_GOAL = np.array([0.8, 0.0])
#: tool-puck centre distance at the start of `slide-gc`, m (the same as in `slide`)
GC_APPROACH = 0.1

#: the Panda's tool (written into arms/panda.xml by `python -m icpi.tasks.arms.generate`); its
#: contact centre is aimed at the puck's mid-plane, so its tip stays 4 mm above the table
TOOL = panda.Tool(radius=0.015, length=0.35, mass=0.6, contact_offset=0.006)

#: radius of the goal's disc in renders, m (a small puck's)
GOAL_MARKER_RADIUS = 0.03

SLIDE_RADIUS = (0.025, 0.045)  #: m, uniform
#: uniform; why these values: the module docstring, "Calibration"
SLIDE_FRICTION = (0.007, 0.02)
GC_RADIUS = 0.035  #: m
GC_FRICTION = 0.012
GC_GOAL_LOW = np.array([0.45, -0.15])  #: table-plane m
GC_GOAL_HIGH = np.array([0.85, 0.15])  #: table-plane m

#: the puck is at rest once its planar speed is below this after the push, m/s
REST_SPEED = 1e-3
#: a rollout fails if the puck is not at rest this long after the push, s
REST_CAP = 12.0
#: states are recorded at this rate, Hz
SAMPLE_RATE = 100.0
#: simulated margin after the push before checking for rest in chunks, s
_CHUNK = 1.0

VERSION = (
    "slide-2: mujoco 4.0.1, panda DH arm + spline IK servos, dt 1 ms, planar puck, "
    "tool-puck solref 0.005 4, friction 0.007-0.02 (gc 0.012)"
)


@dataclass(frozen=True)
class SimOptions:
    """Numerical settings of the simulation; None keeps the scene file's value. Tests vary them."""

    timestep: float | None = None  #: s (the scene: 1 ms)
    integrator: str | None = None  #: MJCF name (the scene: implicitfast)
    #: multiplies the servo gains (test hook to force an unstable simulation)
    gain_scale: float = 1.0


def scene_spec(radius: float, friction: float, options: SimOptions = SimOptions()) -> mujoco.MjSpec:
    """The slide scene (`SCENE`) for a puck of `radius` (m) on a table of friction `friction`."""
    spec = sim.load_scene(SCENE)
    spec.geom("puck").size[0] = radius
    mu = friction
    pair = spec.pair("puck_table")
    pair.friction[0] = pair.friction[1] = mu  # sliding, both tangent directions
    if options.timestep is not None:
        spec.option.timestep = options.timestep
    if options.integrator is not None:
        sim.set_integrator(spec, options.integrator)
    if options.gain_scale != 1.0:
        panda.scale_gains(spec, options.gain_scale)
    return spec


@dataclass
class PushResult:
    """Raw outcome of one simulated push (table-plane metres, seconds)."""

    states: np.ndarray  #: puck centre, T x 2
    times: np.ndarray  #: T
    sim_steps: int
    tracking_error: float  #: max |q - q_ref| during the push, rad
    #: max distance of the executed tool contact centre from the line until t = theta_t, m
    tool_line_error: float
    #: the same during the final deceleration (theta_t, theta_t + CORNER_BLEND], m
    tool_stop_error: float
    path_error: float  #: max distance of the planned (splined) tool tip from the line, m
    max_speed_ratio: float  #: max |qdot_ref| / vendor velocity limit
    contact: bool  #: whether the puck moved at all (> 1 mm)
    #: every full-physics state, initial state first (only when asked for: rendering)
    physics: np.ndarray | None = None


class SlideSim:
    """One compiled slide scene (fixed radius and friction) that executes linear tool pushes."""

    def __init__(self, radius: float, friction: float, options: SimOptions = SimOptions()) -> None:
        self.radius = float(radius)
        self.friction = float(friction)
        self.options = options
        self.model = scene_spec(radius, friction, options).compile()
        self.data = mujoco.MjData(self.model)
        self.kin = panda.ArmKinematics(self.model)
        self.index = sim.StateIndex(self.model)
        self.dt = self.model.opt.timestep
        #: world (x, y) of the table-plane origin (the puck's body frame), m
        self.origin = self.model.body("puck").pos[:2].copy()
        #: the puck's half height, m: it starts resting on the table (and settles ~30 um into
        #: the soft contact), and the tool's contact centre moves at this height (mid-plane)
        self.half_height = float(self.model.geom("puck").size[1])
        self._tool = sim.sensor_columns(self.model, "tool")
        #: |gravity|, m/s^2 (only to predict when the puck stops)
        self.gravity = float(np.linalg.norm(self.model.opt.gravity))

    def _world(self, p: np.ndarray) -> np.ndarray:
        """World position (m) of the tool's contact centre over table-plane point p."""
        return np.array([self.origin[0] + p[0], self.origin[1] + p[1], self.half_height])

    #: plans by (table origin, tool height, p0, angle, distance): the IK depends on nothing else
    #: (every scene compiles the same arm, arms/panda.xml), and searches and methods repeat
    #: (angle, distance) with other durations; least recently used plans are dropped
    _plans: OrderedDict[tuple[float, ...], tuple[CubicSpline, float]] = OrderedDict()
    #: IK solutions of the first knot from `panda.Q_READY`, by target (world m)
    _starts: dict[tuple[float, ...], np.ndarray] = {}
    PLAN_CACHE_SIZE = 2048

    def plan(self, p0: np.ndarray, angle: float, distance: float) -> tuple[CubicSpline, float]:
        """Spline q(s), s in [0, 1], tracing the tool line; returns it and its max error (m)."""
        key = (
            *self.origin.tolist(),
            self.half_height,
            *np.asarray(p0, float).tolist(),
            angle,
            distance,
        )
        plans = SlideSim._plans
        if key in plans:
            plans.move_to_end(key)
            return plans[key]
        plans[key] = result = self._plan(p0, angle, distance)
        if len(plans) > self.PLAN_CACHE_SIZE:
            plans.popitem(last=False)
        return result

    def _plan(self, p0: np.ndarray, angle: float, distance: float) -> tuple[CubicSpline, float]:
        u = np.array([np.cos(angle), np.sin(angle)])
        knots = np.linspace(0.0, 1.0, IK_KNOTS)
        qs = np.empty((IK_KNOTS, 7))
        # the first knot is solved from the ready posture: for a fixed tool start (`slide`)
        # always the same solve, so it is kept
        start = self._world(p0)
        key = tuple(start.tolist())
        if key not in SlideSim._starts:
            SlideSim._starts[key] = self.kin.solve(start, panda.Q_READY)
            if len(SlideSim._starts) > self.PLAN_CACHE_SIZE:
                SlideSim._starts.pop(next(iter(SlideSim._starts)))
        qs[0] = SlideSim._starts[key]
        for i in range(1, IK_KNOTS):
            # warm start: the previous knots' solutions extrapolated linearly along the line
            guess = qs[i - 1] if i == 1 else 2.0 * qs[i - 1] - qs[i - 2]
            qs[i] = self.kin.solve(self._world(p0 + knots[i] * distance * u), guess)
        spline = CubicSpline(knots, qs, axis=0)
        # the splined path, 4 points per knot interval, against the line
        dense = np.linspace(0.0, 1.0, 4 * (IK_KNOTS - 1) + 1)
        line = p0 + dense[:, None] * distance * u
        x, y = self.origin[0] + line[:, 0], self.origin[1] + line[:, 1]
        targets = np.column_stack([x, y, np.full(len(dense), self.half_height)])
        err = np.max(np.linalg.norm(self.kin.positions(spline(dense)) - targets, axis=1))
        return spline, float(err)

    def _simulate(
        self,
        q0: np.ndarray,
        control: np.ndarray,
        hold: np.ndarray,
        motion_time: float,
        *,
        puck_velocity: tuple[float, float],
    ) -> tuple[np.ndarray, np.ndarray]:
        """Arm at q0 (rad) at rest, puck at `PUCK_START` with planar `puck_velocity` (m/s);
        apply `control` (nstep x nu), then `hold`, natively until the puck rests after
        `motion_time` (s). Returns the full-physics states (initial state first) and the tool
        sensor (world m) of each of them.

        Steps run in chunks that end where the puck is predicted to stop (Coulomb friction
        decelerates it at mu g), so almost no step is simulated past the rest; chunks continue
        each other exactly (`sim.native_rollout`), so where they end changes nothing.
        """
        m, d = self.model, self.data
        dt = self.dt
        mujoco.mj_resetData(m, d)
        d.qpos[self.kin.qadr] = q0
        d.joint("puck_x").qpos[0], d.joint("puck_y").qpos[0] = PUCK_START
        d.joint("puck_z").qpos[0] = self.half_height
        d.joint("puck_x").qvel[0], d.joint("puck_y").qvel[0] = puck_velocity
        d.ctrl[:] = control[0]
        mujoco.mj_forward(m, d)
        sim.clear_warnings(d)
        sim.check_warnings(d, "slide initialisation")
        state = sim.get_state(m, d)
        vx, vy = self.index.qvel("puck_x", "puck_y")
        chunks, tools = [state[None, :]], []
        warm = None
        done = 0
        t_end = motion_time + REST_CAP
        # first chunk: through the motion; then up to the predicted rest, then short chunks
        size = max(1, int(np.ceil(motion_time / dt - 1e-9)))
        while True:
            if done + size <= len(control):
                ctrl = control[done : done + size]
            else:
                ctrl = np.vstack(
                    [control[done:], np.tile(hold, (done + size - max(done, len(control)), 1))]
                )
            states, sensors, warm = sim.native_rollout(
                m, d, state, ctrl, initial_warmstart=warm, context="slide rollout"
            )
            tools.append(sensors[:, self._tool])
            speed = np.hypot(states[:, vx], states[:, vy])
            at_rest = (states[:, 0] >= motion_time - 1e-9) & (speed < REST_SPEED)
            if np.any(at_rest):
                chunks.append(states[: int(np.argmax(at_rest)) + 1])
                return np.vstack(chunks), np.vstack(tools)
            chunks.append(states)
            done += size
            state = states[-1]
            if state[0] > t_end:
                raise SimulationError(
                    f"the puck was still moving ({speed[-1]:.4f} m/s) {REST_CAP} s after the push "
                    f"(radius {self.radius} m, friction {self.friction})"
                )
            # time to slow from the current speed to REST_SPEED at mu g, 2 % and 10 steps spare,
            # but no further than just past the cap
            to_rest = max(0.0, speed[-1] - REST_SPEED) / (self.friction * self.gravity + 1e-9)
            to_cap = (t_end - state[0]) / dt
            size = int(np.ceil(min(1.02 * to_rest / dt, to_cap))) + 10

    def free_slide(self, velocity: tuple[float, float]) -> tuple[np.ndarray, float]:
        """Launch the puck from `PUCK_START` at planar `velocity` (m/s), tool held clear at
        `TOOL_START`; return its rest position (table-plane m) and the rest time (s)."""
        spline, _ = self.plan(TOOL_START, 0.0, POLICY_SPACE.low[1])
        hold = np.concatenate([spline(0.0), np.zeros(7)])
        control = np.tile(hold, (int(round(_CHUNK / self.dt)), 1))
        full, _ = self._simulate(spline(0.0), control, hold, 0.0, puck_velocity=velocity)
        final = full[-1]
        return final[self.index.qpos("puck_x", "puck_y")], float(final[0])

    def push(
        self,
        p0: np.ndarray,
        angle: float,
        distance: float,
        duration: float,
        *,
        keep_physics: bool = False,
    ) -> PushResult:
        """Strike: tool tip from p0 (table-plane m) along `angle` (rad) by `distance` (m) in
        `duration` (s), then hold; simulate until the puck rests. `keep_physics` keeps every
        full-physics state in the result (for rendering)."""
        spline, path_error = self.plan(p0, angle, distance)
        dt = self.dt
        ref = joint_reference(spline, path_error, angle, distance, duration, dt)
        n_push = ref.n_push

        full, tool = self._simulate(
            spline(0.0), ref.control, ref.hold, ref.motion_time, puck_velocity=(0.0, 0.0)
        )
        px, py = self.index.qpos("puck_x", "puck_y")
        steps = full.shape[0] - 1
        # 100 Hz samples, always including the start and the final (rest) state
        stride = max(1, int(round(1.0 / (SAMPLE_RATE * dt))))
        idx = np.unique(np.append(np.arange(0, full.shape[0], stride), full.shape[0] - 1))
        puck = np.column_stack([full[idx, px], full[idx, py]])

        # tracking during the push: joint error against the reference, tool tip against the line
        n_track = min(n_push, steps)
        q_act = full[1 : n_track + 1][:, self.index.qpos(*self.kin.joints)]
        tracking = tracking_error(q_act, ref.q_ref)
        u = np.array([np.cos(angle), np.sin(angle)])
        # the tool at state k + 1 (after step k), at 100 Hz: its sensor, or for a last state
        # no step started from, its kinematics
        k = np.arange(0, n_track, stride)
        tip = np.empty((len(k), 3))
        sensed = k + 1 < len(tool)
        tip[sensed] = tool[k[sensed] + 1]
        tip[~sensed] = self.kin.positions(q_act[k[~sensed]])
        rel = tip[:, :2] - self._world(p0)[:2]
        along = np.clip(rel @ u, 0.0, distance)
        off = np.column_stack([rel - along[:, None] * u, tip[:, 2] - self.half_height])
        err = np.linalg.norm(off, axis=1)
        # before the stop blend (t <= theta_t) vs during it, when the puck has left the tool
        pushing = (k + 1) * dt <= duration
        line_err = float(np.max(err[pushing], initial=0.0))
        stop_err = float(np.max(err[~pushing], initial=0.0))
        return PushResult(
            states=puck,
            times=full[idx, 0],
            sim_steps=steps,
            tracking_error=tracking,
            tool_line_error=line_err,
            tool_stop_error=stop_err,
            path_error=path_error,
            max_speed_ratio=ref.max_speed_ratio,
            contact=bool(np.linalg.norm(puck[-1] - puck[0]) > 1e-3),
            physics=full if keep_physics else None,
        )


class SlideInstance(SimulatedInstance):
    """One draw of `slide` or `slide-gc`: hidden parameters, a goal, and (compiled on first use)
    the simulation that executes its rollouts."""

    sim: SlideSim

    def goal_marker(self) -> GoalMarker:
        """The goal as a disc on the table (radius `GOAL_MARKER_RADIUS`), at table-plane tau_g
        (the puck body's frame)."""
        model = self.sim.model
        origin = model.body("puck").pos
        table = float(model.geom("table").pos[2])
        x, y = origin[:2] + self.goal
        return GoalMarker(np.array([x, y, table]), GOAL_MARKER_RADIUS, "disc")

    def execute(self, theta: object, keep_physics: bool = False) -> tuple[Rollout, np.ndarray]:
        requested, clipped, was_clipped = self.task.space.check(theta)
        angle, distance, duration = (float(v) for v in clipped)
        start = time.perf_counter()
        result = self.sim.push(
            self.task.tool_start(angle), angle, distance, duration, keep_physics=keep_physics
        )
        wall = time.perf_counter() - start
        error = result.states[-1] - self.goal
        rollout = Rollout(
            theta=clipped,
            requested_theta=requested,
            clipped=was_clipped,
            states=result.states,
            times=result.times,
            goal=self.goal.copy(),
            error=error,
            cost=float(np.linalg.norm(error)),
            info={
                "tau": dict(self.tau),
                "sim_steps": result.sim_steps,
                "wall_time_s": wall,
                "tracking_error_rad": result.tracking_error,
                "tool_line_error_m": result.tool_line_error,
                "tool_stop_error_m": result.tool_stop_error,
                "path_error_m": result.path_error,
                "max_joint_speed_ratio": result.max_speed_ratio,
                "puck_moved": result.contact,
                "rest_time_s": float(result.times[-1]),
            },
        )
        return rollout, result.physics

    def __repr__(self) -> str:
        return f"SlideInstance(task={self.task.name!r}, seed={self.seed}, tau={self.tau})"


#: In-Weights scene paragraph of both slide tasks (paper appendix, "In-Weights Reasoning")
DESCRIBE_SCENE = (
    "A robot is positioned in front of a table. The robot has an arm which is extended over the "
    "table. The tool connected to the robot is a cylinder, starting perpendicular to the "
    "tabletop. In front of the robot arm on the table is a puck, which is also a cylinder, and it "
    "can move freely on the tabletop. The task is to use the robot arm to slide the puck on the "
    "table to a goal position. The robot tool and the puck start so that planar motions over the "
    "tabletop will cause the two to collide (i.e., no vertical motion of the robot tool is "
    "required). The robot has a single action to complete the task - it cannot take multiple "
    "actions."
)
#: what an interaction line's error e = s_T - tau_g is
DESCRIBE_OUTCOME = "the final position of the puck relative to the goal location"


def _describe_bounds(angle: str) -> str:
    """The In-Weights bounds paragraph; `angle` names the first term ("angle of motion")."""
    lo, hi = POLICY_SPACE.low, POLICY_SPACE.high
    return (
        f"The actions are bounded. The {angle} must lie between {lo[0]:.3f} and {hi[0]:.3f} "
        f"radians. The distance must be between {lo[1]:.3f} and {hi[1]:.3f} meters. The motion "
        f"can take between {lo[2]:.3f} and {hi[2]:.3f} seconds to complete. The provided actions "
        "will be clipped into this range. The action is mapped to a dense set of tool locations "
        "via linear interpolation and executed on the system."
    )


class _SlideBase(Task):
    space = POLICY_SPACE
    theta_0 = THETA_0
    state_dim = 2
    state_labels = ("table x", "table y")
    version = VERSION
    #: m: the puck ends at most the longest push plus its free slide from the fastest push on the
    #: slipperiest table (0.35 + 0.7^2 / (2 0.007 g) = 3.9 m) from its start, and every goal is
    #: within 0.85 m of it: 5 m bounds every error (`test_slide_errors_stay_inside_...`)
    error_bound = 5.0
    #: m: other BLAS kernels moved outcomes by up to 5.4e-13 m (the spline and IK solves go
    #: through LAPACK), a 1e-12 relative change of theta or of the start state by up to
    #: 6.4e-12 m; 10 times the largest, rounded up (docs/reproducibility.md). A 1 % friction
    #: change moves the puck by millimetres
    outcome_tolerance = Tolerance(1e-10)

    def __init__(self, options: SimOptions = SimOptions()) -> None:
        self.options = options

    @abstractmethod
    def tool_start(self, angle: float) -> np.ndarray:
        """Tool contact centre's start in table-plane m for approach `angle` (rad)."""

    @abstractmethod
    def simulation(self, tau: dict[str, float]) -> SlideSim:
        """The compiled scene for hidden parameters `tau` (validated by `instance`)."""


def _check_puck(radius: float, friction: float) -> None:
    # the puck must fit between the tool and the slide-gc tool start (and be a real puck)
    limit = GC_APPROACH - TOOL.radius
    if not (np.isfinite(radius) and 0.0 < radius < limit):
        raise TaskError(f"puck radius must be in (0, {limit:g}) m, got {radius!r}")
    if not (np.isfinite(friction) and friction >= 0.0):
        raise TaskError(f"friction must be a finite number >= 0, got {friction!r}")


class SlideTask(_SlideBase):
    """`slide` (paper Sec. 3.1.1): strike a puck of unknown radius and friction to a fixed goal.

    ## Description
    A Franka Panda with a cylindrical tool pushes a planar puck across a table (scene
    ``slide.xml``; physics in this module's docstring). Positions are table-plane coordinates
    (m), x pointing away from the robot.

    ## Policy space
    theta = (angle rad, distance m, duration s) in the box [-0.464, 0.464] x [0.112, 0.35] x
    [0.5, 5.0] (`POLICY_SPACE`; the paper's bounds): the tool moves from its start along `angle`
    (0 = straight forward, +x) by `distance` in `duration`, on the paper's straight line with
    60 ms corner blends, then holds. A theta outside the box is clipped and recorded
    (`Rollout.clipped`); a non-finite one is refused (TaskError).

    ## State, error and cost
    s_t = the puck centre (x, y) in m, sampled at 100 Hz; error e = s_T - tau_g (Sec. 4.2) at
    the puck's rest, cost = ||e|| in m (Eq. 2); `error_bound` = 5 m per axis.

    ## Start
    Tool contact centre at `TOOL_START` = (0, 0), puck at `PUCK_START` = (0.1, 0), both at
    rest; goal tau_g = `SLIDE_GOAL` = (0.8, 0). theta_0 = the middle of the box.

    ## Hidden parameters
    tau = {"radius": m, "friction": puck-table coefficient}, uniform in `SLIDE_RADIUS` =
    [0.025, 0.045] x `SLIDE_FRICTION` = [0.007, 0.02] from `sample(seed)`;
    `instance(radius, friction)` builds any other (validated there: 0 < radius < 0.085 m,
    friction >= 0 finite).

    ## End of a rollout
    When the puck is at rest after the push (planar speed < 1 mm/s); SimulationError if it
    still moves 12 s after the push, on any MuJoCo warning, or if the arm cannot follow the
    line (IK, or the splined path > 1 mm off it).

    ## Version history
    - slide-1: MuJoCo 4.0.1, Panda from DH parameters, spline IK + joint servos, 1 ms, planar
      puck, overdamped frictionless tool-puck contact; friction in [0.02, 0.05].
    - slide-2: friction in [0.007, 0.02] so that every theta* lies inside the bounds (the
      module docstring, "Calibration"); tool-puck contact damping ratio 4 (was 2); IK warm
      start extrapolated along the line (the same path to < 1 um, fewer iterations); the puck
      rests within 12 s (was 10 s) of the push.
    """

    name = "slide"
    goal_conditioned = False
    tags = ("simulated", "paper", "quickstart")

    def tool_start(self, angle: float) -> np.ndarray:
        return TOOL_START.copy()

    def describe(self, goal: np.ndarray) -> str:
        """The paper appendix's In-Weights text of `slide`, byte for byte (for its goal)."""
        goal = check_goal(goal)
        return "\n".join(
            [
                DESCRIBE_SCENE,
                f"The robot tool starts at location {coordinates(TOOL_START)} on the tabletop. "
                f"The puck starts at location {coordinates(PUCK_START)} on the tabletop. "
                f"The goal is to move the puck to {coordinates(goal)}.",
                "The action space of the robot is the polar coordinates for a planar motion of "
                "the robot tool relative to its starting position and the time it takes to "
                "complete the motion. The first term is the angle of motion, where 0 degrees "
                "moves straight forward along the x dimension. The second term is the distance "
                "in that direction the robot will move. The third term is the time it will take "
                "to complete the motion.",
                _describe_bounds("angle of motion"),
                PREVIOUS_INTERACTIONS,
                interactions_paragraph(DESCRIBE_OUTCOME),
            ]
        )

    def sample(self, seed: int) -> SlideInstance:
        seed = check_seed(seed)
        rng = np.random.default_rng(seed)
        radius = float(rng.uniform(*SLIDE_RADIUS))
        friction = float(rng.uniform(*SLIDE_FRICTION))
        return self.instance(radius, friction, seed=seed)

    def instance(self, radius: float, friction: float, *, seed: int = 0) -> SlideInstance:
        """An instance with explicit hidden parameters (radius m, friction), for sweeps."""
        _check_puck(radius, friction)
        tau = {"radius": float(radius), "friction": float(friction)}
        return SlideInstance(self, seed, tau, SLIDE_GOAL.copy())

    def simulation(self, tau: dict[str, float]) -> SlideSim:
        return SlideSim(tau["radius"], tau["friction"], self.options)


class SlideGoalTask(_SlideBase):
    """`slide-gc` (paper Sec. 3.1.2): strike a known puck to a goal that varies.

    ## Description
    The scene of `slide` with the puck's radius (`GC_RADIUS`) and friction (`GC_FRICTION`)
    fixed; the goal tau_g varies.

    ## Policy space
    As `slide`, except that theta's angle is the approach angle to the puck: the tool starts
    `GC_APPROACH` = 0.1 m behind the puck centre along it and moves through the centre, so
    contact is always made and the puck leaves along the angle.

    ## State, error and cost
    As `slide`: s_t the puck centre (m, 100 Hz), e = s_T - tau_g, cost = ||e|| (m).

    ## Start
    Puck at `PUCK_START` = (0.1, 0), tool 0.1 m behind it along theta's angle, at rest.
    theta_0 = the middle of the box.

    ## Goals
    tau = {"goal_x", "goal_y"} (m), uniform in the rectangle `GC_GOAL_LOW`-`GC_GOAL_HIGH` =
    [0.45, 0.85] x [-0.15, 0.15] from `sample(seed)`; `instance(goal)` builds any other.

    ## End of a rollout
    As `slide`.

    ## Version history
    - slide-1: as `slide`'s, friction 0.035.
    - slide-2: as `slide`'s; friction 0.012, so that every goal is reached inside the bounds.
    """

    name = "slide-gc"
    goal_conditioned = True
    tags = ("simulated", "goal-conditioned", "paper", "quickstart")

    def __init__(self, options: SimOptions = SimOptions()) -> None:
        super().__init__(options)
        # radius and friction are fixed: every instance shares one compiled scene
        self._sim: SlideSim | None = None

    def tool_start(self, angle: float) -> np.ndarray:
        # behind the puck along the approach angle, so the tool moves through the puck centre
        return PUCK_START - GC_APPROACH * np.array([np.cos(angle), np.sin(angle)])

    def describe(self, goal: np.ndarray) -> str:
        """In-Weights text of `slide-gc` for goal `goal` (table-plane m), as specific as the
        paper's `slide` text: the tool's start follows the approach angle."""
        goal = check_goal(goal)
        return "\n".join(
            [
                DESCRIBE_SCENE,
                f"The puck starts at location {coordinates(PUCK_START)} on the tabletop. The "
                f"robot tool starts {GC_APPROACH:.3f} meters from the center of the puck, behind "
                "it along the approach angle of the action, so that its motion strikes the puck "
                f"at its center. The goal is to move the puck to {coordinates(goal)}.",
                "The action space of the robot is the polar coordinates for a planar motion of "
                "the robot tool relative to its starting position and the time it takes to "
                "complete the motion. The first term is the approach angle of the motion towards "
                "the puck, where 0 degrees moves straight forward along the x dimension; the puck "
                "leaves along this angle. The second term is the distance in that direction the "
                "robot will move. The third term is the time it will take to complete the "
                "motion.",
                _describe_bounds("approach angle"),
                PREVIOUS_INTERACTIONS,
                interactions_paragraph(DESCRIBE_OUTCOME),
            ]
        )

    def sample(self, seed: int) -> SlideInstance:
        seed = check_seed(seed)
        rng = np.random.default_rng(seed)
        goal = rng.uniform(GC_GOAL_LOW, GC_GOAL_HIGH)
        return self.instance(goal, seed=seed)

    def instance(self, goal: np.ndarray, *, seed: int = 0) -> SlideInstance:
        """An instance with an explicit goal (table-plane m)."""
        goal = check_goal(goal)
        tau = {"goal_x": float(goal[0]), "goal_y": float(goal[1])}
        return SlideInstance(self, seed, tau, goal)

    def simulation(self, tau: dict[str, float]) -> SlideSim:
        if self._sim is None:
            self._sim = SlideSim(GC_RADIUS, GC_FRICTION, self.options)
        return self._sim


#: the tasks of this module, registered by `icpi.tasks.registry` (names and tags: class attributes)
TASKS = (SlideTask, SlideGoalTask)
