"""The report tests use the fakes of ``tests/experiments`` (experiment_fakes, report_fakes)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
