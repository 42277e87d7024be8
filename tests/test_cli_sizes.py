"""Sizes from the user are bounded before anything is built from them: seeds are ranges, a
count above the maximum and seeds that are training instances are refused the same way by
``--dry-run`` and by a run."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from icpi.cli import app
from icpi.experiments.plans import MAX_INSTANCES

runner = CliRunner()


def text(result) -> str:
    return " ".join(result.output.split())


def _limit_memory() -> None:
    limit = 3 * 1024**3  # 3 GiB of address space: a list of 1e9 seeds needs ~40 GiB
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


@pytest.mark.parametrize("dry", [True, False])
def test_a_billion_instances_are_refused_at_once_without_allocating(tmp_path, dry):
    args = [
        sys.executable,
        "-m",
        "icpi.cli",
        "benchmark",
        "--task",
        "slide",
        "--method",
        "random-shooting",
        "--instances",
        "1000000000",
        "--out",
        str(tmp_path / "run"),
    ]
    done = subprocess.run(args + (["--dry-run"] if dry else []), capture_output=True,
                          text=True, timeout=300, preexec_fn=_limit_memory)  # fmt: skip
    assert done.returncode == 1, done.stdout + done.stderr
    message = " ".join(done.stderr.split())
    assert message == (
        f"error: --instances 1000000000 is more than the {MAX_INSTANCES:,} held-out "
        "instances one run may hold"
    )
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("dry", [True, False])
def test_seeds_that_are_training_instances_are_refused_by_the_dry_run_as_by_the_run(tmp_path, dry):
    args = [
        "benchmark",
        "--task",
        "slide",
        "--method",
        "knn-5",
        "--first-instance",
        "999999",
        "--instances",
        "2",
        "--iterations",
        "1",
        "--out",
        str(tmp_path / "run"),
    ]
    result = runner.invoke(app, args + (["--dry-run"] if dry else []))
    assert result.exit_code == 1
    assert "evaluation seeds 1000000 of task 'slide' are training instances" in text(result)
    assert "dry run" not in text(result) and not (tmp_path / "run").exists()


def test_the_most_instances_a_dry_run_counts_without_listing_them(tmp_path):
    result = runner.invoke(app, ["benchmark", "--task", "slide", "--method", "random-shooting",
                                 "--instances", str(MAX_INSTANCES), "--dry-run"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"dry run: {MAX_INSTANCES * 11:,}".replace(",", "") in text(result).replace(",", "")
