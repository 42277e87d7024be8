#!/usr/bin/env bash
# Set up, then run the main job: the quickstart benchmark on the embedded model (prints the table, saves table and plot).
# Arguments go to `icpi benchmark` after the preset's (e.g. `--instances 1 --iterations 2`; a
# later `--out DIR` replaces the timestamped folder).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out="runs/quickstart-$(date -u +%Y%m%dT%H%M%SZ)"
.venv/bin/icpi benchmark --preset quickstart --out "$out" "$@"

