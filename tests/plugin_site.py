"""Installed plugins without pip: a folder with a distribution's metadata and its modules.

`PluginSite(root).add(...)` writes ``NAME-VERSION.dist-info`` (``METADATA`` and
``entry_points.txt``, what an installer writes) and the plugin's source files into `root`;
with `root` on ``sys.path`` (or ``PYTHONPATH`` for a subprocess), ``importlib.metadata`` finds
the distribution and its entry points exactly as it finds an installed one. `throw_site`
"installs" the repository's example plugin examples/throw this way.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


class PluginSite:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        #: folders whose modules the plugins import (besides `root`)
        self.paths: list[Path] = [self.root]

    def add(
        self,
        dist: str,
        version: str = "1.0",
        entry_points: dict[str, dict[str, str]] | None = None,
        files: dict[str, str] | None = None,
    ) -> PluginSite:
        info = self.root / f"{dist.replace('-', '_')}-{version}.dist-info"
        info.mkdir(parents=True, exist_ok=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
        lines = []
        for group, points in (entry_points or {}).items():
            lines.append(f"[{group}]")
            lines += [f"{name} = {value}" for name, value in points.items()]
        (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
        tops = set()
        for rel, source in (files or {}).items():
            path = self.root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(source)
            tops.add(Path(rel).parts[0].removesuffix(".py"))
        (info / "top_level.txt").write_text("".join(f"{t}\n" for t in sorted(tops)))
        return self

    def env(self, **extra: str) -> dict[str, str]:
        """The environment of a subprocess that sees these plugins."""
        paths = [str(p) for p in self.paths]
        old = os.environ.get("PYTHONPATH")
        return {**os.environ, "PYTHONPATH": os.pathsep.join(paths + ([old] if old else [])),
                **extra}  # fmt: skip

    def activate(self, monkeypatch) -> None:
        """Put the site on ``sys.path`` of this process for one test."""
        for path in reversed(self.paths):
            monkeypatch.syspath_prepend(str(path))


def example_site(root: Path, example: str) -> PluginSite:
    """examples/`example` as installed: its distribution with the entry points of its
    pyproject.toml, its package imported from the examples folder."""
    import tomllib

    project = tomllib.loads((EXAMPLES / example / "pyproject.toml").read_text())["project"]
    site = PluginSite(root).add(project["name"], project["version"], project["entry-points"])
    site.paths.append(EXAMPLES / example)
    return site


def throw_site(root: Path) -> PluginSite:
    """examples/throw as installed (`example_site`)."""
    return example_site(root, "throw")


def icpi_command() -> list[str]:
    """The `icpi` console script of this interpreter's environment."""
    return [str(Path(sys.executable).with_name("icpi"))]
