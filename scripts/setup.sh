#!/usr/bin/env bash
# Create .venv (Python 3.11) and install icpi with its test tools and optional extras, at the
# versions of requirements.lock (the ones the shipped datasets reproduce with;
# docs/reproducibility.md). Safe to run again. `--unlocked`: the newest versions pyproject.toml's
# ranges allow instead. `--browser`, and always in CI (CI=true): also install Debian's chromium
# and chromium-driver for the report's browser test when they are missing (as root, with
# apt-get; elsewhere the test is skipped and says why).
set -euo pipefail
cd "$(dirname "$0")/.."
locked=(-c requirements.lock)
want_browser=0
for arg in "$@"; do
  case "$arg" in
    --unlocked) locked=() ;;
    --browser) want_browser=1 ;;
    *) echo "usage: bash scripts/setup.sh [--unlocked] [--browser]" >&2; exit 2 ;;
  esac
done
if [ "${CI:-}" = "true" ]; then want_browser=1; fi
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
# pip compiles every installed module to bytecode one file after another (half of the install's
# time); compileall does the same on every core (like pip, it leaves a file that does not
# compile to Python at import)
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-compile "${locked[@]}" \
  -e '.[test,ray,pandas,mlflow,browser]'
.venv/bin/python -m compileall -qq -j 0 .venv/lib/python3.11/site-packages || true
if [ "$want_browser" = 1 ] && ! { command -v chromium && command -v chromedriver; } >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing Debian's chromium and chromium-driver for the browser test ..."
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
             --no-install-recommends chromium chromium-driver >/dev/null; }; then
      echo "note: chromium could not be installed; the browser test will be skipped" >&2
    fi
  else
    echo "note: the browser test needs Debian's chromium and chromium-driver (root and" \
         "apt-get to install them); it will be skipped" >&2
  fi
fi
