"""A Universal Robots UR5e arm built from its published kinematics, and its joint-space moves.

The paper's rope-swing tasks (Sec. 3.1.3-3.1.4) follow Chi et al.'s IRP (RSS 2022): a UR5e
holds a rod with a rope hanging from its tip. No UR5e model can be downloaded here, so the arm
is generated as MJCF (`arms/ur5e.xml`, written by `python -m icpi.tasks.arms.generate` with
`model_xml`) from Universal Robots' standard Denavit-Hartenberg parameters and published link
masses and centres of mass. Link inertias are those of solid cylinders with those masses
(UR publishes none that we can cite with confidence, and IRP set them to 0.1 kg m^2): the arm is
stiffly servoed, so its own inertia barely shows in the rope's motion.

Kinematic tree: body ``link{k}`` (k = 1..6) sits in DH frame k-1 and turns about its local z
(joint k); its child sits at ``(a_k, 0, d_k)`` rotated by ``Rx(alpha_k)``, which is exactly the
standard DH transform ``Rz(q_k) Tz(d_k) Tx(a_k) Rx(alpha_k)``. Joint angles are UR controller
angles (the DH zero is the controller zero), so IRP's start pose can be used as published.

No arm geom collides (contype = conaffinity = 0; docs/simulation.md). Joints are driven by
a position servo plus a velocity servo per joint (velocity feed-forward; see `model_xml`),
with armature and gravity compensation, never by overwriting qpos/qvel: the rope hangs off the
arm, and overwriting the arm's state swung it 0.31 m out of plane in a prototype
(docs/simulation.md).
"""

from __future__ import annotations

import numpy as np

#: standard DH per joint k = 1..6: d_k (m), a_k (m), alpha_k (rad); Universal Robots, UR5e
DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
DH_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
#: published link masses, kg (links 1..6; Universal Robots' "parameters for calculations of
#: kinematics and dynamics")
LINK_MASS = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
#: published centres of mass, m, each in its link's DH frame k (same source)
LINK_COM = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)
#: radius of each link's primitive geom and inertia cylinder, m (visual scale of the UR5e)
LINK_RADIUS = (0.06, 0.054, 0.045, 0.04, 0.04, 0.032)

JOINT_NAMES = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)
#: name of the body at the tool flange (DH frame 6); tools are attached inside it
FLANGE_BODY = "flange"
#: name prefix of the arm's elements in a task scene (``<attach ... prefix="ur5e/"/>``)
PREFIX = "ur5e/"

#: servo gains per joint: position kp (N m / rad), velocity kv (N m s / rad), and reflected
#: rotor inertia (armature, kg m^2). The moving joints (shoulder lift, elbow, wrist 1) are
#: stiffer than the 3000-5000 of docs/simulation.md (IRP: kp 3000): at 10 rad/s^2 with a rope
#: pulling, kp 5000 lagged 3e-3 rad; these track to ~1e-3 rad. The joints that hold still
#: during a swing (base, wrist 2, wrist 3) are held much stiffer, with heavier armature for
#: stability at 1 ms: the swing plane is 0.133 m (d4) off the base axis, so the arm's own
#: acceleration and the rope's pull twist the base by a few N m, and with kp 2e4 the ~1e-4 m
#: out-of-plane wobble of the rod tip seeded the rope's out-of-plane mode (up to 9 cm of tip
#: drift); held stiffly, the wobble is ~3e-6 m and the worst drift seen 1.5 mm.
KP = (1.0e6, 2.0e4, 2.0e4, 8.0e3, 1.0e5, 1.0e5)
KV = (6000.0, 400.0, 400.0, 200.0, 900.0, 900.0)
ARMATURE = (10.0, 0.5, 0.3, 0.1, 2.0, 2.0)


def dh_transform(q: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH transform Rz(q) Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix (m, rad)."""
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [cq, -sq * ca, sq * sa, a * cq],
            [sq, cq * ca, -cq * sa, a * sq],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def flange_pose(q: np.ndarray) -> np.ndarray:
    """Pose of the tool flange (DH frame 6) in the arm's base frame (4x4), for joints q (rad)."""
    pose = np.eye(4)
    for k in range(6):
        pose = pose @ dh_transform(float(q[k]), DH_D[k], DH_A[k], DH_ALPHA[k])
    return pose


def _fmt(values: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _rx_quat(alpha: float) -> tuple[float, float, float, float]:
    return (float(np.cos(alpha / 2)), float(np.sin(alpha / 2)), 0.0, 0.0)


def _rx(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Principal inertia of a solid cylinder along local x: (I_axis, I_perp, I_perp), kg m^2."""
    i_axis = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    return np.array([i_axis, i_perp, i_perp])


def _link_lines(k: int) -> list[str]:
    """Joint, inertial and geom of link k+1 (0-based k), which sits in DH frame k; its child
    (the next link, or the flange) sits at (a, 0, d) rotated by Rx(alpha)."""
    d, a, alpha = DH_D[k], DH_A[k], DH_ALPHA[k]
    child_pos = np.array([a, 0.0, d])
    com = child_pos + _rx(alpha) @ np.array(LINK_COM[k])
    radius = LINK_RADIUS[k]
    # inertia of a cylinder spanning the link, axis along the link's longest extent
    length = max(abs(a), abs(d), 2 * radius)
    principal = _cylinder_inertia(LINK_MASS[k], radius, length)
    if abs(a) >= abs(d):
        inertia = principal  # link along local x
    else:
        inertia = principal[[1, 2, 0]]  # link along local z
    if np.linalg.norm(child_pos) > 1e-9:
        geom = (
            f'<geom type="capsule" size="{radius:.4f}" fromto="0 0 0 {_fmt(child_pos)}" '
            f'contype="0" conaffinity="0" mass="0" rgba="0.7 0.75 0.8 1"/>'
        )
    else:
        geom = (
            f'<geom type="sphere" size="{radius:.4f}" contype="0" conaffinity="0" mass="0" '
            f'rgba="0.7 0.75 0.8 1"/>'
        )
    return [
        f'<joint name="{JOINT_NAMES[k]}" type="hinge" axis="0 0 1" armature="{ARMATURE[k]}" '
        f'damping="{KV[k]}"/>',
        f'<inertial pos="{_fmt(com)}" mass="{LINK_MASS[k]}" diaginertia="{_fmt(inertia)}"/>',
        geom,
    ]


def model_xml(tool_lines: list[str], tool_summary: str) -> str:
    """The MJCF file of the arm with `tool_lines` (MJCF lines, one element or tag per line)
    inside its flange body (DH frame 6), for ``python -m icpi.tasks.arms.generate``: a standalone
    model (viewable on its own) that task scenes attach with
    ``<attach model="ur5e" body="base" prefix="ur5e/"/>``, placing the base where they want.

    Bodies in `tool_lines` are not gravity-compensated unless they say so.

    Actuators: a position servo and a feed-forward motor per joint, so the control vector is
    [q_ref (6) rad, feed-forward torque (6) N m]. The servo law is tau = kp (q_ref - q) +
    kv (qdot_ref - qdot). Its damping part -kv qdot is the joints' `damping` (integrated
    implicitly by MuJoCo's Euler integrator, so stiff gains stay stable at 1 ms) and kv qdot_ref
    is the feed-forward torque, precomputed with q_ref (`servo_controls`). This is the law of a
    velocity actuator without needing the `implicitfast` integrator (which also differentiates
    fluid drag, 11x slower for the rope).
    """
    lines = [
        '<body name="base">',
        '  <geom type="cylinder" size="0.075 0.04" pos="0 0 0.04" contype="0" conaffinity="0" '
        'mass="0" rgba="0.3 0.3 0.35 1"/>',
    ]
    for k in range(6):
        pad = "  " * (k + 1)
        placement = (
            ""
            if k == 0
            else f'pos="{_fmt((DH_A[k - 1], 0.0, DH_D[k - 1]))}" '
            f'quat="{_fmt(_rx_quat(DH_ALPHA[k - 1]))}" '
        )
        lines.append(f'{pad}<body name="link{k + 1}" {placement}gravcomp="1">')
        lines += [f"{pad}  {line}" for line in _link_lines(k)]
    pad = "  " * 7
    lines.append(
        f'{pad}<body name="{FLANGE_BODY}" pos="{_fmt((DH_A[5], 0.0, DH_D[5]))}" '
        f'quat="{_fmt(_rx_quat(DH_ALPHA[5]))}" gravcomp="1">'
    )
    lines.append(f"{pad}  <!-- the task's tool -->")
    lines += [f"{pad}  {line}" for line in tool_lines]
    lines += ["  " * i + "</body>" for i in range(7, -1, -1)]
    actuators = [
        f'<position name="{n}_pos" joint="{n}" kp="{kp}"/>'
        for n, kp in zip(JOINT_NAMES, KP, strict=True)
    ] + [f'<motor name="{n}_ff" joint="{n}"/>' for n in JOINT_NAMES]
    body = "\n".join("    " + line for line in lines)
    actuator = "\n".join("    " + line for line in actuators)
    return (
        f"<!-- Universal Robots UR5e from its standard DH parameters, holding {tool_summary}.\n"
        "     Generated by `python -m icpi.tasks.arms.generate` from icpi/tasks/arms/ur5e.py:\n"
        "     do not edit. -->\n"
        '<mujoco model="ur5e">\n'
        '  <compiler angle="radian"/>\n'
        '  <option integrator="Euler"/>\n'
        f"  <worldbody>\n{body}\n  </worldbody>\n"
        f"  <actuator>\n{actuator}\n  </actuator>\n"
        "</mujoco>\n"
    )


def servo_controls(q_ref: np.ndarray, qdot_ref: np.ndarray) -> np.ndarray:
    """Controls (n x 12) for `model_xml`'s actuators from a joint path q_ref (rad), qdot_ref
    (rad/s): [q_ref, KV * qdot_ref]."""
    return np.hstack([np.asarray(q_ref, float), np.asarray(qdot_ref, float) * np.asarray(KV)])


def movej_profile(
    q_start: np.ndarray,
    q_end: np.ndarray,
    speed: float,
    acceleration: float,
    times: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, float]:
    """A synchronised UR-style move-j with a trapezoidal velocity profile, sampled at `times`.

    The leading joint (largest |q_end - q_start|) accelerates at `acceleration` (rad/s^2) to
    `speed` (rad/s), cruises and decelerates; the others follow the same normalised profile
    scaled to their own distance, so all joints start and finish together (IRP's move-j). If
    the leading distance is too short to reach `speed`, the profile is triangular.
    Before t = 0 and after the end the reference holds still.

    Returns (q (len(times) x 6) rad, qdot (len(times) x 6) rad/s, duration s).
    """
    if speed <= 0 or acceleration <= 0:
        raise ValueError(f"speed and acceleration must be positive, got {speed}, {acceleration}")
    q_start = np.asarray(q_start, dtype=float)
    delta = np.asarray(q_end, dtype=float) - q_start
    distance = float(np.max(np.abs(delta)))
    t = np.asarray(times, dtype=float)
    if distance == 0.0:
        n = t.size
        return np.tile(q_start, (n, 1)), np.zeros((n, q_start.size)), 0.0
    peak = min(speed, float(np.sqrt(acceleration * distance)))
    t_acc = peak / acceleration
    duration = distance / peak + t_acc
    tc = np.clip(t, 0.0, duration)
    # distance travelled by the leading joint (m is rad here) and its speed
    s = np.where(
        tc < t_acc,
        0.5 * acceleration * tc**2,
        np.where(
            tc <= duration - t_acc,
            0.5 * acceleration * t_acc**2 + peak * (tc - t_acc),
            distance - 0.5 * acceleration * (duration - tc) ** 2,
        ),
    )
    sdot = np.where(
        tc < t_acc,
        acceleration * tc,
        np.where(tc <= duration - t_acc, peak, acceleration * (duration - tc)),
    )
    sdot = np.where((t < 0) | (t > duration), 0.0, sdot)
    unit = delta / distance
    return q_start + np.outer(s, unit), np.outer(sdot, unit), duration
