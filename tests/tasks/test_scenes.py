"""The task template's files: scene files that open as they are, and outcomes that reproduce
the shipped datasets (made on another machine) within each task's tolerance, and themselves bit
for bit in one process."""

from __future__ import annotations

from importlib import resources

import mujoco
import numpy as np
import pytest

import icpi.tasks
from icpi.data import dataset as datasets

SCENES = ["slide.xml", "rope_swing.xml"]


@pytest.mark.parametrize("name", [*SCENES, "arms/panda.xml", "arms/ur5e.xml"])
def test_every_scene_and_model_file_compiles_as_it_is(name: str) -> None:
    """What MuJoCo's viewer does with the file (`python -m mujoco.viewer --mjcf=FILE`)."""
    with resources.as_file(resources.files("icpi.tasks") / name) as path:
        model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert model.nu > 0 and np.all(np.isfinite(data.qpos))
    if name in SCENES:
        assert model.camera("overview").id >= 0


def _shipped(name: str):
    path = datasets.shipped_path(name)
    if not path.is_file():
        pytest.skip(f"no shipped dataset for {name}")
    return datasets.load(path)


SIMULATED = ["slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc"]


def _instance(task, dataset, row: int):
    """The instance of a dataset example: its seed's, or (a hindsight example, whose goal is a
    guide's outcome) one with the example's goal."""
    instance = task.sample(int(dataset.instance_seed[row]))
    if not np.array_equal(instance.goal, dataset.goal[row]):
        instance = task.instance(dataset.goal[row], seed=int(dataset.instance_seed[row]))
    return instance


@pytest.mark.numerics
@pytest.mark.parametrize("name", SIMULATED)
def test_rollouts_reproduce_the_shipped_dataset_within_the_tolerance(name: str) -> None:
    """The shipped datasets were made on another machine (an AVX-512 CPU): their outcomes
    re-roll here within the task's tolerance (docs/reproducibility.md), states included."""
    task = icpi.tasks.make(name)
    dataset = _shipped(name)
    if dataset.task_version != task.version:
        pytest.skip(f"the shipped {name} dataset is of task version {dataset.task_version!r}")
    atol = task.outcome_tolerance.atol
    assert atol > 0, f"{name} declares no outcome_tolerance"
    for row in (0, len(dataset) // 2, len(dataset) - 1):
        instance = _instance(task, dataset, row)
        rollout = instance.rollout(dataset.theta[row])
        np.testing.assert_array_equal(rollout.theta, dataset.theta[row])
        np.testing.assert_array_equal(instance.goal, dataset.goal[row])
        np.testing.assert_allclose(rollout.error, dataset.error[row], rtol=0, atol=atol)
        np.testing.assert_allclose(rollout.cost, dataset.cost[row], rtol=0, atol=atol)
        assert rollout.states.shape == dataset.states[row].shape
        np.testing.assert_allclose(rollout.states, dataset.states[row], rtol=0, atol=atol)


@pytest.mark.numerics
@pytest.mark.parametrize("name", SIMULATED)
def test_rollouts_repeat_bit_for_bit_in_one_process(name: str) -> None:
    """Two executions of a policy in this process, the second on a freshly compiled scene,
    agree bit for bit (the promise on one machine with one lock of the dependencies)."""
    task = icpi.tasks.make(name)
    dataset = _shipped(name)
    row = len(dataset) // 3
    first = _instance(task, dataset, row).rollout(dataset.theta[row])
    again = _instance(icpi.tasks.make(name), dataset, row).rollout(dataset.theta[row])
    assert again.cost == first.cost
    np.testing.assert_array_equal(again.error, first.error)
    np.testing.assert_array_equal(again.states, first.states)
