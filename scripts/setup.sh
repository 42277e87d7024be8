#!/usr/bin/env bash
# Create .venv (Python 3.11) and install icpi with its test tools, at the versions of
# requirements.lock (the ones the shipped datasets reproduce with; docs/reproducibility.md).
# Safe to run again. `--unlocked`: the newest versions pyproject.toml's ranges allow instead.
set -euo pipefail
cd "$(dirname "$0")/.."
locked=(-c requirements.lock)
case "${1:-}" in
  "") ;;
  --unlocked) locked=() ;;
  *) echo "usage: bash scripts/setup.sh [--unlocked]" >&2; exit 2 ;;
esac
py=""
for candidate in python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    py="$candidate"; break
  fi
done
if [ -z "$py" ]; then
  echo "icpi needs Python 3.11 (python3.11 or python3 on PATH)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check "${locked[@]}" -e '.[test,ray]'
