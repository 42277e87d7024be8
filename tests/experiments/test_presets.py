"""Presets: their tasks, their methods by registry tag, and refusals of what is missing."""

from __future__ import annotations

import pytest
from experiment_fakes import FakeTask
from report_fakes import register_specs

import icpi.methods
import icpi.methods.registry
from icpi.experiments import presets

SIMULATED = ["slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc"]


def test_quickstart_is_small_and_covers_both_slide_tasks():
    quick = presets.get("quickstart")
    assert quick.resolve_tasks() == ["slide", "slide-gc"]
    assert quick.model == "embedded" and quick.method_tag == "quickstart"
    assert quick.instances * quick.iterations <= 50


def test_paper_runs_the_simulated_paper_tasks_in_the_papers_order():
    paper = presets.get("paper")
    assert (paper.instances, paper.iterations) == (100, 20)
    assert paper.resolve_tasks() == SIMULATED  # not roll-gc-real: it runs on hardware


def test_a_task_registered_with_the_tags_joins_the_preset(monkeypatch):
    import icpi.tasks

    icpi.tasks.names()  # the built-in tasks first
    spec = icpi.tasks.TaskSpec("mine", FakeTask, frozenset({"paper", "simulated"}))
    monkeypatch.setitem(icpi.tasks.registry._REGISTRY, "mine", spec)
    assert presets.get("paper").resolve_tasks() == [*SIMULATED, "mine"]
    assert presets.get("quickstart").resolve_tasks() == ["slide", "slide-gc"]


def test_a_tag_without_tasks_is_refused(monkeypatch):
    import icpi.tasks

    monkeypatch.setattr(icpi.tasks, "names", lambda *tags: [] if tags else ["slide"])
    with pytest.raises(presets.PresetError, match="tagged 'quickstart'.*registered: slide"):
        presets.get("quickstart").resolve_tasks()


def test_presets_select_methods_by_registry_tag(monkeypatch):
    assert presets.get("paper").resolve_methods() == icpi.methods.names("paper")
    assert "icpi" in presets.get("quickstart").resolve_methods()
    assert presets.get("ablations").resolve_methods() == icpi.methods.names("ablation")
    # a method registered with a tag joins the preset of that tag, in table order
    register_specs(monkeypatch, ("mine", "Mine", "baseline", None), tags=("paper",))
    chosen = presets.get("paper").resolve_methods()
    assert "mine" in chosen and chosen.index("mine") < chosen.index("icpi")


def test_a_tag_without_methods_is_refused(monkeypatch):
    monkeypatch.setattr(icpi.methods, "names", lambda tag=None: [] if tag else ["x"])
    with pytest.raises(presets.PresetError, match="tagged 'ablation'"):
        presets.get("ablations").resolve_methods()


def test_ablations_follow_table_2():
    ablations = presets.get("ablations")
    assert (ablations.instances, ablations.iterations) == (100, 20)
    assert ablations.resolve_tasks() == SIMULATED
    assert ablations.models == ("embedded",)


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(presets.PresetError, match="quickstart, paper, ablations"):
        presets.get("bogus")


@pytest.mark.parametrize("name", ["paper", "ablations"])
def test_the_paper_presets_execute_repeats_and_an_option_given_overrides_them(name):
    preset = presets.get(name)
    methods = preset.resolve_methods()
    merged = preset.options_for(methods, {})
    for method in methods:
        declares = any(o.name == "resample_repeats" for o in icpi.methods.spec(method).options)
        assert merged[method] == ({"resample_repeats": False} if declares else {}), method
    given = {"icpi": {"resample_repeats": True, "samples": 3}}
    merged = preset.options_for(methods, given)
    assert merged["icpi"] == {"resample_repeats": True, "samples": 3}


def test_quickstart_keeps_the_methods_defaults():
    quick = presets.get("quickstart")
    assert quick.options_for(quick.resolve_methods(), {}) == {
        m: {} for m in quick.resolve_methods()
    }
