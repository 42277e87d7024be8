"""Presets name existing tasks and refuse unknown names."""

from __future__ import annotations

import pytest

from icpi.experiments import presets


def test_quickstart_is_small_and_covers_both_slide_tasks():
    quick = presets.get("quickstart")
    assert quick.resolve_tasks(["slide", "slide-gc", "fake"]) == ["slide", "slide-gc"]
    assert quick.methods is None and quick.model == "embedded"
    assert quick.instances * quick.iterations <= 50


def test_quickstart_refuses_when_a_slide_task_is_missing():
    with pytest.raises(presets.PresetError, match="slide-gc"):
        presets.get("quickstart").resolve_tasks(["slide"])


def test_paper_uses_the_simulated_tasks_that_exist():
    paper = presets.get("paper")
    assert (paper.instances, paper.iterations) == (100, 20)
    assert paper.resolve_tasks(["slide-gc", "rope-swing", "slide", "fake"]) == [
        "slide",
        "slide-gc",
        "rope-swing",
    ]
    with pytest.raises(presets.PresetError, match="needs one of"):
        paper.resolve_tasks(["fake"])


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(presets.PresetError, match="quickstart, paper"):
        presets.get("bogus")
