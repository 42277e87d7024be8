"""A Franka Emika Panda arm built from its published kinematics, and its inverse kinematics.

The paper's `slide` tasks (Sec. 3.1.1-3.1.2) strike a puck with a cylindrical end effector on a
Panda. No Panda model can be downloaded here, so the arm is generated as MJCF from the vendor's
modified Denavit-Hartenberg (Craig) parameters, with primitive geoms, the vendor's joint limits
and the link masses published by Franka (also identified by Gaz et al., RA-L 2019). Link inertias
are those of the primitive geoms with those masses: the arm is stiffly servoed, so its own
inertia barely shows in the puck's motion.

Only the tool collides (through explicit contact pairs in the task's scene); every other arm
geom has contype = conaffinity = 0 (docs/simulation.md). The arm's MJCF, `arms/panda.xml`, is
written from these parameters by `python -m icpi.tasks.arms.generate` (`model_xml`).

Joints are driven by a position servo plus a velocity servo per joint (velocity feed-forward),
with armature and gravity compensation, never by mocap or by overwriting qpos (docs/simulation.md:
a mocap tool gives the contact zero velocity and the puck travels 3 % less).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from icpi.tasks.base import SimulationError

#: modified DH (Craig) per joint i = 1..7: (a_{i-1} m, d_i m, alpha_{i-1} rad)
DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
#: flange offset along joint 7's axis, metres
FLANGE_D = 0.107

#: vendor joint position limits, radians
Q_LOW = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_HIGH = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
#: vendor joint velocity limits, rad/s (checked by the task, not enforced by the model)
QDOT_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
#: published link masses, kg (links 1..7; Franka's URDF / Gaz et al. 2019)
LINK_MASS = (4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522)
#: base (link 0) mass, kg
BASE_MASS = 0.629769

#: "ready" posture of the vendor, radians: the null-space rest posture of the IK
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: servo gains per joint: position kp (N m / rad), velocity kv (N m s / rad); docs/simulation.md
KP = (4500.0, 4500.0, 4500.0, 4500.0, 3000.0, 3000.0, 3000.0)
KV = (200.0, 200.0, 200.0, 200.0, 120.0, 120.0, 120.0)
#: reflected rotor inertia per joint, kg m^2
ARMATURE = 0.1

#: the tool axis (flange -> tip) when it points down at the table, world frame
TOOL_DOWN = np.array([0.0, 0.0, -1.0])

JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))
#: name prefix of the arm's elements in a task scene (``<attach ... prefix="panda/"/>``)
PREFIX = "panda/"
TOOL_GEOM = "tool"
#: the tool's contact centre (IK target): on the tool axis, `Tool.contact_offset` above the tip
TOOL_SITE = "tool_contact"


@dataclass(frozen=True)
class Tool:
    """The cylindrical end effector, coaxial with the flange (pointing down at the table).

    Its contact geometry is a sphere of the tool's radius centred `contact_offset` above the tip:
    at that height (the puck's mid-plane) its cross-section is the tool's circle, so a planar
    puck sees the cylinder's contact geometry, without the degenerate line contact of two
    parallel cylinders (whose contact point jumps between rims and tilts the normal; measured:
    +-4 cm scatter in final puck position for 1 mm changes of the push).
    """

    radius: float = 0.015  #: m
    length: float = 0.15  #: m, flange to tip
    mass: float = 0.4  #: kg
    contact_offset: float = 0.006  #: m, tip to the centre of the contact sphere

    @property
    def summary(self) -> str:
        """What the tool is, in words (the generated model's header)."""
        return (
            f"a cylindrical tool {self.length:g} m long, {2 * self.radius:g} m across, "
            f"{self.mass:g} kg"
        )

    def body_lines(self) -> list[str]:
        """The MJCF lines of the tool's body on the flange (geoms `TOOL_GEOM`, "tool_visual"
        and site `TOOL_SITE`), unindented; `model_xml` writes them inside link 7."""
        half = self.length / 2
        contact_z = self.length - self.contact_offset
        return [
            "<!-- the task's tool, coaxial with the flange -->",
            f'<body name="tool" pos="0 0 {FLANGE_D:.6f}" gravcomp="1">',
            f'  <geom name="tool_visual" type="cylinder" size="{self.radius:.4f} {half:.4f}" '
            f'pos="0 0 {half:.4f}" mass="{self.mass:.4f}" contype="0" conaffinity="0" '
            'rgba="0.2 0.3 0.8 1"/>',
            f'  <geom name="{TOOL_GEOM}" type="sphere" size="{self.radius:.4f}" '
            f'pos="0 0 {contact_z:.6f}" mass="0" contype="0" conaffinity="0" group="3" '
            'rgba="0.2 0.3 0.8 0.3"/>',
            f'  <site name="{TOOL_SITE}" pos="0 0 {contact_z:.6f}" size="0.005"/>',
            "</body>",
        ]


class FlangeTool(Protocol):
    """What `model_xml` needs of a tool: its summary and its flange body's MJCF lines (a body
    named "tool" at the flange holding a contact geom `TOOL_GEOM` and the IK site `TOOL_SITE`);
    `Tool` (the slide tasks' cylinder) and the roll tasks' block are two."""

    @property
    def summary(self) -> str: ...

    def body_lines(self) -> list[str]: ...


def _link_geom(pos_next: np.ndarray, mass: float, radius: float) -> str:
    """A capsule from this link's frame origin to the next joint's origin (sphere if coincident)."""
    common = f'contype="0" conaffinity="0" mass="{mass:.6f}" rgba="0.9 0.9 0.92 1"'
    if np.linalg.norm(pos_next) < 1e-6:
        return f'<geom type="sphere" size="{radius:.4f}" {common}/>'
    x, y, z = pos_next
    return (
        f'<geom type="capsule" size="{radius:.4f}" fromto="0 0 0 {x:.6f} {y:.6f} {z:.6f}" '
        f"{common}/>"
    )


def model_xml(tool: FlangeTool) -> str:
    """The MJCF file of the arm holding `tool` (``arms/panda.xml``, written by
    ``python -m icpi.tasks.arms.generate``): a standalone model (viewable on its own) that task
    scenes attach with ``<attach model="panda" body="link0" prefix="panda/"/>``.

    Link 0 sits at the model's origin and link i's frame is Craig frame i: Craig's transform
    from frame i-1 to frame i is Rx(alpha) Tx(a) Rz(q) Tz(d); since Rx and Tx commute, and Rz
    and Tz commute, body i sits at Tx(a) Rx(alpha) Tz(d) and its hinge is its own z axis.
    Actuators: a position servo (ctrl = q_ref, rad) then a velocity servo (ctrl = qdot_ref,
    rad/s) per joint, so the control vector is [q_ref (7), qdot_ref (7)].
    """
    radii = (0.06, 0.06, 0.055, 0.055, 0.05, 0.045, 0.04)
    offsets = []
    for a, d, alpha in DH:
        pos = np.array([a, -d * np.sin(alpha), d * np.cos(alpha)])
        quat = np.array([np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])
        offsets.append((pos, quat))
    # the geom of link i spans to the origin of frame i+1 (the flange for link 7)
    nexts = [offsets[i + 1][0] for i in range(6)] + [np.array([0.0, 0.0, FLANGE_D])]
    lines = [
        '<body name="link0">',
        f'  <geom type="cylinder" size="0.07 0.05" pos="0 0 0.05" mass="{BASE_MASS}" '
        'contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1"/>',
    ]
    for i in range(7):
        pos, quat = offsets[i]
        pad = "  " * (i + 1)
        lines += [
            f'{pad}<body name="link{i + 1}" pos="{pos[0]:.6f} {pos[1]:.6f} {pos[2]:.6f}" '
            f'quat="{quat[0]:.9f} {quat[1]:.9f} {quat[2]:.9f} {quat[3]:.9f}" gravcomp="1">',
            f'{pad}  <joint name="{JOINT_NAMES[i]}" type="hinge" axis="0 0 1" '
            f'range="{Q_LOW[i]:.4f} {Q_HIGH[i]:.4f}" armature="{ARMATURE}"/>',
            f"{pad}  " + _link_geom(nexts[i], LINK_MASS[i], radii[i]),
        ]
    pad = "  " * 8
    lines += [pad + line for line in tool.body_lines()]
    lines += ["  " * i + "</body>" for i in range(7, -1, -1)]
    actuators = [
        f'<position name="{j}_pos" joint="{j}" kp="{kp:g}" ctrlrange="{lo:.4f} {hi:.4f}"/>'
        for j, kp, lo, hi in zip(JOINT_NAMES, KP, Q_LOW, Q_HIGH, strict=True)
    ] + [
        f'<velocity name="{j}_vel" joint="{j}" kv="{kv:g}"/>'
        for j, kv in zip(JOINT_NAMES, KV, strict=True)
    ]
    body = "\n".join("    " + line for line in lines)
    actuator = "\n".join("    " + line for line in actuators)
    return (
        f"<!-- Franka Emika Panda from its modified DH parameters, holding {tool.summary}.\n"
        "     Generated by `python -m icpi.tasks.arms.generate` from icpi/tasks/arms/panda.py:\n"
        "     do not edit. -->\n"
        '<mujoco model="panda">\n'
        '  <compiler angle="radian" autolimits="true"/>\n'
        '  <option integrator="implicitfast"/>\n'
        f"  <worldbody>\n{body}\n  </worldbody>\n"
        f"  <actuator>\n{actuator}\n  </actuator>\n"
        "</mujoco>\n"
    )


def scale_gains(spec: mujoco.MjSpec, gain_scale: float, prefix: str = PREFIX) -> None:
    """Multiply every servo gain (KP, KV) of the attached arm in `spec` by `gain_scale` (a test
    hook to force an unstable simulation)."""
    for joint, kp, kv in zip(JOINT_NAMES, KP, KV, strict=True):
        pos = spec.actuator(f"{prefix}{joint}_pos")
        pos.gainprm[0] = kp * gain_scale
        pos.biasprm[1] = -kp * gain_scale
        vel = spec.actuator(f"{prefix}{joint}_vel")
        vel.gainprm[0] = kv * gain_scale
        vel.biasprm[2] = -kv * gain_scale


_EYE3, _EYE6, _EYE7 = np.eye(3), np.eye(6), np.eye(7)
_TOOL_DOWN_UNIT = TOOL_DOWN / np.linalg.norm(TOOL_DOWN)


def _inverse(matrix: np.ndarray) -> np.ndarray:
    """np.linalg.solve(matrix, I) for the IK's regularised 6 x 6 matrix (never singular): the
    same LAPACK call without the wrapper's checks, which cost more than the solve here."""
    return _SOLVE(matrix, _EYE6, signature="dd->d")


try:  # numpy's own gufunc behind np.linalg.solve; fall back to the public call if it moves
    from numpy.linalg import _umath_linalg

    _SOLVE = _umath_linalg.solve
except (ImportError, AttributeError):  # pragma: no cover

    def _SOLVE(a: np.ndarray, b: np.ndarray, signature: str) -> np.ndarray:  # noqa: N802
        return np.linalg.solve(a, b)


#: the IK keeps 1 mrad inside the joint limits
_Q_LOW_INSIDE, _Q_HIGH_INSIDE = Q_LOW + 1e-3, Q_HIGH - 1e-3


class IKError(SimulationError):
    """Inverse kinematics did not reach the target (unreachable or a joint limit in the way)."""


class ArmKinematics:
    """Tool-tip forward and inverse kinematics on a compiled model containing the arm.

    Uses MuJoCo's own kinematics of that model, so IK and simulation cannot disagree.
    """

    def __init__(self, model: mujoco.MjModel, prefix: str = PREFIX) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(prefix + TOOL_SITE).id
        #: the arm's joint names in `model`, in joint order
        self.joints = tuple(prefix + j for j in JOINT_NAMES)
        joints = [model.joint(j) for j in self.joints]
        #: qpos and dof addresses of the arm's joints, in joint order
        self.qadr = np.array([int(j.qposadr[0]) for j in joints])
        self.dadr = np.array([int(j.dofadr[0]) for j in joints])
        if not np.array_equal(self.dadr, self.dadr[0] + np.arange(7)):
            raise ValueError("the arm's joints must be consecutive dofs of the model")
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._dofs = slice(int(self.dadr[0]), int(self.dadr[0]) + 7)
        self._jac = np.empty((6, 7))
        self._err = np.empty(6)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool-tip position (world, m) and tool axis (unit vector, flange -> tip) at joints q."""
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        xmat = self.data.site_xmat[self.site].reshape(3, 3)
        return self.data.site_xpos[self.site].copy(), xmat[:, 2].copy()

    def positions(self, qs: np.ndarray) -> np.ndarray:
        """Tool-tip positions (world, m), n x 3, at each row of joints `qs` (n x 7)."""
        out = np.empty((len(qs), 3))
        qpos, xpos = self.data.qpos, self.data.site_xpos[self.site]
        for i, q in enumerate(qs):
            qpos[self.qadr] = q
            mujoco.mj_kinematics(self.model, self.data)
            out[i] = xpos
        return out

    def solve(
        self,
        target: np.ndarray,
        q_init: np.ndarray,
        *,
        q_rest: np.ndarray = Q_READY,
        axis: np.ndarray = TOOL_DOWN,
        heading: np.ndarray | None = None,
        tol: float = 1e-6,
        max_iter: int = 200,
        damping: float = 1e-4,
        null_gain: float = 0.2,
        max_step: float = 0.2,
    ) -> np.ndarray:
        """Joints putting the tool tip at `target` (world, m) with the tool along `axis`.

        Damped least squares on the 5-D task (3 position + 2 tilt; rotation about the tool axis
        is free), with a null-space pull towards `q_rest` for the 2 redundant DOF. Warm-start
        with `q_init`. Raises IKError if the residual stays above `tol` (m, and rad of tilt).

        With `heading` (a world direction normal to `axis`) the rotation about the tool axis is
        fixed too: the tool site's x axis must point along `heading` (a block tool whose face
        must face the direction of motion). The task is then 6-D, with 1 redundant DOF.

        Every slide rollout solves this 41 times, so the loop avoids Python overhead (views,
        constants built once, the centre-of-mass pass only when a Jacobian is needed) without
        changing a single floating-point operation.
        """
        m, d = self.model, self.data
        qpos, site_xpos, site_xmat = d.qpos, d.site_xpos[self.site], d.site_xmat[self.site]
        jacp, jacr, qadr, dofs, site = self._jacp, self._jacr, self.qadr, self._dofs, self.site
        jac, err = self._jac, self._err
        q = np.minimum(np.maximum(np.asarray(q_init, dtype=float), Q_LOW), Q_HIGH)
        if axis is TOOL_DOWN:
            axis = _TOOL_DOWN_UNIT
        else:
            axis = axis / np.linalg.norm(axis)
        a0, a1, a2 = axis.tolist()
        if heading is not None:
            heading = np.asarray(heading, dtype=float)
            heading = heading - (heading @ axis) * axis
            heading = heading / np.linalg.norm(heading)
            side = np.cross(axis, heading)  # the target frame's y axis
        regulariser = damping**2 * _EYE6
        err_norm = np.inf
        for _ in range(max_iter):
            qpos[qadr] = q
            mujoco.mj_kinematics(m, d)
            e_pos = target - site_xpos
            z = site_xmat[2::3]  # the tool axis: the site frame's z column
            z0, z1, z2 = z.tolist()
            # z x axis, written out (np.cross costs more than the kinematics here)
            e_rot = np.array([z1 * a2 - z2 * a1, z2 * a0 - z0 * a2, z0 * a1 - z1 * a0])
            if heading is not None:
                # the rotation vector to the target frame, to first order: (1/2) sum of
                # axis_i x target_i over the site's three axes (x = heading, z = axis)
                frame = site_xmat.reshape(3, 3)
                e_rot = 0.5 * (e_rot + np.cross(frame[:, 0], heading) + np.cross(frame[:, 1], side))
            err_norm = np.sqrt(max(e_pos @ e_pos, e_rot @ e_rot))
            if err_norm < tol:
                return q
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            jac[:3] = jacp[:, dofs]
            if heading is None:
                # tilt rows only: project the angular Jacobian onto the plane normal to the axis
                proj = _EYE3 - z[:, None] * z[None, :]
                jac[3:] = proj @ jacr[:, dofs]
            else:
                jac[3:] = jacr[:, dofs]
            err[:3] = e_pos
            err[3:] = e_rot
            jjt = jac @ jac.T + regulariser
            jpinv = jac.T @ _inverse(jjt)
            dq = jpinv @ err + (_EYE7 - jpinv @ jac) @ (null_gain * (q_rest - q))
            step = max(map(abs, dq.tolist()))
            if step > max_step:
                dq *= max_step / step
            q = np.minimum(np.maximum(q + dq, _Q_LOW_INSIDE), _Q_HIGH_INSIDE)
        raise IKError(
            f"IK did not converge to tool tip {np.round(target, 4).tolist()} m "
            f"(residual {err_norm:.2e} after {max_iter} iterations)"
        )
