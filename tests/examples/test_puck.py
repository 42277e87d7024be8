"""The MuJoCo example plugin examples/puck (written from the task template): its physics, a
small brute-force dataset, rendering and the figure's frames through the plugin path."""

from __future__ import annotations

import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import icpi.tasks  # noqa: E402
from plugin_site import EXAMPLES, example_site, icpi_command  # noqa: E402

PUCK = "icpi_puck.puck:puck-gc"


@pytest.fixture
def puck_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES / "puck"))


def test_a_push_moves_the_puck_along_its_angle_and_friction_shortens_the_slide(puck_on_path):
    task = icpi.tasks.make(PUCK)
    assert icpi.tasks.check(task, execute=False).ok
    instance = task.sample(0)
    ends = {a: instance.rollout([a, 0.3, 0.3]).states[-1] for a in (-0.3, 0.0, 0.3)}
    for angle, end in ends.items():
        assert np.arctan2(end[1], end[0]) == pytest.approx(angle, abs=0.02)
    assert ends[0.3][1] == pytest.approx(-ends[-0.3][1], abs=5e-3)  # mirror-symmetric
    slow = instance.rollout([0.0, 0.2, 2.0]).states[-1][0]  # a slow push: no slide after it
    assert slow == pytest.approx(0.2 - 0.01, abs=2e-3)  # the gap of 1 cm closes first

    def slide(friction):
        sim = task.simulation({"friction": friction, "mass": 0.1})
        full, logged = sim.push(np.array([0.0, 0.3, 0.2]))
        return full[-1, sim.puck][0]

    assert slide(0.1) > slide(0.2) > slide(0.3)


@contextmanager
def progress(label):
    yield lambda done, total: None


def test_its_goals_are_reached_by_brute_force_and_the_dataset_builds(puck_on_path, tmp_path):
    from icpi.experiments import build_task_dataset

    built = build_task_dataset(PUCK, progress=progress, instances=2, samples_per_instance=3,
                               out=tmp_path / "puck.npz")  # fmt: skip
    assert len(built.dataset) == 6
    assert built.dataset.meta["stats"]["unsolved_instances"] == 0  # theta* within 1 cm


def test_the_installed_plugin_is_checked_and_renders(tmp_path):
    site = example_site(tmp_path / "site", "puck")
    env = site.env()
    checked = subprocess.run([*icpi_command(), "tasks", "--check", "puck-gc"], env=env,
                             capture_output=True, text=True, cwd=tmp_path)  # fmt: skip
    assert checked.returncode == 0 and checked.stdout.startswith("puck-gc: ok"), checked.stdout
    out = tmp_path / "push.png"
    rendered = subprocess.run([*icpi_command(), "render", "--task", "puck-gc", "--theta",
                               "0.2,0.25,0.4", "--out", str(out), "--frames", "3", "--width",
                               "160", "--height", "120"], env=env, capture_output=True,
                              text=True, cwd=tmp_path)  # fmt: skip
    assert rendered.returncode == 0, rendered.stderr
    assert out.read_bytes()[:4] == b"\x89PNG"
