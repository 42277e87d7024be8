"""The task template's files: scene files that open as they are, and outcomes that reproduce
the shipped datasets bit for bit."""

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


@pytest.mark.parametrize("name", ["slide", "slide-gc", "rope-swing", "rope-swing-gc"])
def test_rollouts_reproduce_the_shipped_dataset_bit_for_bit(name: str) -> None:
    task = icpi.tasks.make(name)
    dataset = _shipped(name)
    if dataset.task_version != task.version:
        pytest.skip(f"the shipped {name} dataset is of task version {dataset.task_version!r}")
    for row in (0, len(dataset) // 2, len(dataset) - 1):
        instance = task.sample(int(dataset.instance_seed[row]))
        rollout = instance.rollout(dataset.theta[row])
        np.testing.assert_array_equal(rollout.error, dataset.error[row])
        assert rollout.cost == dataset.cost[row]
        np.testing.assert_array_equal(instance.goal, dataset.goal[row])
