"""The numerics a process computes with, and how far two executions of a policy may differ.

Bit-for-bit equality holds on one machine with one lock of the dependencies. Across CPUs,
BLAS kernels or library versions the same rollout rounds differently (OpenBLAS picks its
kernels by CPU, numpy dispatches its loops by CPU features, glibc's and MuJoCo's maths differ
by version), so icpi compares outcomes made elsewhere within a task's measured
:class:`Tolerance` (``Task.outcome_tolerance``) and never with ``==``
(docs/reproducibility.md).

:func:`fingerprint` describes the numerics of this process: CPU and its SIMD features, libc,
Python, numpy, the BLAS libraries in use (with the kernel set OpenBLAS chose), MuJoCo, and the
environment variables that change them. Two processes with the same fingerprint ``id``
compute the same bits; a run records the fingerprint of the process behind every record.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

#: environment variables that change the numerics (kernels, dispatched loops, GL renderer)
ENV_KEYS = (
    "OPENBLAS_CORETYPE",
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
    "MUJOCO_GL",
)


@dataclass(frozen=True)
class Tolerance:
    """How far two executions of one policy on one instance may differ and still count as the
    same outcome: ``|a - b| <= atol`` (the task's cost unit: m, px) for the cost, every error
    component and every tracked state coordinate.

    `atol` is chosen per task from measured spreads across BLAS kernels, CPU features and
    timestep-sized perturbations, with a margin (docs/reproducibility.md); it stays far below
    the change any physics change makes (a 1 % friction change moves a slide by millimetres).
    """

    atol: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.atol) and self.atol >= 0):
            raise ValueError(f"a tolerance must be a finite number >= 0, got {self.atol!r}")

    def describe(self, unit: str = "") -> str:
        return f"{self.atol:g} {unit}".rstrip() if self.atol else "bit for bit"


#: no difference at all (a task that declares no tolerance)
EXACT = Tolerance(0.0)


def max_difference(a: Any, b: Any) -> float:
    """The largest absolute difference of two equally shaped arrays of numbers (inf when the
    shapes differ, or when only one side is finite)."""
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.shape != y.shape:
        return float("inf")
    if x.size == 0:
        return 0.0
    same = (x == y) | (np.isnan(x) & np.isnan(y))
    with np.errstate(invalid="ignore"):
        gap = np.where(same, 0.0, np.abs(x - y))
    gap[np.isnan(gap)] = np.inf  # one side NaN, or inf - inf
    return float(gap.max())


@dataclass(frozen=True)
class OutcomeDifference:
    """How far a re-executed outcome is from a recorded one (task units)."""

    cost: float
    error: float
    #: whether every value is identical (same bits)
    identical: bool

    @property
    def largest(self) -> float:
        return max(self.cost, self.error)

    def within(self, tolerance: Tolerance) -> bool:
        return self.identical or self.largest <= tolerance.atol


def outcome_difference(
    cost: float, error: Sequence[float], recorded_cost: float, recorded_error: Sequence[float]
) -> OutcomeDifference:
    """The difference of an outcome (cost, error) from a recorded one."""
    d_cost = max_difference(cost, recorded_cost)
    d_error = max_difference(error, recorded_error)
    return OutcomeDifference(d_cost, d_error, d_cost == 0.0 and d_error == 0.0)


# ------------------------------------------------------------------------- the fingerprint


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() in ("model name", "Model", "cpu model"):
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _simd() -> str:
    """numpy's dispatched CPU feature groups in use (e.g. "X86_V3"), after its baseline."""
    try:
        from numpy._core._multiarray_umath import (
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:  # pragma: no cover - a numpy without these internals
        return "unknown"
    found = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
    return "+".join([*__cpu_baseline__[-1:], *found]) or "none"


def _blas_owner(path: str) -> str | None:
    """The installed package a BLAS library came with (its folder under site-packages, e.g.
    "numpy.libs"), or None for a library outside site-packages (a system BLAS)."""
    parts = Path(path).parts
    for marker in ("site-packages", "dist-packages"):
        if marker in parts and parts.index(marker) + 1 < len(parts):
            return parts[parts.index(marker) + 1]
    return None


def _blas() -> list[str]:
    """numpy's and scipy's BLAS libraries (scipy's splines solve through it), each with the
    kernel set it runs. Libraries another wheel bundles for itself (OpenCV ships its own
    OpenBLAS) are left out: they compute no outcome, and whether one is loaded yet depends on
    what the process imported."""
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS

    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return [str(np.show_config(mode="dicts")["Build Dependencies"]["blas"].get("name"))]
    found = set()
    for lib in threadpool_info():
        if lib.get("user_api") != "blas":
            continue
        owner = _blas_owner(str(lib.get("filepath", "")))
        if owner is not None and not owner.lower().startswith(("numpy", "scipy")):
            continue
        found.add(
            f"{lib.get('internal_api')} {lib.get('version')} {lib.get('architecture')} "
            f"({owner or 'system'})"
        )
    return sorted(found)


def _mujoco() -> str:
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dependency
        return "none"
    return str(mujoco.__version__)


def fingerprint_id(values: Mapping[str, Any]) -> str:
    """A short digest of a fingerprint's values (without its ``id``)."""
    body = {k: v for k, v in values.items() if k != "id"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _fingerprint() -> dict[str, Any]:
    # importing this module imported `icpi.tasks`, which sets MUJOCO_GL when it is unset
    libc, libc_version = platform.libc_ver()
    values: dict[str, Any] = {
        "machine": f"{platform.machine()} {platform.system()}",
        "cpu": _cpu_model(),
        "simd": _simd(),
        "libc": f"{libc} {libc_version}".strip() or "unknown",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "blas": _blas(),
        "mujoco": _mujoco(),
        "env": {key: os.environ.get(key) for key in ENV_KEYS},
    }
    return {"id": fingerprint_id(values), **values}


@cache
def _cached() -> str:
    return json.dumps(_fingerprint())


def fingerprint() -> dict[str, Any]:
    """The numerics of this process (computed once per process): ``id`` (12 hex digits of
    the rest), ``machine``, ``cpu``, ``simd`` (numpy's CPU feature groups in use), ``libc``,
    ``python``, ``numpy``, ``blas`` (each loaded BLAS library: version, kernel set and the
    package that ships it), ``mujoco`` and ``env`` (the variables of :data:`ENV_KEYS`, null
    when unset)."""
    return json.loads(_cached())


def is_fingerprint(value: Any) -> bool:
    """Whether `value` looks like a :func:`fingerprint` (a JSON object with a string id)."""
    return isinstance(value, dict) and isinstance(value.get("id"), str) and bool(value["id"])


def fingerprint_changes(old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> list[str]:
    """What differs between two fingerprints, one "key: old -> new" each (the ``id`` aside);
    a missing `old` (a record written before fingerprints) is one entry saying so."""
    if old is None:
        return ["recorded numerics unknown (written by an icpi without fingerprints)"]
    changes = []
    order = ["cpu", "simd", "blas", "numpy", "mujoco", "libc", "python", "machine"]
    keys = (set(old) | set(new)) - {"id", "env"}
    for key in sorted(keys, key=lambda k: (order.index(k) if k in order else len(order), k)):
        if old.get(key) != new.get(key):
            changes.append(f"{key}: {_text(old.get(key))} -> {_text(new.get(key))}")
    old_env, new_env = old.get("env") or {}, new.get("env") or {}
    for key in sorted(set(old_env) | set(new_env)):
        before, after = old_env.get(key) or "unset", new_env.get(key) or "unset"
        if before != after:
            changes.append(f"{key}: {before} -> {after}")
    return changes


def _text(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(map(str, value)) + "]"
    return "unknown" if value is None else str(value)


def describe(values: Mapping[str, Any]) -> str:
    """One line naming a fingerprint: id, CPU, SIMD, numpy, BLAS kernels, MuJoCo, libc and
    the environment variables set (what it holds of them)."""
    env = [f"{k}={v}" for k, v in (values.get("env") or {}).items() if v]
    parts = [
        values.get("cpu"),
        values.get("simd"),
        f"numpy {values['numpy']}" if values.get("numpy") else None,
        "BLAS " + "; ".join(values["blas"]) if values.get("blas") else None,
        f"MuJoCo {values['mujoco']}" if values.get("mujoco") else None,
        values.get("libc"),
        *env,
    ]
    return f"{values.get('id')} ({', '.join(str(p) for p in parts if p)})"
