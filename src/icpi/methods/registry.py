"""The method registry: one `register` call declares a method, its options and its factory.

A registration states the registry name, the paper's display label, the Table 1 group,
whether the method needs a policy-improvement dataset and whether it queries a language
model, free tags (the presets select by them), Table 2's "Inputs" column for ICPI variants,
the colour and marker of its lines in every figure, the options the method accepts and the
factory that builds it. ``names()``, the CLI, the
runner, the report's rows and labels and the presets all read it; nothing else declares a
method.

Options are typed keyword arguments of the factory. Each is declared once (`MethodOption`:
name, type, default, one-line help); `make` refuses an unknown or ill-typed option by name
and lists the accepted ones, and `parse_options` turns the command line's ``NAME=VALUE``
texts into typed values for the methods of a run.

Methods from outside the package: an installed distribution declares an entry point in the
group `ENTRY_POINT_GROUP` (``icpi.methods``) naming a module whose import calls `register`
(or a function that does, called without arguments)::

    [project.entry-points."icpi.methods"]
    my-method = "my_methods"

Entry points are read through ``importlib.metadata`` on the registry's first use (in every
process: worker processes and Ray tasks find them the same way); a plugin that fails to
import or register is one `PluginWarning` line naming it and its entry point, registers
nothing, and leaves the other methods alone.
"""

from __future__ import annotations

import importlib
import math
import re
import types
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from icpi.data.dataset import ImprovementDataset
from icpi.llm.base import LanguageModel
from icpi.methods.base import Method, MethodError
from icpi.tasks import PluginWarning
from icpi.tasks.base import Task

#: the entry-point group of method plugins (``[project.entry-points."icpi.methods"]``)
ENTRY_POINT_GROUP = "icpi.methods"

#: Table 1's row groups, in the paper's order (Sec. 5.1.2): model-free and dataset baselines,
#: LLM baselines, ICPI and its variants
GROUPS = ("baseline", "llm-baseline", "icpi")

#: a factory builds the method for a task from a dataset (None for methods without one), a
#: language model (None for methods without one) and the method's options as keywords
Factory = Callable[..., Method]

#: the marker names a registration may give (matplotlib's, all of them readable at 6 pt)
MARKERS = ("o", "s", "^", "v", "<", ">", "D", "d", "P", "X", "*", "p", "h", "x", "+")
_COLOR = re.compile(r"#[0-9a-fA-F]{6}")

#: the types an option may have (what a config.json can hold)
OPTION_TYPES = (int, float, bool, str)
_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")
#: what a value of each type must be, as the error messages say it
_KINDS = {int: "an int", float: "a finite float", bool: "a bool", str: "a str"}
#: what a command-line text of each type must be
_TEXTS = {
    int: "an int (e.g. 5)",
    float: "a float (e.g. 0.7)",
    bool: "a bool (true/false, 1/0, yes/no, on/off)",
    str: "a str",
}


@dataclass(frozen=True)
class MethodOption:
    """One keyword option of a method's factory."""

    name: str
    #: int, float, bool or str
    type: type
    default: Any
    #: one line, with units where the value has them
    help: str
    #: the accepted values, when only some are (str options)
    choices: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"option name {self.name!r} is not a Python identifier")
        if self.type not in OPTION_TYPES:
            raise ValueError(
                f"option {self.name!r} has type {self.type!r}, not one of int, float, bool, str"
            )
        self.check(self.default, "the registration")

    def describe(self) -> str:
        """``name: type = default`` and the accepted values, e.g. ``samples: int = 1``."""
        text = f"{self.name}: {self.type.__name__} = {self.default!r}"
        if self.choices is not None:
            text += f" (one of {', '.join(repr(c) for c in self.choices)})"
        return text

    def check(self, value: Any, method: str) -> Any:
        """`value` as this option's type, or MethodError naming option, type and value."""
        ok = False
        if self.type is bool:
            ok = isinstance(value, bool)
        elif self.type is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif self.type is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(float(value))
        elif self.type is str:
            ok = isinstance(value, str)
        if not ok:
            raise MethodError(
                f"option {self.name!r} of method {method!r} must be {_KINDS[self.type]}, got "
                f"{value!r} ({type(value).__name__})"
            )
        value = float(value) if self.type is float else value
        if self.choices is not None and value not in self.choices:
            raise MethodError(
                f"option {self.name!r} of method {method!r} must be one of "
                f"{', '.join(repr(c) for c in self.choices)}, got {value!r}"
            )
        return value

    def parse(self, text: str, method: str) -> Any:
        """The typed value of a command-line text, e.g. "5" -> 5 for an int option."""
        raw = text.strip()
        value: Any
        try:
            if self.type is bool:
                if raw.lower() not in _TRUE + _FALSE:
                    raise ValueError(raw)
                value = raw.lower() in _TRUE
            elif self.type is int:
                value = int(raw)
            elif self.type is float:
                value = float(raw)
            else:
                value = text
        except ValueError:
            raise MethodError(
                f"option {self.name!r} of method {method!r} takes {_TEXTS[self.type]}, got {text!r}"
            ) from None
        return self.check(value, method)


@dataclass(frozen=True)
class MethodSpec:
    """What the registry knows of one method."""

    #: registry name, e.g. "lin-knn-20" (CLI, records, config)
    name: str
    #: the paper's display label, e.g. "Lin. KNN-20" (tables, plots)
    label: str
    #: Table 1 group, one of `GROUPS`
    group: str
    needs_dataset: bool
    uses_llm: bool
    #: free tags; the presets select by them ("paper", "quickstart", "ablation", ...)
    tags: frozenset[str]
    #: a callable `Factory`, or "module:attribute" of one imported on first use
    factory: Factory | str
    #: Table 2's "Inputs" column for ICPI variants (e.g. "theta, e"); None for other methods
    inputs: str | None = None
    #: the keyword options the factory accepts, in the order `icpi methods` lists them
    options: tuple[MethodOption, ...] = ()
    #: where the registration came from: "icpi", or the plugin's "DISTRIBUTION VERSION"
    source: str = "icpi"
    #: the colour of the method's lines in every figure, "#RRGGBB"; None: one picked from the
    #: name (`icpi.report.style`), the same in every run
    color: str | None = None
    #: the marker of the method's lines (one of `MARKERS`); None: one picked from the name
    marker: str | None = None

    def option(self, name: str) -> MethodOption:
        """The declared option `name`; an unknown name lists the accepted ones."""
        for option in self.options:
            if option.name == name:
                return option
        raise MethodError(f"method {self.name!r} has no option {name!r}; {self.accepted()}")

    def accepted(self) -> str:
        """A sentence listing the accepted options with types and defaults."""
        if not self.options:
            return "it accepts no options"
        return "accepted options: " + "; ".join(o.describe() for o in self.options)

    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """The given options, type-checked (refusing unknown and ill-typed ones by name)."""
        return {name: self.option(name).check(value, self.name) for name, value in options.items()}

    def resolve_options(self, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Every declared option with its effective value: the given one, else the default."""
        given = self.check_options(options or {})
        return {o.name: given.get(o.name, o.default) for o in self.options}

    def build(
        self,
        task: Task,
        dataset: ImprovementDataset | None,
        model: LanguageModel | None,
        **options: Any,
    ) -> Method:
        factory = self.factory
        if isinstance(factory, str):
            module, _, attribute = factory.partition(":")
            factory = getattr(importlib.import_module(module), attribute)
        method = factory(task, dataset, model, **self.check_options(options))
        method.name = self.name
        method.uses_llm = self.uses_llm
        return method


#: name -> spec, in registration order
_REGISTRY: dict[str, MethodSpec] = {}
#: the plugin being loaded (its source text), while it is
_loading: list[str] = []
_plugins_loaded = False
#: one line per plugin that failed to load in this process
_FAILURES: list[str] = []


def _one_line(exc: BaseException) -> str:
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def load_entry_points(group: str = ENTRY_POINT_GROUP) -> None:
    """Register the methods of every installed plugin's entry point in `group` (once per
    process); a plugin that fails is one `PluginWarning` and registers nothing."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    try:
        found = list(metadata.entry_points(group=group))
    except Exception as exc:  # unreadable metadata of some distribution
        _FAILURES.append(f"the installed method plugins could not be listed: {_one_line(exc)}")
        warnings.warn(_FAILURES[-1], PluginWarning, stacklevel=3)
        return
    for ep in found:
        dist = ep.dist.name if ep.dist is not None else None
        source = " ".join(v for v in (dist, ep.dist.version if ep.dist else None) if v)
        plugin = f"plugin {source}" if source else "a plugin"
        before = set(_REGISTRY)
        _loading.append(source or ep.value)
        try:
            loaded = ep.load()
            if not isinstance(loaded, types.ModuleType):
                if not callable(loaded):
                    raise TypeError(f"{loaded!r} is neither a module nor a function")
                loaded()
            if set(_REGISTRY) == before:
                raise ValueError("it registered no method (icpi.methods.register)")
        except Exception as exc:
            for name in set(_REGISTRY) - before:
                del _REGISTRY[name]
            _FAILURES.append(f"{plugin} (entry point {group}: {ep.name} = {ep.value}) was not "
                             f"loaded: {_one_line(exc)}")  # fmt: skip
            warnings.warn(_FAILURES[-1], PluginWarning, stacklevel=3)
        finally:
            _loading.pop()


def plugin_failures() -> list[str]:
    """The method plugins that failed to load in this process, one line each."""
    load_entry_points()
    return list(_FAILURES)


def register(
    name: str,
    *,
    label: str,
    group: str,
    factory: Factory | str,
    needs_dataset: bool = False,
    uses_llm: bool = False,
    tags: Iterable[str] = (),
    inputs: str | None = None,
    options: Sequence[MethodOption] = (),
    color: str | None = None,
    marker: str | None = None,
) -> MethodSpec:
    """Declare method `name` (its one registration); returns its spec.

    `color` ("#RRGGBB") and `marker` (one of `MARKERS`) fix how the method is drawn in every
    figure; left out, they are picked from the name, so they too stay the same in every run.
    """
    if not name or name in _REGISTRY:
        raise ValueError(f"method {name!r} is empty or already registered")
    if ":" in name or "=" in name or "," in name:
        raise ValueError(f"method name {name!r} may not hold ':', '=' or ','")
    if group not in GROUPS:
        raise ValueError(f"group {group!r} of method {name!r} is not one of {GROUPS}")
    if color is not None and not (isinstance(color, str) and _COLOR.fullmatch(color)):
        raise ValueError(f"color {color!r} of method {name!r} is not '#RRGGBB'")
    if marker is not None and marker not in MARKERS:
        raise ValueError(f"marker {marker!r} of method {name!r} is not one of {' '.join(MARKERS)}")
    option_names = [o.name for o in options]
    if len(set(option_names)) != len(option_names):
        raise ValueError(f"method {name!r} declares an option twice: {option_names}")
    entry = MethodSpec(
        name=name,
        label=label,
        group=group,
        needs_dataset=bool(needs_dataset),
        uses_llm=bool(uses_llm),
        tags=frozenset(tags),
        factory=factory,
        inputs=inputs,
        options=tuple(options),
        source=_loading[-1] if _loading else "icpi",
        color=color,
        marker=marker,
    )
    _REGISTRY[name] = entry
    return entry


def specs(tag: str | None = None) -> list[MethodSpec]:
    """Registered methods in table order (group, then registration), optionally by tag."""
    load_entry_points()
    chosen = [s for s in _REGISTRY.values() if tag is None or tag in s.tags]
    return sorted(chosen, key=lambda s: GROUPS.index(s.group))


def names(tag: str | None = None) -> list[str]:
    """Registered method names in table order, optionally only those with `tag`."""
    return [s.name for s in specs(tag)]


def spec(name: str) -> MethodSpec:
    """The registration of method `name`; an unknown name lists the known ones (and the
    plugins that failed to load)."""
    load_entry_points()
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        failed = "".join(f"; {line}" for line in _FAILURES)
        raise MethodError(
            f"unknown method {name!r}; known methods: {', '.join(names())}{failed}"
        ) from None


def needs_dataset(name: str) -> bool:
    """True when method `name` looks examples up in a policy-improvement dataset."""
    return spec(name).needs_dataset


def uses_llm(name: str) -> bool:
    """True when method `name` queries a language model."""
    return spec(name).uses_llm


def parse_options(texts: Iterable[str], methods: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Command-line option texts, typed and routed to the methods of a run.

    Each text is ``NAME=VALUE`` (for every method among `methods` that declares NAME) or
    ``METHOD:NAME=VALUE`` (for that method only). VALUE is read by the option's type (bool:
    true/false, 1/0, yes/no, on/off). A text that no method of the run accepts, a method not
    in the run, or an option given twice for one method is refused by name. Every method of
    `methods` gets an entry (``{}`` when it has no options).
    """
    chosen = {m: spec(m) for m in methods}
    result: dict[str, dict[str, Any]] = {m: {} for m in chosen}
    for text in texts:
        key, sep, value = str(text).partition("=")
        key = key.strip()
        if not sep or not key:
            raise MethodError(f"option {text!r} is not NAME=VALUE or METHOD:NAME=VALUE")
        method, colon, name = key.rpartition(":")
        if colon:
            if method not in chosen:
                raise MethodError(
                    f"option {text!r} names method {method!r}, which is not among the methods "
                    f"run ({', '.join(chosen)})"
                )
            targets = [method]
            chosen[method].option(name)  # refuses an unknown name, listing the accepted ones
        else:
            targets = [m for m, s in chosen.items() if any(o.name == name for o in s.options)]
            if not targets:
                listing = "; ".join(
                    f"{m}: {', '.join(o.name for o in s.options) or 'none'}"
                    for m, s in chosen.items()
                )
                raise MethodError(
                    f"no method of this run accepts option {name!r} ({text!r}); options by "
                    f"method: {listing}"
                )
        for m in targets:
            if name in result[m]:
                raise MethodError(f"option {name!r} is given twice for method {m!r}")
            result[m][name] = chosen[m].option(name).parse(value, m)
    return result


def make(
    name: str,
    task: Task,
    dataset: ImprovementDataset | None = None,
    model: LanguageModel | None = None,
    **options: Any,
) -> Method:
    """Build method `name` for `task`, with its declared `options` (keywords).

    Methods that need a dataset get `dataset`, or the one shipped for the task when it is
    None (`icpi.data.dataset.load_for`); without either, or with a dataset of another task or
    task version, they refuse with MethodError. LLM methods use `model`, or the default
    embedded model when it is None. Methods without a dataset or model get None for them. An
    option the method does not declare, or of the wrong type, is refused by name before
    anything is loaded.
    """
    from icpi.methods.neighbours import check_dataset

    entry = spec(name)
    options = entry.check_options(options)
    if entry.needs_dataset:
        if dataset is None:
            from icpi.data.dataset import default_path, load_for, user_path

            if default_path(task.name) is None:
                raise MethodError(
                    f"method {name!r} needs a policy-improvement dataset for task {task.name!r}; "
                    f"none is shipped, and none is in {user_path(task.name)}: build one with "
                    f"`icpi dataset build --task {task.name}` (saved there, where it is then "
                    "found), or pass --dataset FILE"
                )
            dataset = load_for(task.name, str(task.version))
        check_dataset(task, dataset)
    else:
        dataset = None
    if entry.uses_llm:
        if model is None:
            from icpi.llm import make_model

            model = make_model()
    else:
        model = None
    return entry.build(task, dataset, model, **options)
