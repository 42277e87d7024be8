"""The prompts a dry run counts are the ones the methods build, iteration by iteration."""

from __future__ import annotations

from icpi.experiments import build_plans
from icpi.experiments.prompt_sizes import SAMPLE_EPISODES, method_prompts
from icpi.methods.prompt import INSTRUCTION


def examples(prompt: str) -> int:
    """Lines of numbers of the form INPUTS;OUTPUTS (the query line ends with ';' and is not
    counted)."""
    numeric = set("0123456789.- ;")
    return sum(
        1
        for line in prompt.splitlines()
        if ";" in line and not line.endswith(";") and set(line) <= numeric
    )


def test_each_method_s_prompts_grow_as_its_history_does():
    (plan,) = build_plans(["slide"], ["icpi", "icsi", "in-weights"], models=["openai:gpt-4o"])
    icpi = method_prompts(plan, "icpi", 5, api="chat")
    icsi = method_prompts(plan, "icsi", 5, api="chat")
    weights = method_prompts(plan, "in-weights", 5, api="chat")
    for sample in (icpi, icsi, weights):
        assert [len(p) for p in sample.prompts] == [SAMPLE_EPISODES] * 5
    # ICPI: always k = 20 dataset examples; ICSI: one cost;theta line per rollout so far;
    # In-Weights: one theta;error line per rollout so far
    assert {examples(p) for ps in icpi.prompts for p in ps} == {20}
    assert [examples(ps[0]) for ps in icsi.prompts] == [1, 2, 3, 4, 5]
    assert [examples(ps[0]) for ps in weights.prompts] == [1, 2, 3, 4, 5]
    assert INSTRUCTION.format(dim=3) in icpi.prompts[0][0]
    # the sample episodes are different histories
    assert len(set(icsi.prompts[4])) == SAMPLE_EPISODES
    # typical replies: ICPI answers a change (small), ICSI a policy
    assert len(icpi.replies[0].split()) == 3 and len(icsi.replies[0].split()) == 3


def test_the_method_s_own_options_shape_its_prompts():
    (plan,) = build_plans(["slide"], ["icpi"], options={"icpi": {"k": 5}})
    assert {examples(p) for ps in method_prompts(plan, "icpi", 2).prompts for p in ps} == {5}
