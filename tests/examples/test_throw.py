"""The example plugin examples/throw (a pure-Python task) through the plugin path, as a user
runs it after ``pip install -e examples/throw``: listed, checked, its dataset built in worker
processes, a short benchmark in worker processes, resumed from another directory, reported
and drawn. The plugin is "installed" by its distribution metadata on the path
(`plugin_site.throw_site`): what pip writes, without a network or a build."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from plugin_site import EXAMPLES, PluginSite, icpi_command, throw_site  # noqa: E402


def icpi(site: PluginSite, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    run = subprocess.run([*icpi_command(), *args], capture_output=True, text=True, cwd=cwd,
                         env=site.env(COLUMNS="200"), timeout=600)  # fmt: skip
    assert run.returncode == 0, (args, run.stdout, run.stderr)
    assert "Traceback" not in run.stderr
    return run


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return throw_site(tmp_path_factory.mktemp("site"))


def test_the_example_is_a_complete_task():
    sys.path.insert(0, str(EXAMPLES / "throw"))
    try:
        from icpi_throw.throw import ThrowTask, flight
    finally:
        sys.path.remove(str(EXAMPLES / "throw"))
    import icpi.tasks

    report = icpi.tasks.check(ThrowTask())
    assert report.ok and not report.incomplete, report.lines()
    # without drag or wind the flight is the textbook parabola from the release height
    times, xs = flight(np.array([0.7, 10.0]), drag=0.0, wind=0.0)
    v, a, h, g = 10.0, 0.7, 1.5, 9.81
    t = (v * np.sin(a) + np.sqrt((v * np.sin(a)) ** 2 + 2 * g * h)) / g
    assert times[-1] == pytest.approx(t, abs=1e-9) and xs[-1] == pytest.approx(
        v * np.cos(a) * t, abs=1e-9)  # fmt: skip
    # a headwind and drag shorten the throw; the same seed is the same hidden physics
    task = ThrowTask()
    assert task.instance(5.0, seed=3).tau | {"goal": 0} == task.sample(3).tau | {"goal": 0}
    assert flight(np.array([0.7, 10.0]), 0.02, -3.0)[1][-1] < xs[-1]


def test_the_installed_plugin_runs_on_every_command(site, tmp_path):
    listed = icpi(site, "tasks", cwd=tmp_path).stdout
    assert "throw-gc" in listed and "throw-gc: version throw-1" in listed
    assert "from icpi-throw 0.1.0 (plugin throw)" in listed
    check = icpi(site, "tasks", "--check", "throw-gc", cwd=tmp_path).stdout
    assert check.startswith("throw-gc: ok: every required member is declared")

    data = tmp_path / "throw.npz"
    built = icpi(site, "dataset", "build", "--task", "throw-gc", "--workers", "2", "--out",
                 str(data), cwd=tmp_path).stdout  # fmt: skip
    assert "300 examples from 30 instances" in built and "in 2 worker processes" in built

    run = tmp_path / "run"
    args = ("benchmark", "--task", "throw-gc", "--dataset", str(data), "--method",
            "lin-knn-20,random-shooting", "--workers", "2", "--instances", "2",
            "--iterations", "3", "--out", str(run))  # fmt: skip
    first = icpi(site, *args, cwd=tmp_path).stdout
    assert "Lin. KNN-20" in first and "throw-gc [m]" in first
    config = json.loads((run / "config.json").read_text())
    assert config["dataset_files"] == {"throw-gc": str(data)}
    assert config["task_sources"]["throw-gc"] == {
        "kind": "entry-point", "module": "icpi_throw.throw", "distribution": "icpi-throw",
        "version": "0.1.0", "entry_point": "throw = icpi_throw.throw"}  # fmt: skip

    # an interrupted run (its last iterations lost) resumes from another directory
    results = run / "results.jsonl"
    lines = results.read_text().splitlines()
    kept = [line for line in lines if json.loads(line)["iteration"] < 2]
    results.write_text("".join(line + "\n" for line in kept))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    resumed = icpi(site, "benchmark", "--out", str(run), cwd=elsewhere).stdout
    assert f"resuming {run} with its settings" in resumed

    def outcomes(text: str) -> list[tuple]:
        return sorted((r["method"], r["instance"], r["iteration"], r["cost"])
                      for r in map(json.loads, text.splitlines()))  # fmt: skip

    assert outcomes(results.read_text()) == outcomes("\n".join(lines))

    figure = icpi(site, "figure", "qualitative", str(run), "--task", "throw-gc", "--instance",
                  "1", "--method", "lin-knn-20", cwd=elsewhere)  # fmt: skip
    assert (run / "qualitative-throw-gc-lin-knn-20-1.png").read_bytes()[:4] == b"\x89PNG"
    assert "does not record its rollouts" in figure.stderr


def test_a_module_on_the_path_runs_as_module_colon_name_in_worker_processes(tmp_path):
    bare = PluginSite(tmp_path / "nothing-installed")
    bare.paths = [EXAMPLES / "throw"]  # the module importable, no distribution installed
    run = tmp_path / "run"
    icpi(bare, "benchmark", "--task", "icpi_throw.throw:throw-gc", "--method", "random-shooting",
         "--workers", "2", "--instances", "2", "--iterations", "2", "--out", str(run),
         cwd=tmp_path)  # fmt: skip
    config = json.loads((run / "config.json").read_text())
    assert config["tasks"] == ["throw-gc"]
    assert config["task_sources"]["throw-gc"]["kind"] == "module"
    assert len((run / "results.jsonl").read_text().splitlines()) == 2 * 3


def test_the_example_passes_gymnasiums_env_checker(monkeypatch):
    import warnings

    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import icpi.tasks
    from icpi.tasks.gym import register_envs

    monkeypatch.syspath_prepend(str(EXAMPLES / "throw"))
    icpi.tasks.make("icpi_throw.throw:throw-gc")
    try:
        assert register_envs()["throw-gc"] == "icpi/ThrowGC-v1"
        env = gymnasium.make("icpi/ThrowGC-v1")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the advice to normalise the action box
            check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=0)
        assert obs.shape == (1,) and info["theta_0_rollout"]["states"].shape[1] == 1
    finally:
        gymnasium.registry.pop("icpi/ThrowGC-v1", None)


def test_the_real_template_collects_and_improves_through_its_simulated_executor(site, tmp_path):
    """throw-gc-real (a RealTask: 1-D state in metres) on every real-system command, its
    executor the example's simulation, every call journalled by icpi (intent, then outcome)."""
    from icpi.data import load

    executor = f"{sys.executable} -m icpi_throw.executor_sim --drag 0.01 --wind -1"
    assert "throw-gc-real: version throw-real-1" in icpi(site, "tasks", cwd=tmp_path).stdout
    check = icpi(site, "tasks", "--check", "throw-gc-real", cwd=tmp_path).stdout
    assert check.startswith("throw-gc-real: ok: every required member is declared")

    collected = icpi(site, "dataset", "collect", "--task", "throw-gc-real", "--executor",
                     executor, "--guides", "2", "--alternatives", "2", "--out", "real.npz",
                     cwd=tmp_path).stdout  # fmt: skip
    assert "2 guides x 2 alternatives = 6 executions" in collected
    assert "4 examples (6 executed now, 0 from the journal)" in collected
    journal = [json.loads(line) for line in (tmp_path / "real.npz.journal.jsonl").open()]
    kinds = [e["kind"] for e in journal]
    assert kinds == ["header"] + ["intent", "guide"] + ["intent", "alternative"] * 2 + [
        "intent", "guide"] + ["intent", "alternative"] * 2  # fmt: skip
    data = load(tmp_path / "real.npz")
    assert len(data) == 4 and all(np.asarray(s).shape[1] == 1 for s in data.states)
    for i in range(4):  # each alternative's error towards its guide's landing point
        assert data.error[i][0] == pytest.approx(data.states[i][-1][0] - data.goal[i][0])

    args = ("improve", "--task", "throw-gc-real", "--executor", executor, "--goal", "7.5",
            "--method", "knn-5", "--dataset", "real.npz", "--iterations", "2", "--out",
            "live")  # fmt: skip
    live = icpi(site, *args, cwd=tmp_path).stdout
    assert "iteration  0: theta (0.6000 rad, 8.0000 m/s)  state (" in live
    results, calls = tmp_path / "live" / "results.jsonl", tmp_path / "live" / "executions.jsonl"
    records = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["goal"] for r in records] == [[7.5]] * 3
    assert all(len(r["states"][0]) == 1 and r["cost"] == abs(r["error"][0]) for r in records)
    journalled = calls.read_text()
    assert [json.loads(line)["event"] for line in journalled.splitlines()] == [
        "intent", "outcome"] * 3  # fmt: skip
    # icpi stopped after the last outcome was journalled, before its record was written: the
    # resume writes that record from the journal and executes nothing
    results.write_text("".join(line + "\n" for line in results.read_text().splitlines()[:2]))
    resumed = icpi(site, *args, cwd=tmp_path).stdout
    assert "resuming: 2 iteration(s) recorded" in resumed
    again = [json.loads(line) for line in results.read_text().splitlines()]

    def outcome(record: dict) -> dict:  # a record but its timing fields
        return {k: v for k, v in record.items() if k not in ("time", "rollout_s")}

    assert list(map(outcome, again)) == list(map(outcome, records))
    assert calls.read_text() == journalled
    # the figure of a real system's episode: its recorded states, nothing executed again
    figure = icpi(site, "figure", "qualitative", "live", "--task", "throw-gc-real", "--instance",
                  "0", "--method", "knn-5", cwd=tmp_path)  # fmt: skip
    assert "is a real system: the figure shows its recorded states" in figure.stderr
    drawn = tmp_path / "live" / "qualitative-throw-gc-real-knn-5-0.png"
    assert drawn.read_bytes()[:4] == b"\x89PNG"
    assert calls.read_text() == journalled
