"""ICPI and the baselines of paper Sec. 5.1.1 behind one registry.

===================  ==============================================  =======  ===
name                 method                                          dataset  LLM
===================  ==============================================  =======  ===
``icpi``             In-Context Policy Improvement (`ICPI`)          yes      yes
``random-shooting``  cost-scaled Gaussian steps (`RandomShooting`)   no       no
``bayes-opt``        GP-UCB via bayes_opt (`BayesOpt`)               no       no
``knn-5``            mean of the 5 nearest labels (`KNN`)            yes      no
``lin-knn-20``       affine fit to the 20 nearest (`LinearKNN`)      yes      no
===================  ==============================================  =======  ===
"""

from __future__ import annotations

from collections.abc import Callable

from icpi.data.dataset import ImprovementDataset
from icpi.llm.base import LanguageModel
from icpi.methods.base import Method, MethodError, Proposal, best_so_far, episode_rng
from icpi.tasks.base import Task

__all__ = [
    "Method",
    "MethodError",
    "Proposal",
    "best_so_far",
    "episode_rng",
    "make",
    "names",
    "needs_dataset",
    "uses_llm",
]

_NEEDS_DATASET = {
    "icpi": True,
    "random-shooting": False,
    "bayes-opt": False,
    "knn-5": True,
    "lin-knn-20": True,
}
_USES_LLM = {"icpi": True}


def names() -> list[str]:
    """The registered method names, in the paper's table order."""
    return list(_NEEDS_DATASET)


def needs_dataset(name: str) -> bool:
    """True when method `name` looks examples up in a policy-improvement dataset."""
    return _NEEDS_DATASET[_known(name)]


def uses_llm(name: str) -> bool:
    """True when method `name` queries a language model."""
    return _USES_LLM.get(_known(name), False)


def _known(name: str) -> str:
    if name not in _NEEDS_DATASET:
        raise MethodError(f"unknown method {name!r}; known methods: {', '.join(names())}")
    return name


def make(
    name: str,
    task: Task,
    dataset: ImprovementDataset | None = None,
    model: LanguageModel | None = None,
) -> Method:
    """Build method `name` for `task`.

    Methods that need a dataset get `dataset`, or the one shipped for the task when it is
    None (`icpi.data.dataset.load_for`); without either, or with a dataset of another task or
    task version, they refuse with MethodError. `icpi` uses `model`, or the default embedded
    model when it is None. Methods without a dataset or model ignore those arguments.
    """
    from icpi.methods.neighbours import check_dataset

    _known(name)
    if needs_dataset(name):
        if dataset is None:
            from icpi.data.dataset import load_for, shipped_path

            shipped = shipped_path(task.name)
            if not shipped.is_file():
                raise MethodError(
                    f"method {name!r} needs a policy-improvement dataset for task {task.name!r} "
                    f"and none is shipped ({shipped}); build one with "
                    f"`icpi dataset build --task {task.name}` and pass it"
                )
            dataset = load_for(task.name, str(task.version))
        check_dataset(task, dataset)
    builders: dict[str, Callable[[], Method]] = {
        "icpi": lambda: _icpi(dataset, model),
        "random-shooting": _random_shooting,
        "bayes-opt": _bayes_opt,
        "knn-5": lambda: _knn(dataset, 5),
        "lin-knn-20": lambda: _lin_knn(dataset, 20),
    }
    return builders[name]()


def _icpi(dataset: ImprovementDataset, model: LanguageModel | None) -> Method:
    from icpi.llm import make_model
    from icpi.methods.icpi import ICPI

    return ICPI(dataset, model if model is not None else make_model())


def _random_shooting() -> Method:
    from icpi.methods.random_shooting import RandomShooting

    return RandomShooting()


def _bayes_opt() -> Method:
    from icpi.methods.bayes_opt import BayesOpt

    return BayesOpt()


def _knn(dataset: ImprovementDataset, k: int) -> Method:
    from icpi.methods.knn import KNN

    return KNN(dataset, k)


def _lin_knn(dataset: ImprovementDataset, k: int) -> Method:
    from icpi.methods.knn import LinearKNN

    return LinearKNN(dataset, k)
