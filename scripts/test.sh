#!/usr/bin/env bash
# Set up, then run the linter and the whole test suite, one test process per CPU core
# (pytest-xdist; arguments go to pytest: `-n 0` runs the tests in this one process).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests examples
.venv/bin/python -m pytest -ra -n auto --dist worksteal "$@"
