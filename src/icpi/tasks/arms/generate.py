"""Write the arm models (``icpi/tasks/arms/*.xml``) from their published kinematics.

    python -m icpi.tasks.arms.generate            # (re)write every arm file
    python -m icpi.tasks.arms.generate --check    # exit 1 if a file differs from what it writes

No Panda or UR5e model can be downloaded here (docs/simulation.md), so each arm is generated
from its vendor's DH parameters by its module (`icpi.tasks.arms.panda`,
`icpi.tasks.arms.ur5e`), together with the tool its task holds (MJCF cannot attach a tool into
a body of an attached model, so the tool is part of the arm file): the Panda with the slide
tasks' cylindrical tool, the UR5e with IRP's rod and the rope chain of the rope-swing tasks
(nominal lengths; each instance edits them through MjSpec). Task scenes attach these files with
``<attach model=... prefix=.../>``. The files are package data; a test regenerates them and
compares bytes, so edit the generators, not the files, and run this module after any change to
them (and bump the task versions).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

ARMS_DIR = Path(__file__).resolve().parent


def _panda() -> str:
    from icpi.tasks import slide
    from icpi.tasks.arms import panda

    return panda.model_xml(slide.TOOL)


def _panda_block() -> str:
    from icpi.tasks import roll
    from icpi.tasks.arms import panda

    return panda.model_xml(roll.TOOL)


def _ur5e() -> str:
    from icpi.tasks import rope_swing
    from icpi.tasks.arms import ur5e

    return ur5e.model_xml(rope_swing.tool_lines(), rope_swing.TOOL_SUMMARY)


#: file name -> generator of its text
GENERATORS: dict[str, Callable[[], str]] = {
    "panda.xml": _panda,
    "panda_block.xml": _panda_block,
    "ur5e.xml": _ur5e,
}


def generate() -> dict[str, str]:
    """File name -> the text every arm file should hold."""
    return {name: make() for name, make in GENERATORS.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    parser.add_argument("--out", type=Path, default=ARMS_DIR, help="directory of the files")
    args = parser.parse_args(argv)
    stale = []
    for name, text in generate().items():
        path = args.out / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}")
    if stale:
        print("out of date (run python -m icpi.tasks.arms.generate): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
