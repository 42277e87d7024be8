"""The `roll-gc` task (paper Sec. 3.1.5): a Panda strikes a cue ball seen by a top-down camera.

The paper's fifth task runs on a real MELFA-Assista robot with a block end-effector that
strikes a cue ball on a billiards table; its state is the ball's *pixel* location in a
top-down camera. No model of that arm is public, so this simulated twin uses the Franka Panda
the slide tasks already build from its published kinematics (`icpi.tasks.arms.panda`), with a block
tool; the state goes through the same camera-and-pixels path as on the real system: frames
are rendered offscreen (`icpi.tasks.render`) and the ball is found in them by the tracker that
also serves a real camera (`icpi.tasks.real.tracker`). The real system is `roll-gc-real`
(`icpi.tasks.real.roll_real`): same policy, cost and tracker, rollouts executed by the user's robot.

Scene (MuJoCo 4.0.1, ``roll.xml`` beside this module, the arm ``arms/panda_block.xml``).
World z = 0 is the cloth; the Panda's base is at the world origin behind the foot cushion.
*Table-plane coordinates* (m) are world x-y shifted by the site ``table_origin`` (0.3, 0), x
pointing away from the robot, as in `slide`. A 9-ft table: playing surface 2.54 x 1.27 m
(table-plane x from -0.2 to 2.34, y from -0.635 to 0.635) bounded by cushions whose faces the
ball meets at its equator. The cue ball (57.2 mm diameter, 0.17 kg, a free body) starts at rest
at `BALL_START` = (0.1, 0), 0.3 m in front of the foot cushion.

Ball physics. Ball-cloth contact has condim 6 (sliding, torsional and rolling friction),
elliptic cones, implicitfast, 1 ms:

- sliding friction mu = `SLIDING_FRICTION` = 0.2 (ball-cloth, the typical value of the
  billiards literature: Marlow, "The Physics of Pocket Billiards", 1995; Alciatore's technical
  proofs and "pool physics property constants": 0.15-0.4, typically 0.2);
- rolling resistance mu_r = `ROLLING_RESISTANCE` = 0.01 (same sources: 0.005-0.015): a
  rolling ball decelerates at mu_r g. MuJoCo's rolling friction is a torque mu_roll N (mu_roll
  in metres) opposing the spin; for a solid sphere rolling without slipping that decelerates it
  at (5/7) mu_roll g / R, so mu_roll = (7/5) mu_r R (`rolling_coefficient`);
- spin about the vertical decays at `SPIN_DECELERATION` = 10 rad/s^2 (Alciatore: 5-15):
  MuJoCo's torsional coefficient = 10 (2/5) R^2 / g (`torsional_coefficient`).

Struck without spin at v0, the ball slides, friction spins it up and it rolls without
slipping after 12 v0^2 / (49 mu g), at 5/7 v0; it then decelerates at mu_r g until it stops.
Measured against these (`tests/tasks/test_roll.py`, `free_roll`): see `docs/simulation.md`.
The cloth contact uses `CLOTH_SOLREF` = (5 ms, 1): with MuJoCo's default (20 ms) the soft
contact let the ball hop 0.6 mm when struck and the slide-to-roll transition came 15 % late;
at 5 ms the hop is 0.13 mm and the transition within 6 %. Cushions: frictionless vertical
faces with a bouncy contact (`CUSHION_SOLREF` = 20 ms, damping ratio 0.15: a normal
restitution of ~0.6-0.7, the literature's 0.6-0.9; 5 ms with damping 0.1 injected energy
until the ball left the table). An outcome after a cushion bounce is less robust than a direct
roll (the rebounding ball still spins forward and slides hard on the cloth): halving or
doubling the timestep moves it by up to ~1 cm at the fastest strikes, against < 0.6 mm for
direct rolls. Every goal of the goal region is reached without a cushion.

Strike. The block (`TOOL`: 40 mm deep along the motion, 60 mm wide, 50 mm tall) is held with
its face normal along the approach angle (6-D IK, `panda.ArmKinematics.solve(heading=...)`),
its face centre at the ball's centre height, so it meets the ball at the equator: a
horizontal, frictionless (condim 1: face friction would push the spinning ball up or down)
and overdamped (solref 5 ms, 2: an inelastic push) contact. The tool path is `slide-gc`'s:
the face centre starts `GC_APPROACH` = 0.1 m behind the ball centre along theta's approach
angle and moves along it by theta_d in theta_t (the paper's linear interpolation, with
`trajectory.path_timing`'s 60 ms corner blends), through IK at `trajectory.IK_KNOTS` points, a
cubic spline and the joint servos, as in `slide`. Policy and bounds are `slide-gc`'s
(`trajectory.POLICY_SPACE`). The rollout runs natively until the ball rests (planar speed <
`REST_SPEED` after the push) or fails after `REST_CAP` s.

Camera and state. The camera ``top`` hangs 1.5 m above the centre of the playing surface
(world (1.37, 0, 1.5)), looking straight down, image right = table +x, image up = table +y,
vertical field of view 55 deg, rendered at `IMAGE_SIZE` = 640 x 360 pixels: the whole playing
surface is in view (about 235 px per metre; the ball is ~13 px across). Pixels are OpenCV's (u
right, v down, pixel centres at integers; `icpi.tasks.real.camera`). The state s_t is the tracked
pixel (u, v) of the ball; s_T is tracked in the frame rendered at rest. By default only that
frame is rendered and tracked per rollout, with s_0 (the ball at its fixed start) tracked
once per scene: states = [s_0, s_T]; `SimOptions.track_rate` (Hz) also tracks the trajectory.
error e = s_T - tau_g and cost = ||e|| are in pixels (`cost_unit = "px"`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import cached_property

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
    TaskInstance,
    check_goal,
    check_seed,
    coordinates,
    interactions_paragraph,
)
from icpi.tasks.numerics import Tolerance
from icpi.tasks.real.camera import PinholeCamera
from icpi.tasks.real.tracker import BallTracker, TrackingError
from icpi.tasks.render import Renderer
from icpi.tasks.trajectory import (
    IK_KNOTS,
    POLICY_SPACE,
    THETA_0,
    joint_reference,
    tracking_error,
)

#: the scene (beside this module)
SCENE = "roll.xml"
#: ball start, table-plane m (as the puck of the slide tasks)
BALL_START = np.array([0.1, 0.0])
#: tool face centre to ball centre at the start, along the approach angle, m (as `slide-gc`)
GC_APPROACH = 0.1

BALL_RADIUS = 0.0286  #: m (57.2 mm cue ball)
BALL_MASS = 0.17  #: kg
SLIDING_FRICTION = 0.2  #: ball-cloth (Marlow; Alciatore)
ROLLING_RESISTANCE = 0.01  #: ball-cloth, rolling deceleration / g (Marlow; Alciatore)
SPIN_DECELERATION = 10.0  #: rad/s^2, spin about the vertical (Alciatore)
GRAVITY = 9.81  #: m/s^2, the scene's
#: ball-cloth contact: time constant s, damping ratio (see the module docstring)
CLOTH_SOLREF = (0.005, 1.0)
#: ball-cushion contact: time constant s, damping ratio (a bouncy contact)
CUSHION_SOLREF = (0.02, 0.15)
CUSHIONS = ("foot", "head", "left", "right")

#: the tracking camera and the image it gives, (width, height) pixels
CAMERA = "top"
IMAGE_SIZE = (640, 360)
#: the tracker's segmentation threshold (darkest channel, 0-255): the emissive ball renders
#: at 255, the arm's white links at ~210 at most of their pixels
TRACKER_THRESHOLD = 200
#: goals tau_g: uniform in this pixel rectangle (u, v) of the `top` camera's image
GOAL_LOW = np.array([210.0, 135.0])
GOAL_HIGH = np.array([400.0, 225.0])

#: the ball is at rest once its planar speed is below this after the push, m/s
REST_SPEED = 1e-3
#: a rollout fails if the ball is not at rest this long after the push, s
REST_CAP = 20.0
#: chunk of simulated time between checks for rest, s
_CHUNK = 1.0

VERSION = "roll-1: mujoco 4.0.1, panda DH arm + block, 6-D spline IK servos, dt 1 ms, free ball"


def rolling_coefficient() -> float:
    """MuJoCo's rolling friction (m) that decelerates a rolling ball at mu_r g."""
    return 7.0 / 5.0 * ROLLING_RESISTANCE * BALL_RADIUS


def torsional_coefficient() -> float:
    """MuJoCo's torsional friction (m) that slows the ball's vertical spin at
    `SPIN_DECELERATION`: torque mu_t m g over the moment of inertia (2/5) m R^2."""
    return SPIN_DECELERATION * 0.4 * BALL_RADIUS**2 / GRAVITY


@dataclass(frozen=True)
class BlockTool:
    """The block end-effector: a shaft on the flange and a box whose front face strikes.

    The tool body's x axis (the flange's) is the face normal; the IK site `panda.TOOL_SITE` is
    the centre of the front face, `length` below the flange.
    """

    length: float = 0.33  #: m, flange to the block's centre
    depth: float = 0.04  #: m, along the face normal (the direction of motion)
    width: float = 0.06  #: m
    height: float = 0.05  #: m
    shaft_radius: float = 0.015  #: m
    block_mass: float = 0.32  #: kg (aluminium, 40 x 60 x 50 mm)
    shaft_mass: float = 0.15  #: kg

    @property
    def summary(self) -> str:
        return (
            f"a block tool {self.depth:g} x {self.width:g} x {self.height:g} m on a shaft, "
            f"{self.length:g} m below the flange, {self.block_mass + self.shaft_mass:g} kg"
        )

    def body_lines(self) -> list[str]:
        shaft = (self.length - self.height / 2) / 2
        return [
            "<!-- the roll task's block tool; its face normal is the flange's x axis -->",
            f'<body name="tool" pos="0 0 {panda.FLANGE_D:.6f}" gravcomp="1">',
            f'  <geom name="tool_visual" type="cylinder" size="{self.shaft_radius:.4f} '
            f'{shaft:.4f}" pos="0 0 {shaft:.4f}" mass="{self.shaft_mass:.4f}" contype="0" '
            'conaffinity="0" rgba="0.15 0.15 0.2 1"/>',
            f'  <geom name="{panda.TOOL_GEOM}" type="box" size="{self.depth / 2:.4f} '
            f'{self.width / 2:.4f} {self.height / 2:.4f}" pos="0 0 {self.length:.6f}" '
            f'mass="{self.block_mass:.4f}" contype="0" conaffinity="0" rgba="0.1 0.1 0.3 1"/>',
            f'  <site name="{panda.TOOL_SITE}" pos="{self.depth / 2:.6f} 0 {self.length:.6f}" '
            'size="0.004"/>',
            "</body>",
        ]


TOOL = BlockTool()


@dataclass(frozen=True)
class SimOptions:
    """Numerical settings; None keeps the scene file's value. Tests vary them."""

    timestep: float | None = None  #: s (the scene: 1 ms)
    #: also track the ball at this rate (Hz) between s_0 and s_T; 0 = the final frame only
    track_rate: float = 0.0


def scene_spec(options: SimOptions = SimOptions()) -> mujoco.MjSpec:
    """The roll scene with this module's physical constants written into it."""
    spec = sim.load_scene(SCENE)
    ball = spec.geom("ball")
    ball.size[0] = BALL_RADIUS
    ball.mass = BALL_MASS
    cloth = spec.pair("ball_cloth")
    cloth.friction[:] = [
        SLIDING_FRICTION,
        SLIDING_FRICTION,
        torsional_coefficient(),
        rolling_coefficient(),
        rolling_coefficient(),
    ]
    cloth.solref[:] = CLOTH_SOLREF
    for name in CUSHIONS:
        spec.pair(f"ball_cushion_{name}").solref[:] = CUSHION_SOLREF
    if options.timestep is not None:
        spec.option.timestep = options.timestep
    return spec


@dataclass
class StrikeResult:
    """Raw outcome of one simulated strike."""

    full: np.ndarray  #: full-physics states, the initial one first, the rest state last
    ball: np.ndarray  #: ball centre, table-plane m, one row per state of `full`
    sim_steps: int
    tracking_error: float  #: max |q - q_ref| during the push, rad
    path_error: float  #: max distance of the planned (splined) face centre from the line, m
    max_speed_ratio: float  #: max |qdot_ref| / vendor velocity limit
    cushion_contact: bool  #: whether the ball reached a cushion


class RollSim:
    """The compiled roll scene: strikes, free rolls, and the camera that tracks the ball."""

    def __init__(self, options: SimOptions = SimOptions()) -> None:
        self.options = options
        self.model = scene_spec(options).compile()
        self.data = mujoco.MjData(self.model)
        self.kin = panda.ArmKinematics(self.model)
        self.index = sim.StateIndex(self.model)
        self.dt = self.model.opt.timestep
        #: world (x, y) of the table-plane origin, m
        self.origin = self.model.site("table_origin").pos[:2].copy()
        #: state-vector columns of the ball's position (world x, y, z, m) and planar velocity
        self.ball_xyz = self.index.qpos("ball")[:3]
        self.ball_velocity = self.index.qvel("ball")[:2]
        #: the ball starts resting in the soft cloth contact (it settles ~0.4 mm in)
        self.rest_height = BALL_RADIUS - self._settling_depth()
        self.camera = PinholeCamera.from_model(self.model, CAMERA, *IMAGE_SIZE)
        self.tracker = BallTracker(
            threshold=TRACKER_THRESHOLD,
            roi=self.playing_surface_roi(),
            expected_area=float(np.pi * self.ball_pixel_radius() ** 2),
        )
        self._renderer: Renderer | None = None
        self._renderer_pid = -1

    def _settling_depth(self) -> float:
        """How far the ball sinks into the cloth's soft contact at rest, m."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.joint("ball").qpos[:3] = [*self._world_xy(BALL_START), BALL_RADIUS]
        for _ in range(500):
            mujoco.mj_step(m, d)
        depth = BALL_RADIUS - float(d.joint("ball").qpos[2])
        mujoco.mj_resetData(m, d)
        return depth

    def _world_xy(self, p: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(p, dtype=float)

    def table_plane(self, world_xy: np.ndarray) -> np.ndarray:
        return np.asarray(world_xy, dtype=float) - self.origin

    def playing_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest table-plane (x, y) the ball centre can reach (touching a
        cushion's face), m."""
        low, high = np.full(2, np.inf), np.full(2, -np.inf)
        for name in CUSHIONS:
            geom = self.model.geom(f"cushion_{name}")
            centre, half = self.table_plane(geom.pos[:2]), geom.size[:2]
            low = np.minimum(low, centre + half)
            high = np.maximum(high, centre - half)
        return low + BALL_RADIUS, high - BALL_RADIUS

    def ball_pixel_radius(self) -> float:
        """The ball's radius in the image, pixels (at the centre of the view)."""
        return BALL_RADIUS * self.camera.focal / (self.camera.position[2] - self.rest_height)

    def playing_surface_roi(self) -> tuple[int, int, int, int]:
        """The pixel rectangle the ball's image can occupy (the tracker's region of interest)."""
        low, high = self.playing_surface()
        corners = np.array([[x, y] for x in (low[0], high[0]) for y in (low[1], high[1])])
        world = np.column_stack([self._world_xy(corners), np.full(4, BALL_RADIUS)])
        px = self.camera.project(world)
        margin = 2 * self.ball_pixel_radius()
        u0, v0 = np.floor(px.min(axis=0) - margin).astype(int)
        u1, v1 = np.ceil(px.max(axis=0) + margin).astype(int)
        return int(u0), int(v0), int(u1), int(v1)

    # ---------------------------------------------------------------------------- camera

    @property
    def renderer(self) -> Renderer:
        """The offscreen renderer of this scene, created once per process."""
        if self._renderer is None or self._renderer_pid != os.getpid():
            # a renderer inherited through fork is not usable (its GL context is the parent's)
            self._renderer = Renderer(self.model, width=IMAGE_SIZE[0], height=IMAGE_SIZE[1])
            self._renderer_pid = os.getpid()
        return self._renderer

    def frame(self, state: np.ndarray) -> np.ndarray:
        """The `top` camera's frame (H x W x 3 uint8) of a full-physics state."""
        return self.renderer.render_state(state, CAMERA)

    def track(self, state: np.ndarray) -> np.ndarray:
        """The ball's pixel (u, v) tracked in the frame of a full-physics state."""
        try:
            return self.tracker.track(self.frame(state))
        except TrackingError as exc:
            ball = self.table_plane(state[self.ball_xyz[:2]])
            raise TrackingError(
                f"{exc} (the ball is at table-plane {np.round(ball, 4).tolist()} m)"
            ) from exc

    def project(self, xy: np.ndarray) -> np.ndarray:
        """Pinhole pixel (u, v) of the ball centre at table-plane `xy` (m), resting."""
        xy = np.asarray(xy, dtype=float)
        world = np.concatenate(
            [self._world_xy(xy), np.full(xy.shape[:-1] + (1,), self.rest_height)], axis=-1
        )
        return self.camera.project(world)

    @cached_property
    def start_pixel(self) -> np.ndarray:
        """s_0: the ball tracked at its start (the same for every rollout), pixels."""
        spline, _ = self.plan(self.tool_start(0.0), 0.0, POLICY_SPACE.low[1])
        hold = np.concatenate([spline(0.0), np.zeros(7)])
        return self.track(self._initial_state(spline(0.0), hold, (0.0, 0.0)))

    # ---------------------------------------------------------------------------- physics

    @staticmethod
    def tool_start(angle: float) -> np.ndarray:
        """Tool face centre's start, table-plane m: behind the ball along the approach angle."""
        return BALL_START - GC_APPROACH * np.array([np.cos(angle), np.sin(angle)])

    def _face_world(self, p: np.ndarray) -> np.ndarray:
        """World position (m) of the face centre over table-plane p, at the ball's centre."""
        x, y = self._world_xy(p)
        return np.array([x, y, BALL_RADIUS])

    def plan(self, p0: np.ndarray, angle: float, distance: float) -> tuple[CubicSpline, float]:
        """Spline q(s), s in [0, 1], moving the face centre along the line with the face
        normal along `angle`; returns it and its largest distance from the line (m)."""
        u = np.array([np.cos(angle), np.sin(angle)])
        heading = np.array([u[0], u[1], 0.0])
        knots = np.linspace(0.0, 1.0, IK_KNOTS)
        qs = np.empty((IK_KNOTS, 7))
        q = panda.Q_READY
        for i, s in enumerate(knots):
            q = self.kin.solve(self._face_world(p0 + s * distance * u), q, heading=heading)
            qs[i] = q
        spline = CubicSpline(knots, qs, axis=0)
        dense = np.linspace(0.0, 1.0, 4 * (IK_KNOTS - 1) + 1)
        err = max(
            np.linalg.norm(self.kin.forward(spline(s))[0] - self._face_world(p0 + s * distance * u))
            for s in dense
        )
        return spline, float(err)

    def _initial_state(
        self, q0: np.ndarray, control0: np.ndarray, ball_velocity: tuple[float, float]
    ) -> np.ndarray:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.kin.qadr] = q0
        ball = d.joint("ball")
        ball.qpos[:] = [*self._world_xy(BALL_START), self.rest_height, 1.0, 0.0, 0.0, 0.0]
        ball.qvel[:2] = ball_velocity
        d.ctrl[:] = control0
        mujoco.mj_forward(m, d)
        sim.clear_warnings(d)
        sim.check_warnings(d, "roll initialisation")
        return sim.get_state(m, d)

    def _simulate(
        self,
        q0: np.ndarray,
        control: np.ndarray,
        hold: np.ndarray,
        motion_time: float,
        *,
        ball_velocity: tuple[float, float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Arm at q0 (rad) at rest, ball at `BALL_START` with planar `ball_velocity` (m/s) and
        no spin; apply `control` (nstep x nu), then `hold`, natively in chunks until the ball
        rests after `motion_time` (s). Returns the full-physics states, initial state first."""
        state = self._initial_state(q0, control[0], ball_velocity)
        chunks = [state[None, :]]
        warm = None
        ctrl = control
        t_end = motion_time + REST_CAP
        while True:
            states, _, warm = sim.native_rollout(
                self.model, self.data, state, ctrl, initial_warmstart=warm, context="roll rollout"
            )
            speed = np.hypot(states[:, self.ball_velocity[0]], states[:, self.ball_velocity[1]])
            at_rest = (states[:, 0] >= motion_time - 1e-9) & (speed < REST_SPEED)
            if np.any(at_rest):
                chunks.append(states[: int(np.argmax(at_rest)) + 1])
                return np.vstack(chunks)
            chunks.append(states)
            state = states[-1]
            if state[0] > t_end:
                raise SimulationError(
                    f"the ball was still moving ({speed[-1]:.4f} m/s) {REST_CAP} s after the push"
                )
            ctrl = np.tile(hold, (int(round(_CHUNK / self.dt)), 1))

    def _ball(self, full: np.ndarray) -> np.ndarray:
        return self.table_plane(full[:, self.ball_xyz[:2]])

    def free_roll(self, velocity: tuple[float, float]) -> np.ndarray:
        """Launch the ball from `BALL_START` at planar `velocity` (m/s) without spin, the tool
        held clear behind it; return the full-physics states until it rests."""
        spline, _ = self.plan(self.tool_start(0.0), 0.0, POLICY_SPACE.low[1])
        hold = np.concatenate([spline(0.0), np.zeros(7)])
        control = np.tile(hold, (int(round(_CHUNK / self.dt)), 1))
        return self._simulate(spline(0.0), control, hold, 0.0, ball_velocity=velocity)

    def strike(self, angle: float, distance: float, duration: float) -> StrikeResult:
        """The face centre moves from `tool_start(angle)` along `angle` (rad) by `distance` (m)
        in `duration` (s), then holds; simulate until the ball rests."""
        p0 = self.tool_start(angle)
        spline, path_error = self.plan(p0, angle, distance)
        ref = joint_reference(spline, path_error, angle, distance, duration, self.dt)
        full = self._simulate(spline(0.0), ref.control, ref.hold, ref.motion_time)
        n_track = min(ref.n_push, full.shape[0] - 1)
        q_act = full[1 : n_track + 1][:, self.index.qpos(*self.kin.joints)]
        tracking = tracking_error(q_act, ref.q_ref)
        ball = self._ball(full)
        low, high = self.playing_surface()
        cushion = bool(np.any(ball <= low + 1e-3) or np.any(ball >= high - 1e-3))
        return StrikeResult(
            full=full,
            ball=ball,
            sim_steps=full.shape[0] - 1,
            tracking_error=tracking,
            path_error=path_error,
            max_speed_ratio=ref.max_speed_ratio,
            cushion_contact=cushion,
        )

    def tracked_states(self, full: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """States s_t (pixels) and times (s) of a strike: s_0, frames at `track_rate` (if
        any) and the rest frame; and the number of frames rendered for it."""
        times = full[:, 0] - full[0, 0]
        rows = [len(full) - 1]
        rate = self.options.track_rate
        if rate > 0:
            marks = np.arange(1, int(times[-1] * rate) + 1) / rate
            inner = np.searchsorted(times, marks - 1e-9)
            rows = sorted(set(int(i) for i in inner if i < len(full) - 1)) + rows
        pixels = [self.track(full[i]) for i in rows]
        states = np.vstack([self.start_pixel, *pixels])
        return states, np.concatenate([[0.0], times[rows]]), len(rows)


# -------------------------------------------------------------------------------- the task


class RollInstance(SimulatedInstance):
    """One goal of `roll-gc`; its rollouts run on the task's shared compiled scene."""

    def __init__(self, task: RollGoalTask, seed: int, goal: np.ndarray | None) -> None:
        self.task = task
        self.seed = seed
        self.goal = None if goal is None else np.asarray(goal, dtype=float)
        self.tau = {} if goal is None else {"goal_u": float(goal[0]), "goal_v": float(goal[1])}

    @property
    def physics_model(self) -> mujoco.MjModel:
        return self.task.simulation().model

    def goal_marker(self) -> GoalMarker | None:
        """The goal pixel as a disc on the cloth, where the `top` camera's ray through it
        meets the plane of the resting ball's centre (so the ball covers the disc when it
        stops on the goal); None for an instance without a goal."""
        if self.goal is None:
            return None
        scene = self.task.simulation()
        centre = scene.camera.unproject(self.goal, scene.rest_height)
        return GoalMarker(centre - [0.0, 0.0, scene.rest_height], BALL_RADIUS, "disc")

    def execute(self, theta: object, keep_physics: bool = False) -> tuple[Rollout, np.ndarray]:
        """The rollout of theta and its full-physics states (kept whether asked or not: the
        rest frame is rendered from them)."""
        requested, clipped, was_clipped = self.task.space.check(theta)
        angle, distance, duration = (float(v) for v in clipped)
        scene = self.task.simulation()
        start = time.perf_counter()
        result = scene.strike(angle, distance, duration)
        simulated = time.perf_counter()
        states, times, frames = scene.tracked_states(result.full)
        tracked = time.perf_counter()
        final_m = result.ball[-1]
        projected = scene.project(final_m)
        rollout = finish_rollout(
            self,
            requested,
            clipped,
            was_clipped,
            states,
            times,
            {
                "sim_steps": result.sim_steps,
                "wall_time_s": tracked - start,
                "sim_wall_s": simulated - start,
                "track_wall_s": tracked - simulated,
                "frames_tracked": frames,
                "ball_final_m": final_m.tolist(),
                "ball_final_px_projected": projected.tolist(),
                "tracking_error_px": float(np.linalg.norm(states[-1] - projected)),
                "rest_time_s": float(times[-1]),
                "cushion_contact": result.cushion_contact,
                "tracking_error_rad": result.tracking_error,
                "path_error_m": result.path_error,
                "max_joint_speed_ratio": result.max_speed_ratio,
            },
        )
        return rollout, result.full

    def __repr__(self) -> str:
        return f"RollInstance(task={self.task.name!r}, seed={self.seed}, goal={self.tau})"


def finish_rollout(
    instance: TaskInstance,
    requested: np.ndarray,
    clipped: np.ndarray,
    was_clipped: bool,
    states: np.ndarray,
    times: np.ndarray | None,
    info: dict,
) -> Rollout:
    """The Rollout of tracked pixel `states` (final last): e = s_T - tau_g, cost = ||e||
    (pixels). An instance without a goal (a hindsight guide) takes s_T as its goal."""
    final = np.asarray(states[-1], dtype=float)
    goal = final.copy() if instance.goal is None else instance.goal.copy()
    error = final - goal
    return Rollout(
        theta=clipped,
        requested_theta=requested,
        clipped=was_clipped,
        states=np.asarray(states, dtype=float),
        times=times,
        goal=goal,
        error=error,
        cost=float(np.linalg.norm(error)),
        info={"tau": dict(instance.tau), **info},
    )


#: In-Weights scene paragraph of the roll tasks (after the paper appendix's slide text)
DESCRIBE_SCENE = (
    "A robot is positioned in front of a billiards table. The robot has an arm which is "
    "extended over the table. The tool connected to the robot is a rectangular block, starting "
    "with its flat face perpendicular to the tabletop. In front of the robot arm on the table is "
    "a billiards cue ball, which can slide and roll freely on the cloth until friction stops it; "
    "cushions bound the table. A camera looks straight down at the table, and positions are "
    "pixel coordinates (u, v) in its image: u grows away from the robot and v grows towards the "
    "robot's right. The task is to use the robot arm to strike the ball so that it rolls to a "
    "goal position. The robot tool and the ball start so that planar motions over the tabletop "
    "will cause the two to collide (i.e., no vertical motion of the robot tool is required). The "
    "robot has a single action to complete the task - it cannot take multiple actions."
)
#: what an interaction line's error e = s_T - tau_g is
DESCRIBE_OUTCOME = "the final position of the ball relative to the goal location, in pixels"


def describe(start_pixel: np.ndarray, goal: np.ndarray, width: int, height: int) -> str:
    """The In-Weights text of the roll tasks for a ball starting at `start_pixel`."""
    lo, hi = POLICY_SPACE.low, POLICY_SPACE.high
    return "\n".join(
        [
            DESCRIBE_SCENE,
            f"The image is {width} by {height} pixels. The ball starts at pixel "
            f"{coordinates(start_pixel)}. The robot tool starts {GC_APPROACH:.3f} meters from the "
            "center of the ball, behind it along the approach angle of the action, so that its "
            f"motion strikes the ball at its center. The goal is to move the ball to pixel "
            f"{coordinates(goal)}.",
            "The action space of the robot is the polar coordinates for a planar motion of the "
            "robot tool relative to its starting position and the time it takes to complete the "
            "motion. The first term is the approach angle of the motion towards the ball, where 0 "
            "degrees moves straight away from the robot (towards larger u); positive angles turn "
            "towards smaller v; the ball leaves along this angle. The second term is the distance "
            "in that direction the robot will move. The third term is the time it will take to "
            "complete the motion.",
            f"The actions are bounded. The approach angle must lie between {lo[0]:.3f} and "
            f"{hi[0]:.3f} radians. The distance must be between {lo[1]:.3f} and {hi[1]:.3f} "
            f"meters. The motion can take between {lo[2]:.3f} and {hi[2]:.3f} seconds to "
            "complete. The provided actions will be clipped into this range. The action is "
            "mapped to a dense set of tool locations via linear interpolation and executed on "
            "the system.",
            PREVIOUS_INTERACTIONS,
            interactions_paragraph(DESCRIBE_OUTCOME),
        ]
    )


def check_pixel_goal(goal: object, image_size: tuple[int, int]) -> np.ndarray:
    """A goal pixel (u, v) inside the image; TaskError naming it otherwise."""
    point = check_goal(goal)
    width, height = image_size
    if not (-0.5 <= point[0] <= width - 0.5 and -0.5 <= point[1] <= height - 0.5):
        raise TaskError(
            f"goal pixel {point.tolist()} lies outside the {width}x{height} image (u in "
            f"[0, {width - 1}], v in [0, {height - 1}])"
        )
    return point


class RollGoalTask(Task):
    """`roll-gc` (paper Sec. 3.1.5, simulated twin): strike a cue ball to a goal pixel.

    ## Description
    A Franka Panda with a block tool strikes a cue ball on a 9-ft billiards table (scene
    ``roll.xml``; physics, camera and tracking in this module's docstring). The ball slides,
    rolls and stops under the cloth's friction and rolling resistance; a top-down camera sees
    it; its state is the pixel where the tracker finds it.

    ## Policy space
    `slide-gc`'s: theta = (approach angle rad, distance m, duration s) in [-0.464, 0.464] x
    [0.112, 0.35] x [0.5, 5.0]; the block's face starts 0.1 m behind the ball centre along the
    angle, facing it, and moves along the angle by the distance in the duration, then holds.
    Clipped and recorded if outside; non-finite refused (TaskError).

    ## State, error and cost
    s_t = the ball's tracked pixel (u, v) in the `top` camera's 640 x 360 image
    (`image_size`); states = [s_0, s_T] (more with `SimOptions.track_rate`). e = s_T - tau_g,
    cost = ||e||, both in pixels (`cost_unit = "px"`); `error_bound` = 640 px per axis (no
    error can exceed the image).

    ## Start
    Ball at rest at table-plane `BALL_START` = (0.1, 0) m (pixel `start_pixel`), tool 0.1 m
    behind it along theta's angle. theta_0 = the middle of the box (a slow push: the ball
    stops well short of every goal).

    ## Goals
    tau = {"goal_u", "goal_v"} (pixels), uniform in the rectangle `GOAL_LOW`-`GOAL_HIGH` =
    [210, 400] x [135, 225] px from `sample(seed)` (on the table: 0.54-1.33 m from the ball,
    at bearings within +-0.37 rad, inside the reach of the bounds;
    `tests/tasks/test_roll_solvable.py` checks it by brute force); `instance(goal)` builds any
    other. `instance(None)` is an instance without a goal (a hindsight guide,
    `icpi.data.hindsight`): its goal is its rollout's own outcome.

    ## End of a rollout
    When the ball rests after the push (planar speed < 1 mm/s); SimulationError if it still
    moves 20 s after the push, on any MuJoCo warning, if the arm cannot follow the line, or if
    the tracker finds no ball (TrackingError).

    ## Version history
    - roll-1: MuJoCo 4.0.1, Panda from DH parameters with a block tool, 6-D spline IK + joint
      servos, 1 ms, free ball on condim-6 cloth, cushions, rendered and tracked pixels.
    """

    name = "roll-gc"
    #: renders and figures look through the tracking camera, whose pixels are the state
    camera = CAMERA
    fit_camera = False
    goal_conditioned = True
    tags = ("simulated", "goal-conditioned", "paper")
    space = POLICY_SPACE
    theta_0 = THETA_0
    state_dim = 2
    state_labels = ("u (image right)", "v (image down)")
    version = VERSION
    cost_unit = "px"
    error_bound = float(max(IMAGE_SIZE))
    #: px: tracked pixels were identical under other BLAS kernels and after 1e-12 changes of
    #: theta or of the start state (the image quantises them away); a renderer that rounds
    #: every colour one level (of 255) differently moved them by up to 0.004 px: about 10
    #: times that (0.05 px = 0.2 mm on the cloth; docs/reproducibility.md)
    outcome_tolerance = Tolerance(0.05)
    image_size = IMAGE_SIZE
    #: `icpi dataset build` uses the hindsight builder for this task (paper Sec. 4.4)
    dataset_builder = "hindsight"
    #: the box goals are drawn from, pixels (lowest, highest corner): hindsight guides may be
    #: kept to it (`icpi dataset build --in-goal-region`)
    goal_region = (tuple(GOAL_LOW.tolist()), tuple(GOAL_HIGH.tolist()))
    #: the shipped dataset keeps its guides to the goal region (measured: Lin. KNN-20 reached
    #: 2.6 px with it and 124 px with uniform guides, N = 10, K = 10)
    hindsight_in_goal_region = True

    def __init__(self, options: SimOptions = SimOptions()) -> None:
        if not (np.isfinite(options.track_rate) and options.track_rate >= 0):
            raise TaskError(f"track_rate must be >= 0 Hz, got {options.track_rate!r}")
        self.options = options
        self._sim: RollSim | None = None

    def simulation(self) -> RollSim:
        """The compiled scene, shared by every instance (compiled on first use)."""
        if self._sim is None:
            self._sim = RollSim(self.options)
        return self._sim

    @property
    def start_pixel(self) -> np.ndarray:
        """The ball's tracked pixel at its start."""
        return self.simulation().start_pixel

    def describe(self, goal: np.ndarray) -> str:
        goal = check_pixel_goal(goal, self.image_size)
        return describe(self.start_pixel, goal, *self.image_size)

    def sample(self, seed: int) -> RollInstance:
        seed = check_seed(seed)
        rng = np.random.default_rng(seed)
        return self.instance(rng.uniform(GOAL_LOW, GOAL_HIGH), seed=seed)

    def instance(self, goal: np.ndarray | None, *, seed: int = 0) -> RollInstance:
        """An instance with an explicit goal pixel (u, v), or None (a hindsight guide)."""
        checked = None if goal is None else check_pixel_goal(goal, self.image_size)
        return RollInstance(self, seed, checked)


#: the tasks of this module, registered by `icpi.tasks.registry` (names and tags: class attributes)
TASKS = (RollGoalTask,)
