"""Named benchmark settings for `icpi benchmark --preset NAME`.

A preset names the tasks and the methods by tags of their registries -- tasks by
``icpi.tasks.names(*tags)``, methods by ``icpi.methods.names(tag)``, never by a list typed here,
so a task or method registered with the tags joins the preset --, the number of instances N,
the iterations K and the models of the LLM methods. Any option
given beside ``--preset`` overrides the preset's value. Every preset is resumable like any
benchmark (``icpi benchmark --out DIR`` again continues it), and ``--dry-run`` prints its
number of rollouts and LLM queries and an estimate of the wall time
(:mod:`icpi.experiments.estimate`) without running it.

``paper``
    Table 1's protocol (paper Sec. 5.1.2): the tasks tagged "paper" and "simulated" --
    ``slide``, ``slide-gc``, ``rope-swing``, ``rope-swing-gc`` and ``roll-gc`` (the simulated
    twin of the paper's real ``roll-gc-real``) --, N = 100 held-out instances, K = 20, the methods
    tagged "paper" (the seven of Table 1), on the embedded model unless ``--model`` names
    others. The paper's numbers are with gpt-4o (``--model openai:gpt-4o``). The LLM methods
    run the paper's loop: one query per proposal, and a reply that repeats an executed policy
    is executed again (``resample_repeats=false``: the appendix's In-Weights history holds
    the same policy twice, and its reply repeats it once more). docs/benchmarks.md says how
    the ``roll-gc`` column differs from the paper's real-robot one.
``ablations``
    Table 2's protocol (Sec. 5.2): the same tasks, N = 100, K = 20, the methods tagged
    "ablation" (ICPI and its input variant ``icpi-state-goal``), on every model given with
    ``--model`` (repeatable); the first model is the setting of Table 1 (Table 2's last row).
    Without ``--model`` it runs the embedded model only, so Table 2 then compares the inputs
    alone. The paper's models: ``--model openai:gpt-4o --model openai:gpt-3.5-turbo --model
    openai:gpt-4o-mini``. Repeats are executed, as in ``paper``.
``quickstart``
    A first look in under 10 minutes on 2 cores from a fresh clone: the tasks tagged
    "quickstart" (both slide tasks), N = 3,
    K = 10, the methods tagged "quickstart" -- the four model-free and dataset baselines and
    ICPI on the embedded model, 2 x 3 x 5 x 11 = 330 rollouts and 60 ICPI proposals. The LLM
    baselines (ICSI, In-Weights) are left out: each would add another 60 embedded-model
    proposals (about 4 minutes each on 2 cores), which breaks the budget; Bayes Opt stays
    although its proposals are the slowest of the baselines (about 0.3 s of CPU each, 60 of
    them). It keeps the methods' own defaults (``resample_repeats=true``; docs/methods.md,
    "Repeated replies", says why). See docs/benchmarks.md for what each preset costs.

A preset's method options (``Preset.method_options``) go to every method of the run that
declares them; an ``--option`` given for a method overrides them (`Preset.options_for`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from icpi.errors import InputError

#: the task tags of the paper's tables: the simulated tasks of Table 1 (Sec. 3.1)
PAPER_TASK_TAGS = ("paper", "simulated")


class PresetError(InputError):
    """An unknown preset name, or a preset whose tasks or methods do not exist."""


@dataclass(frozen=True)
class Preset:
    """Task tags, number of instances N, iterations K, a method tag and the models."""

    name: str
    description: str
    #: the preset runs `icpi.tasks.names(*task_tags)`: the tasks with every one of these tags
    task_tags: tuple[str, ...]
    instances: int
    iterations: int
    #: the preset runs `icpi.methods.names(method_tag)`
    method_tag: str
    #: model specs of the LLM methods, the first one Table 1's setting
    models: tuple[str, ...] = ("embedded",)
    #: option -> value for every method of the run that declares the option (``--option``
    #: overrides it per method)
    method_options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> str:
        """The first model (the one a single-model run uses)."""
        return self.models[0]

    def resolve_tasks(self) -> list[str]:
        """The registered tasks tagged with every one of `task_tags`, in registration order
        (the paper's column order)."""
        import icpi.tasks

        found = icpi.tasks.names(*self.task_tags)
        if not found:
            tags = " and ".join(repr(tag) for tag in self.task_tags)
            raise PresetError(
                f"preset {self.name!r} runs the tasks tagged {tags} and no registered task has "
                f"them; registered: {', '.join(icpi.tasks.names())}"
            )
        return found

    def options_for(
        self, methods: Sequence[str], given: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, dict[str, Any]]:
        """The method options of a run of this preset: `given` (method -> {option: value},
        from ``--option``) over the preset's `method_options`, each of which goes to every
        method among `methods` that declares it."""
        import icpi.methods

        merged = {m: dict(given.get(m, {})) for m in methods}
        for method in methods:
            declared = {o.name for o in icpi.methods.spec(method).options}
            for name, value in self.method_options.items():
                if name in declared:
                    merged[method].setdefault(name, value)
        return merged

    def resolve_methods(self) -> list[str]:
        """The registered methods tagged `method_tag`, in table order."""
        import icpi.methods

        found = icpi.methods.names(self.method_tag)
        if not found:
            raise PresetError(
                f"preset {self.name!r} runs the methods tagged {self.method_tag!r} and no "
                f"registered method has that tag; registered: {', '.join(icpi.methods.names())}"
            )
        return found


PRESETS: dict[str, Preset] = {
    "quickstart": Preset(
        name="quickstart",
        description="both slide tasks, 3 instances, K=10, the methods tagged 'quickstart' "
        "(baselines and ICPI), embedded model (< 10 min on 2 cores)",
        task_tags=("quickstart",),
        instances=3,
        iterations=10,
        method_tag="quickstart",
    ),
    "paper": Preset(
        name="paper",
        description="Table 1 (paper Sec. 5.1.2): the simulated tasks, 100 instances, K=20, "
        "the methods tagged 'paper'",
        task_tags=PAPER_TASK_TAGS,
        instances=100,
        iterations=20,
        method_tag="paper",
        method_options={"resample_repeats": False},
    ),
    "ablations": Preset(
        name="ablations",
        description="Table 2 (paper Sec. 5.2): the simulated tasks, 100 instances, K=20, "
        "the methods tagged 'ablation', on every --model given (default: embedded)",
        task_tags=PAPER_TASK_TAGS,
        instances=100,
        iterations=20,
        method_tag="ablation",
        method_options={"resample_repeats": False},
    ),
}


def get(name: str) -> Preset:
    """The preset called `name`; an unknown name lists the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise PresetError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}") from None


def names() -> list[str]:
    return list(PRESETS)
