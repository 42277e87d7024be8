"""Physics and interface checks of the rope-swing tasks (paper Sec. 3.1.3-3.1.4).

Kinematics is checked against forward kinematics written here from UR's published DH numbers
(not the package's), the trajectory against the trapezoid's closed form, the rope against
inextensibility and planarity, the integration against a halved timestep.
"""

from __future__ import annotations

import numpy as np
import pytest

from icpi.tasks.base import TRAINING_SEED_START, SimulationError, TaskError
from icpi.tasks.rope_swing import (
    ACCELERATION,
    GC_ROD_LENGTH,
    GC_ROPE_LENGTH,
    HELD_OUT_GOALS,
    POLICY_SPACE,
    REACHABLE_GOALS,
    ROD_RANGE,
    ROPE_RANGE,
    START_POSE,
    SWING_GOAL,
    TRAINING_GOALS,
    RopeSwingGoalTask,
    RopeSwingSim,
    RopeSwingTask,
    closest_approach,
    commanded_path,
    reachable_goals,
    split_goals,
)
from solutions import nearest_solutions

# a fast, large swing (top speed, large elbow and wrist offsets) and a slow, small one
FAST = np.array([3.14, -np.pi, -2.0])
SLOW = np.array([1.2, -1.2, 0.8])
MID = 0.5 * (POLICY_SPACE.low + POLICY_SPACE.high)


@pytest.fixture(scope="module")
def gc_sim() -> RopeSwingSim:
    return RopeSwingSim(GC_ROD_LENGTH, GC_ROPE_LENGTH)


@pytest.fixture(scope="module")
def fast_swing(gc_sim):
    return gc_sim.swing(FAST)


# --- the commanded move-j -------------------------------------------------------------------


def test_movej_is_a_synchronised_trapezoid():
    theta = np.array([2.0, -2.5, 1.0])
    dt = 1e-4
    t = np.arange(0.0, 3.0, dt)
    q, qdot = commanded_path(theta, t)
    # untouched joints hold the start pose
    for j in (0, 1, 4, 5):
        assert np.all(q[:, j] == START_POSE[j]) and np.all(qdot[:, j] == 0.0)
    # endpoints exact, the leading joint (elbow, |2.5| > |1.0|) peaks at the requested speed
    assert np.allclose(q[-1, 2:4], START_POSE[2:4] + theta[1:], atol=1e-12)
    assert np.max(np.abs(qdot[:, 2])) == pytest.approx(2.0, rel=1e-9)
    # and accelerates at 10 rad/s^2; the other joint is scaled to finish at the same time
    qddot = np.diff(qdot[:, 2]) / dt
    assert np.max(np.abs(qddot)) == pytest.approx(ACCELERATION, rel=1e-6)
    moving = np.abs(qdot[:, 2]) > 0
    assert np.array_equal(moving, np.abs(qdot[:, 3]) > 0)
    assert np.allclose(qdot[:, 3], qdot[:, 2] * theta[2] / theta[1])
    # duration of a trapezoid: distance / speed + speed / acceleration
    assert t[moving][-1] == pytest.approx(2.5 / 2.0 + 2.0 / ACCELERATION, abs=2 * dt)
    # velocity is the derivative of position
    assert np.allclose(np.gradient(q[:, 2], dt)[1:-1], qdot[1:-1, 2], atol=2 * ACCELERATION * dt)


def test_movej_short_move_is_triangular():
    from icpi.tasks.arms.ur5e import movej_profile

    q0, q1 = np.zeros(6), np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    t = np.linspace(0.0, 1.0, 10001)
    q, qdot, duration = movej_profile(q0, q1, 3.0, 10.0, t)
    assert np.max(qdot[:, 2]) == pytest.approx(np.sqrt(10.0 * 0.1), rel=1e-6)
    assert duration == pytest.approx(2 * np.sqrt(0.1 / 10.0))
    assert q[-1, 2] == pytest.approx(0.1)


# --- kinematics against UR's published DH ----------------------------------------------------

# UR5e standard DH, written out independently of icpi.tasks.arms.ur5e
_D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
_A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def _rod_tip_fk(q: np.ndarray, rod_length: float) -> np.ndarray:
    """World position of the rod tip: base turned +90 deg about z, rod along the flange z."""
    pose = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    for th, d, a, al in zip(q, _D, _A, _ALPHA, strict=True):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        pose = pose @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
    return (pose @ np.array([0.0, 0.0, rod_length, 1.0]))[:3]


def test_rod_tip_follows_forward_kinematics_of_the_commanded_path(gc_sim, fast_swing):
    rod = GC_ROD_LENGTH
    expected = np.array([_rod_tip_fk(q, rod) for q in fast_swing.q_ref])
    err = np.linalg.norm(fast_swing.rod_tip - expected, axis=1)
    # servo lag during the 10 rad/s^2 move; at rest (start, and long after the move) it is exact
    assert err.max() < 5e-3, err.max()
    assert err[0] < 1e-4 and err[-1] < 1e-3, (err[0], err[-1])
    # the rod really moved (a frozen arm would pass the rest checks)
    assert np.ptp(expected[:, 1]) > 0.5 and np.ptp(expected[:, 2]) > 0.5
    # the swing plane is the world Y-Z plane
    assert np.ptp(expected[:, 0]) < 1e-9


def test_rope_hangs_straight_down_at_rest(fast_swing):
    anchor, tip = fast_swing.rod_tip[0], fast_swing.tip[0]
    assert np.allclose(tip - anchor, [0.0, 0.0, -GC_ROPE_LENGTH], atol=1e-6)


# --- the rope -----------------------------------------------------------------------------


def test_rope_does_not_stretch(fast_swing):
    length = fast_swing.rope_length
    change = np.max(np.abs(length - GC_ROPE_LENGTH)) / GC_ROPE_LENGTH
    assert change < 0.01, change
    # the tip swings far from its rest position (so the check is not vacuous)
    assert np.ptp(fast_swing.tip[:, 2]) > 1.0


@pytest.mark.parametrize("theta", [FAST, SLOW, POLICY_SPACE.low, POLICY_SPACE.high])
def test_swing_stays_in_the_plane(gc_sim, theta):
    swing = gc_sim.swing(theta)
    assert swing.out_of_plane < 0.01, swing.out_of_plane


def test_halving_the_timestep_keeps_the_cost():
    task = RopeSwingGoalTask()
    for seed in (0, 1):
        inst = task.sample(seed)
        coarse = RopeSwingSim(GC_ROD_LENGTH, GC_ROPE_LENGTH)
        fine = RopeSwingSim(GC_ROD_LENGTH, GC_ROPE_LENGTH, timestep=TIMESTEP_HALF)
        for theta in (MID, FAST):
            s1, s2 = coarse.swing(theta), fine.swing(theta)
            c1 = closest_approach(s1.states, s1.times, inst.goal)[0]
            c2 = closest_approach(s2.states, s2.times, inst.goal)[0]
            assert abs(c1 - c2) < max(0.05 * c1, 0.002), (seed, theta, c1, c2)


TIMESTEP_HALF = 0.0005


def test_cost_is_smooth_in_rod_length():
    goal = SWING_GOAL
    rods = np.linspace(0.40, 0.60, 11)  # 2 cm steps
    costs = []
    for rod in rods:
        swing = RopeSwingSim(rod, 1.0).swing(MID)
        costs.append(closest_approach(swing.states, swing.times, goal)[0])
    costs = np.array(costs)
    step = rods[1] - rods[0]
    # Lipschitz: a 2 cm longer rod moves the tip path by a few cm, not by a jump
    assert np.max(np.abs(np.diff(costs))) < 4 * step, costs
    # and no kinks or sawtooth: each value lies near the mean of its neighbours
    curvature = np.abs(costs[1:-1] - 0.5 * (costs[:-2] + costs[2:]))
    assert np.max(curvature) < 0.5 * step, costs
    # the cost depends on the hidden rod length (else the task would not need adapting)
    assert np.ptp(costs) > 0.05


# --- interface --------------------------------------------------------------------------


def test_rollouts_are_bitwise_deterministic():
    task = RopeSwingTask()
    a = task.sample(3).rollout(FAST)
    b = RopeSwingTask().sample(3).rollout(FAST)  # fresh task, fresh compile
    assert np.array_equal(a.states, b.states)
    assert a.cost == b.cost and np.array_equal(a.error, b.error)


def test_rollout_reports_cost_and_error_at_closest_approach():
    inst = RopeSwingTask().sample(0)
    result = inst.rollout(MID)
    assert result.states.shape == (401, 2) and result.times[-1] == pytest.approx(4.0)
    assert np.all(np.diff(result.times) == pytest.approx(0.01))
    # cost (Eq. 3) is the distance at t*, error is s_t* - tau_g (Sec. 4.2)
    assert np.linalg.norm(result.error) == pytest.approx(result.cost)
    assert result.cost <= np.min(np.linalg.norm(result.states - inst.goal, axis=1)) + 1e-12
    assert 0.0 <= result.info["t_star"] <= 4.0


def test_closest_approach_interpolates_between_samples():
    states = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    times = np.array([0.0, 0.01, 0.02])
    cost, t_star, point = closest_approach(states, times, np.array([0.25, 0.1]))
    assert cost == pytest.approx(0.1) and t_star == pytest.approx(0.0025)
    assert np.allclose(point, [0.25, 0.0])


def test_out_of_bounds_policy_is_clipped_and_recorded():
    inst = RopeSwingGoalTask().sample(0)
    result = inst.rollout([5.0, -1.0, 0.0])
    assert result.clipped
    assert np.allclose(result.theta, [3.14, -np.pi / 3, 0.0])
    assert np.allclose(result.requested_theta, [5.0, -1.0, 0.0])
    assert not inst.rollout(MID).clipped


@pytest.mark.parametrize("bad", [[np.nan, -2.0, 0.0], [2.0, np.inf, 0.0], [2.0, -2.0], "fast"])
def test_bad_policy_is_refused(bad):
    with pytest.raises(TaskError, match="theta"):
        RopeSwingGoalTask().sample(0).rollout(bad)


def test_mujoco_warning_fails_the_rollout():
    # an undamped rope at 10 ms steps: the light links' bending springs blow up explicitly
    sim = RopeSwingSim(0.48, 1.0, timestep=0.01)
    for i in range(25):
        sim.model.dof_damping[sim.model.joint(f"ur5e/rope{i}").dofadr[0] + np.arange(3)] = 0.0
    with pytest.raises(SimulationError, match="mjWARN_BADQACC"):
        sim.swing(FAST)


def test_bad_lengths_are_refused_before_anything_compiles():
    with pytest.raises(TaskError, match="rope_length"):
        RopeSwingSim(0.48, -1.0)
    with pytest.raises(TaskError, match="rod_length"):
        RopeSwingTask().instance(float("nan"), 1.0)
    with pytest.raises(TaskError, match="goal"):
        RopeSwingGoalTask().instance([0.5, np.inf])


def test_reachable_goals_keeps_cells_that_several_swings_pass():
    # three swings along z = 0.05 from y = 0 to 0.3 (sampled coarsely), one along z = 0.35
    line = np.column_stack([np.linspace(0.0, 0.3, 4), np.full(4, 0.05)])
    other = np.column_stack([np.linspace(0.0, 0.3, 4), np.full(4, 0.35)])
    goals = reachable_goals(
        [line, line, line, other], cell=0.1, min_fraction=0.75, max_fraction=1.0
    )
    assert np.allclose(goals, [[0.05, 0.05], [0.15, 0.05], [0.25, 0.05]])
    # a cell passed by every swing is trivial and dropped
    assert len(reachable_goals([line] * 3, cell=0.1, min_fraction=0.75, max_fraction=0.5)) == 0


# --- sampling ------------------------------------------------------------------------------


def test_rope_swing_samples_hidden_lengths_in_range_by_seed():
    task = RopeSwingTask()
    draws = [task.sample(s) for s in range(50)]
    rods = np.array([d.tau["rod_length"] for d in draws])
    ropes = np.array([d.tau["rope_length"] for d in draws])
    assert np.all((rods >= ROD_RANGE[0]) & (rods <= ROD_RANGE[1]))
    assert np.all((ropes >= ROPE_RANGE[0]) & (ropes <= ROPE_RANGE[1]))
    assert len(set(rods.tolist())) == 50
    assert task.sample(7).tau == RopeSwingTask().sample(7).tau
    assert all(np.array_equal(d.goal, SWING_GOAL) for d in draws)
    assert not task.goal_conditioned
    with pytest.raises(TaskError, match="seed"):
        task.sample(-1)


def test_rope_swing_gc_samples_held_out_and_training_goals_from_disjoint_cells():
    task = RopeSwingGoalTask()
    held = {tuple(task.sample(s).goal) for s in range(1000)}
    trained = {tuple(task.sample(TRAINING_SEED_START + s).goal) for s in range(1000)}
    assert held == set(HELD_OUT_GOALS) and trained == set(TRAINING_GOALS)
    assert not held & trained
    assert set(HELD_OUT_GOALS) | set(TRAINING_GOALS) == {tuple(g) for g in REACHABLE_GOALS}
    assert len({tuple(task.sample(s).goal) for s in range(40)}) > 20
    assert np.array_equal(task.sample(5).goal, RopeSwingGoalTask().sample(5).goal)
    assert task.goal_conditioned
    inst = task.sample(0)
    assert inst.tau["rod_length"] == 0.48 and inst.tau["rope_length"] == GC_ROPE_LENGTH


def test_the_goal_split_is_a_checkerboard_and_every_held_out_cell_has_a_training_neighbour():
    trained, held = split_goals(np.array(REACHABLE_GOALS))
    assert (trained, held) == (TRAINING_GOALS, HELD_OUT_GOALS)
    assert (len(trained), len(held)) == (62, 59)
    steps = [(0.1, 0.0), (-0.1, 0.0), (0.0, 0.1), (0.0, -0.1)]

    def near(cell, cells):
        return [c for c in cells if np.hypot(c[0] - cell[0], c[1] - cell[1]) < 0.15]

    for cell in held:
        # no side-by-side held-out cells: the 4 neighbours of a held-out cell are training cells
        # or outside the region
        assert all((round(cell[0] + dy, 6), round(cell[1] + dz, 6)) not in held for dy, dz in steps)
    with_neighbour = sum(bool(near(cell, trained)) for cell in held)
    assert with_neighbour >= 0.95 * len(held), with_neighbour


# --- solvability (brute force from icpi.data.search) ---------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("task_cls", [RopeSwingTask, RopeSwingGoalTask])
def test_ten_sampled_instances_are_solvable(task_cls):
    from icpi.data.search import brute_force

    task = task_cls()
    instances = [task.sample(seed) for seed in range(10)]
    # the search starts from the solutions of the most similar training instances
    # (tests/solutions.py; from scratch the ten rope-swing instances took 450 rollouts of a
    # third of a second each, from there 52)
    found = [
        brute_force(inst, tol=0.01, starts=nearest_solutions(task, inst)) for inst in instances
    ]
    assert all(r.cost < 0.01 for r in found), [round(r.cost, 4) for r in found]
    if task_cls is RopeSwingTask:
        # the hidden lengths matter: instance 0's solution misses most of the other instances
        theta_0_star = found[0].theta
        misses = [inst.rollout(theta_0_star).cost > 0.02 for inst in instances[1:]]
        assert sum(misses) >= 5, misses
