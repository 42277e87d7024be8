"""The numerics fingerprint of a process, and outcome differences against a tolerance."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from icpi.tasks import numerics


def fingerprint_of(env: dict[str, str | None] | None = None, first: str = "") -> dict:
    """The fingerprint a fresh Python process reports (after running `first`); a variable of
    `env` given as None is unset there."""
    show = "import json\nfrom icpi.tasks import numerics\nprint(json.dumps(numerics.fingerprint()))"
    code = f"{first}\n{show}"
    merged = {**os.environ, **(env or {})}
    out = subprocess.run(
        [sys.executable, "-c", code], env={k: v for k, v in merged.items() if v is not None},
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.splitlines()[-1])


def test_a_fingerprint_names_the_numerics_of_this_process():
    values = numerics.fingerprint()
    assert values["id"] == numerics.fingerprint_id(values) and len(values["id"]) == 12
    assert values["numpy"] == np.__version__ and values["mujoco"]
    assert any("numpy" in lib for lib in values["blas"])
    assert set(values["env"]) == set(numerics.ENV_KEYS)
    assert numerics.fingerprint() == values  # computed once per process


def test_the_same_numerics_give_the_same_id_whatever_was_imported_first():
    # OpenCV loads an OpenBLAS of its own, which computes no outcome
    assert fingerprint_of(first="import cv2")["id"] == fingerprint_of()["id"]


def test_other_kernels_give_another_fingerprint_that_says_what_changed():
    # the CPU's own kernels, whatever this test process runs under (CI's second kernel set)
    here = fingerprint_of({"OPENBLAS_CORETYPE": None})
    kernel = "Prescott" if any("Sandybridge" in lib for lib in here["blas"]) else "Sandybridge"
    other = fingerprint_of({"OPENBLAS_CORETYPE": kernel})
    assert other["id"] != here["id"]
    assert all(kernel in lib for lib in other["blas"])
    changes = numerics.fingerprint_changes(here, other)
    assert changes[0].startswith("blas: [") and kernel in changes[0]
    assert changes[-1].startswith("OPENBLAS_CORETYPE: ") and changes[-1].endswith(kernel)
    assert numerics.fingerprint_changes(None, other) == [
        "recorded numerics unknown (written by an icpi without fingerprints)"
    ]
    assert f"OPENBLAS_CORETYPE={kernel}" in numerics.describe(other)


def test_outcome_differences_against_a_tolerance():
    same = numerics.outcome_difference(0.5, [0.1, -0.2], 0.5, [0.1, -0.2])
    assert same.identical and same.within(numerics.EXACT)
    near = numerics.outcome_difference(0.5 + 3e-13, [0.1, -0.2], 0.5, [0.1, -0.2 + 1e-12])
    assert not near.identical and near.largest == pytest.approx(1e-12, rel=1e-3)
    assert near.within(numerics.Tolerance(1e-11)) and not near.within(numerics.Tolerance(1e-13))
    assert not near.within(numerics.EXACT)
    assert numerics.max_difference([1.0, 2.0], [1.0]) == float("inf")
    assert numerics.max_difference([np.nan], [np.nan]) == 0.0
    assert numerics.max_difference([np.inf], [1.0]) == float("inf")
    with pytest.raises(ValueError, match="finite number >= 0"):
        numerics.Tolerance(-1.0)
