"""The layering of src/icpi, checked on every import (module level, in functions, under
TYPE_CHECKING alike), and shown to fail on a back-import.

    tasks -> data -> methods -> experiments -> report -> cli
    llm: a leaf beside them; methods call it, experiments and the CLI build it
    errors: importable by every layer

A layer imports only the layers before it in `LAYERS` (and itself); `llm` imports nothing of
icpi but `errors`, and neither `tasks` nor `data` imports `llm`. Two narrower rules: `data`
and `methods` know tasks only through the task interface (``icpi.tasks`` and
``icpi.tasks.base``), and `cli` imports only package fronts (``icpi.experiments``, not
``icpi.experiments.store``). DEVELOPERS.md states the same map. A small AST walk rather than
import-linter: no extra dependency, and the narrower rules (fronts only, interface only) are a
few lines here. The same walk finds no module-level import cycle, and no `getattr` /
`hasattr` on a task for a name the task interface does not declare.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "icpi"

#: the layers in order: each may import those before it (llm and errors: see `allowed`)
LAYERS = ("tasks", "data", "llm", "methods", "experiments", "report", "cli")
#: what each layer may import besides itself and `errors`
ALLOWED = {
    "errors": set(),
    "tasks": set(),
    "data": {"tasks"},
    "llm": set(),
    "methods": {"tasks", "data", "llm"},
    "experiments": {"tasks", "data", "llm", "methods"},
    "report": {"tasks", "data", "llm", "methods", "experiments"},
    "cli": {"tasks", "data", "llm", "methods", "experiments", "report"},
}
#: layers that reach tasks only through the task interface
INTERFACE_ONLY = {"data", "methods"}
TASK_INTERFACE = {"icpi.tasks", "icpi.tasks.base"}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "icpi"


def imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) of every import of icpi in the file (names: of a from-import)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, []) for a in node.names if a.name.startswith("icpi")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("icpi"):
            found.append((node.lineno, node.module, [a.name for a in node.names]))
    return found


def is_package(module: str, root: Path) -> bool:
    return (root.parent / module.replace(".", "/") / "__init__.py").is_file()


def is_submodule(module: str, name: str, root: Path) -> bool:
    base = root.parent / module.replace(".", "/") / name
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def violations(root: Path = SRC) -> list[str]:
    """Every import under `root` (a source tree of package ``icpi``) against the layering."""
    found = []
    for path in sorted(root.rglob("*.py")):
        here = layer_of(module_name(path, root))
        for line, target, names in imports(path):
            where = f"{path.relative_to(root.parent)}:{line}: {here} imports {target}"
            # `from icpi import tasks` names the layer it imports
            targets = [f"icpi.{n}" for n in names] if target == "icpi" else [target]
            for full in targets:
                there = layer_of(full)
                if there in (here, "errors", "icpi"):
                    continue
                if there not in ALLOWED.get(here, set()):
                    may = ", ".join(sorted(ALLOWED[here])) or "errors only"
                    found.append(f"{where} (a back-import: {here} may import {may})")
                elif here in INTERFACE_ONLY and there == "tasks" and full not in TASK_INTERFACE:
                    found.append(f"{where} (past the task interface, icpi.tasks[.base])")
                elif here == "cli" and (not is_package(full, root) or full.count(".") > 1):
                    found.append(f"{where} (the CLI imports package fronts only)")
                elif here == "cli" and any(is_submodule(full, n, root) for n in names):
                    found.append(f"{where} (a submodule through its front: the CLI imports "
                                 "package fronts only)")  # fmt: skip
    return found


def test_src_follows_the_layering():
    assert violations() == []


# ------------------------------------------------------------- the check fails when it should


def tree(tmp_path: Path, files: dict[str, str]) -> Path:
    """A synthetic source tree of package ``icpi``: {relative path: source}."""
    root = tmp_path / "icpi"
    for name in ("tasks", "data", "llm", "methods", "experiments", "report"):
        (root / name).mkdir(parents=True, exist_ok=True)
        (root / name / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "errors.py").write_text("")
    for rel, text in files.items():
        (root / rel).write_text(text)
    return root


@pytest.mark.parametrize(
    ("rel", "source", "reason"),
    [("tasks/slide.py", "from icpi.methods import make\n", "back-import"),
     ("tasks/slide.py", "def f():\n    import icpi.experiments.run\n", "back-import"),
     ("data/build.py", "from icpi.llm import make_model\n", "back-import"),
     ("llm/base.py", "from icpi.tasks.base import Task\n", "back-import"),
     ("methods/knn.py", "from icpi.experiments.plans import TaskPlan\n", "back-import"),
     ("experiments/run.py", "from icpi.report.summary import load_run\n", "back-import"),
     ("report/plot.py", "from icpi import cli\n", "back-import"),
     ("methods/knn.py", "from icpi.tasks.slide import POLICY_SPACE\n", "task interface"),
     ("data/build.py", "import icpi.tasks.roll\n", "task interface"),
     ("cli.py", "from icpi.experiments.store import read_results\n", "fronts only"),
     ("cli.py", "from icpi.experiments import store\n", "fronts only")],
)  # fmt: skip
def test_a_back_import_or_a_shortcut_fails_the_check(tmp_path, rel, source, reason):
    (tmp_path / "icpi" / "experiments").mkdir(parents=True)
    (tmp_path / "icpi" / "experiments" / "store.py").write_text("")
    root = tree(tmp_path, {rel: source})
    (found,) = violations(root)
    assert rel in found and reason in found


def test_allowed_imports_pass_the_check(tmp_path):
    root = tree(tmp_path, {
        "methods/knn.py": "from icpi.tasks.base import Task\nfrom icpi.llm import make_model\n",
        "data/build.py": "import icpi.tasks\nfrom icpi.errors import InputError\n",
        "llm/base.py": "from icpi.errors import IcpiError\n",
        "report/summary.py": "from icpi.experiments.store import read_results\n",
        "cli.py": "from icpi import experiments as ex\nfrom icpi.report import write_report\n",
    })  # fmt: skip
    assert violations(root) == []


# -------------------------------------------------------------------- no import cycles


def module_graph(root: Path = SRC) -> dict[str, set[str]]:
    """Module -> the icpi modules it imports at import time (module level, not under
    TYPE_CHECKING); a from-import of a submodule is an edge to the submodule."""
    graph: dict[str, set[str]] = {}
    for path in sorted(root.rglob("*.py")):
        module = module_name(path, root)
        edges = graph.setdefault(module, set())
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names if a.name.startswith("icpi.")}
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("icpi"):
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    edges.add(sub if is_submodule(node.module, a.name, root) else node.module)
        edges.discard(module)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of `graph` (each once, as found by a depth-first walk)."""
    found, state, stack = [], {}, []

    def visit(node: str) -> None:
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                found.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def test_no_module_imports_itself_round_a_cycle():
    assert cycles(module_graph()) == []


def test_the_cycle_check_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]


# ----------------------------------------------- tasks are read through their interface


def task_lookups(root: Path = SRC) -> list[tuple[str, int, str]]:
    """(file, line, name) of every getattr/hasattr(<...task...>, "name") under `root`."""
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id in ("getattr", "hasattr") and len(node.args) >= 2
                    and "task" in ast.unparse(node.args[0]).lower()
                    and isinstance(node.args[1], ast.Constant)):  # fmt: skip
                found.append((str(path.relative_to(root.parent)), node.lineno, node.args[1].value))
    return found


def test_no_getattr_or_hasattr_on_a_task():
    """A task's members are declared on `Task` and read as attributes; a lookup with a
    default would hide an undeclared name or repeat a default the interface states."""
    assert task_lookups() == []


def test_the_lookup_check_finds_one(tmp_path):
    root = tree(tmp_path, {"cli.py": 'x = getattr(the_task, "dataset_builder", "brute-force")\n'})
    assert task_lookups(root) == [("icpi/cli.py", 1, "dataset_builder")]
