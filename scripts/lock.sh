#!/usr/bin/env bash
# Regenerate requirements.lock from pyproject.toml's ranges (every extra, every platform:
# uv's universal resolution, for Python 3.11). Run it after changing a dependency, then
# rebuild or re-check the shipped datasets (docs/reproducibility.md).
set -euo pipefail
cd "$(dirname "$0")/.."
tools="$(mktemp -d)"
trap 'rm -rf "$tools"' EXIT
python3.11 -m venv "$tools"
"$tools/bin/pip" install --quiet --disable-pip-version-check "uv==0.13.15"
"$tools/bin/uv" pip compile pyproject.toml --all-extras --universal --python-version 3.11 \
  --no-header --annotation-style line -o requirements.lock
sed -i '1i # The versions icpi is tested and its datasets reproduce with: scripts/setup.sh installs them\n# (as constraints). Regenerate with `bash scripts/lock.sh`; pyproject.toml keeps the ranges.' \
  requirements.lock
