"""ICPI and the baselines of paper Sec. 5.1.1 behind one registry.

Every method is declared once, by one :func:`register` call below (or a user's own call,
`icpi.methods.registry`): its registry name, the paper's display label, its group in Table 1,
whether it needs a policy-improvement dataset, whether it queries a language model, its tags,
Table 2's "Inputs" column, the options it accepts and the factory that builds it. ``names()``,
the CLI's choices, the runner, the report's row order and labels and the presets all read
this registry.

=====================  ================================================  =======  ===
name                   method                                            dataset  LLM
=====================  ================================================  =======  ===
``random-shooting``    cost-scaled Gaussian steps (`RandomShooting`)     no       no
``bayes-opt``          GP-UCB via bayes_opt (`BayesOpt`)                 no       no
``knn-5``              mean of the 5 nearest labels (`KNN`)              yes      no
``lin-knn-20``         affine fit to the 20 nearest (`LinearKNN`)        yes      no
``icsi``               In-Context Sequence-Improvement (`ICSI`)          no       yes
``in-weights``         In-Weights reasoning from the task's description  no       yes
``icpi``               In-Context Policy Improvement (`ICPI`)            yes      yes
``icpi-state-goal``    ICPI on [theta, s_t, tau_g] (Sec. 5.2 ablation)   yes      yes
=====================  ================================================  =======  ===

Installed plugins add methods through the entry-point group ``icpi.methods``
(`icpi.methods.registry`).

Colours and markers (every figure, every run): the Okabe-Ito colour-blind-safe palette, ICPI
in vermillion with circles, the dataset baselines in blues, the LLM baselines in green and
purple, random shooting grey.

Tags: ``paper`` (Table 1's seven), ``quickstart`` (the quickstart preset: the baselines and
ICPI, one LLM method, to stay within its time budget), ``ablation`` (Table 2's rows).
"""

from __future__ import annotations

from icpi.methods import icpi as _icpi
from icpi.methods import icsi as _icsi
from icpi.methods import in_weights as _in_weights
from icpi.methods import random_shooting as _random_shooting
from icpi.methods.base import Method, MethodError, Proposal, best_so_far, episode_rng
from icpi.methods.registry import (
    ENTRY_POINT_GROUP,
    GROUPS,
    MethodOption,
    MethodSpec,
    make,
    names,
    needs_dataset,
    parse_options,
    plugin_failures,
    register,
    spec,
    specs,
    uses_llm,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "GROUPS",
    "Method",
    "MethodError",
    "MethodOption",
    "MethodSpec",
    "Proposal",
    "best_so_far",
    "episode_rng",
    "make",
    "names",
    "needs_dataset",
    "parse_options",
    "plugin_failures",
    "register",
    "spec",
    "specs",
    "uses_llm",
]

# ------------------------------------------------------------------------ the registrations
# (factories and options live beside each method; see its module)

register(
    "random-shooting",
    color="#999999",
    marker="x",
    label="Rand. Shooting",
    group="baseline",
    factory="icpi.methods.random_shooting:build",
    tags=("paper", "quickstart"),
    options=_random_shooting.OPTIONS,
)
register(
    "bayes-opt",
    color="#E69F00",
    marker="s",
    label="Bayes Opt",
    group="baseline",
    factory="icpi.methods.bayes_opt:build",
    tags=("paper", "quickstart"),
)
register(
    "knn-5",
    color="#56B4E9",
    marker="^",
    label="KNN-5",
    group="baseline",
    factory="icpi.methods.knn:build_knn_5",
    needs_dataset=True,
    tags=("paper", "quickstart"),
)
register(
    "lin-knn-20",
    color="#0072B2",
    marker="v",
    label="Lin. KNN-20",
    group="baseline",
    factory="icpi.methods.knn:build_lin_knn_20",
    needs_dataset=True,
    tags=("paper", "quickstart"),
)
register(
    "icsi",
    color="#009E73",
    marker="D",
    label="ICSI",
    group="llm-baseline",
    factory="icpi.methods.icsi:build",
    uses_llm=True,
    tags=("paper",),
    options=_icsi.OPTIONS,
)
register(
    "in-weights",
    color="#CC79A7",
    marker="P",
    label="In-Weights",
    group="llm-baseline",
    factory="icpi.methods.in_weights:build",
    uses_llm=True,
    tags=("paper",),
    options=_in_weights.OPTIONS,
)
register(
    "icpi",
    color="#D55E00",
    marker="o",
    label="ICPI",
    group="icpi",
    factory="icpi.methods.icpi:build",
    needs_dataset=True,
    uses_llm=True,
    tags=("paper", "quickstart", "ablation"),
    inputs="theta, e",
    options=_icpi.OPTIONS,
)
register(
    "icpi-state-goal",
    color="#000000",
    marker="*",
    label="ICPI",
    group="icpi",
    factory="icpi.methods.icpi:build_state_goal",
    needs_dataset=True,
    uses_llm=True,
    tags=("ablation",),
    inputs="theta, s_t, tau_g",
    options=_icpi.OPTIONS,
)
