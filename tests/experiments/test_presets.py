"""Presets: their tasks, their methods by registry tag, and refusals of what is missing."""

from __future__ import annotations

import pytest
from report_fakes import register_specs

import icpi.methods
import icpi.methods.registry
from icpi.experiments import presets

SIMULATED = ["slide", "slide-gc", "rope-swing", "rope-swing-gc"]


def test_quickstart_is_small_and_covers_both_slide_tasks():
    quick = presets.get("quickstart")
    assert quick.resolve_tasks(["slide", "slide-gc", "fake"]) == ["slide", "slide-gc"]
    assert quick.model == "embedded" and quick.method_tag == "quickstart"
    assert quick.instances * quick.iterations <= 50


def test_quickstart_refuses_when_a_slide_task_is_missing():
    with pytest.raises(presets.PresetError, match="slide-gc"):
        presets.get("quickstart").resolve_tasks(["slide"])


def test_paper_runs_every_simulated_task_and_roll_gc_once_registered():
    paper = presets.get("paper")
    assert (paper.instances, paper.iterations) == (100, 20)
    assert paper.resolve_tasks([*reversed(SIMULATED), "fake"]) == SIMULATED
    assert paper.resolve_tasks([*SIMULATED, "roll-gc", "roll-gc-real"]) == [*SIMULATED, "roll-gc"]
    with pytest.raises(presets.PresetError, match="rope-swing-gc"):
        paper.resolve_tasks(["slide", "slide-gc", "rope-swing"])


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
    assert ablations.resolve_tasks(SIMULATED) == SIMULATED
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
