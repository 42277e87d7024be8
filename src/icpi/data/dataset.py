"""Policy-improvement datasets D = {(theta, s_1..T, delta_theta)} (paper Sec. 4, Eq. 4).

File format (``.npz``, a zip of ``.npy`` arrays, version ``FORMAT_VERSION``; docs/datasets.md),
N examples, policy dimension d, state dimension k (2 for every shipped task):

=================  ============  ==========================================================
array              shape         meaning
=================  ============  ==========================================================
``header``         ()            JSON object (see below)
``theta``          (N, d)        executed policy theta (task units, see the task's space)
``error``          (N, k)        rollout error e = s_t - tau_g (Sec. 4.2)
``delta``          (N, d)        label delta_theta = theta* - theta
``theta_star``     (N, d)        the best policy found for the example's instance
``cost``           (N,)          C_tau(theta) of the rollout, >= 0
``goal``           (N, k)        tau_g of the example's instance
``instance_seed``  (N,)          seed (integer >= 0) of the instance the example comes from
``states``         (M, k)        all state trajectories, concatenated
``state_offsets``  (N + 1,)      example i's trajectory is states[offsets[i]:offsets[i+1]]
=================  ============  ==========================================================

Float arrays are float64, ``instance_seed`` and ``state_offsets`` int64. The header holds
``format_version`` (int), ``task`` and ``task_version`` (non-empty strings), ``n_examples``
(int, = N), ``meta`` (a JSON object: how the dataset was built, see `ImprovementDataset.meta`)
and ``sha256``: the hex SHA-256 of every array (name, dtype, shape and bytes, in the order
above) and of the rest of the header (canonical JSON), see `content_sha256`.

Loading refuses, with one `DatasetError` naming the file and the problem: a file that is not
a readable zip of exactly these arrays, another format version, a header that is not such an
object, a checksum that does not match (any changed bit of content), and content that breaks
the table above (shapes that disagree, non-finite values anywhere, a negative cost or seed,
offsets that are not strictly increasing from 0 to M). A load that succeeds returns exactly
the arrays that were saved.

Version history: 1, no checksum and a flat header (files of version 1 are refused: every
shipped dataset was rebuilt as version 2, and ``icpi dataset build`` rebuilds any other);
2, ``sha256``, ``n_examples``, ``meta`` with ``builder`` and ``settings``.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from icpi.errors import InputError, storage_error, write_atomically

FORMAT_VERSION = 2
#: per-example arrays, in checksum order after the states
_ARRAYS = ("theta", "error", "delta", "theta_star", "cost", "goal", "instance_seed")
#: every array of a file, in checksum order
_FILE_ARRAYS = ("header", "states", "state_offsets", *_ARRAYS)
_POLICY_ARRAYS = ("theta", "delta", "theta_star")
_STATE_ARRAYS = ("error", "goal")
#: the header's keys and their JSON types
_HEADER_KEYS: dict[str, type] = {
    "format_version": int,
    "task": str,
    "task_version": str,
    "n_examples": int,
    "meta": dict,
    "sha256": str,
}
#: the keys every `ImprovementDataset.meta` holds, and their types
META_KEYS: dict[str, type] = {"builder": str, "settings": dict}
#: `meta` of a dataset made in memory without saying how
UNSPECIFIED_META = {"builder": "unspecified", "settings": {}}


class DatasetError(InputError):
    """A dataset file that is missing, corrupted, of another version or inconsistent."""


def _rebuild_hint(task: object = None, path: str | Path | None = None) -> str:
    name = task if isinstance(task, str) and task else "TASK"
    out = f" --out {path}" if path is not None else ""
    return (
        f"rebuild it with `icpi dataset build --task {name}{out}` (a dataset gathered on a "
        f"real system: with `icpi dataset collect --task {name}{out} ...`)"
    )


@dataclass
class ImprovementDataset:
    """In-memory policy-improvement dataset; see the module docstring for the file layout.

    Construction converts the arrays to float64 (``instance_seed`` to int64) and validates
    them (`validate`); ``save`` validates again, so a dataset changed in place after
    construction is checked before it is written.

    `meta` says how the dataset was built. It always holds ``builder`` (the dotted name of the
    function that built it, e.g. ``"icpi.data.build.build_dataset"``) and ``settings`` (a JSON
    object of that builder's arguments, enough to build the dataset again); builders add what
    they measured (e.g. ``stats``, ``build_seconds``, ``created`` as UTC ISO 8601). Every value
    must be JSON (no NaN). A dataset made by hand without a `meta` gets `UNSPECIFIED_META`.
    """

    task: str
    task_version: str
    theta: np.ndarray
    error: np.ndarray
    delta: np.ndarray
    theta_star: np.ndarray
    cost: np.ndarray
    goal: np.ndarray
    instance_seed: np.ndarray
    states: list[np.ndarray]
    meta: dict = field(default_factory=lambda: dict(UNSPECIFIED_META, settings={}))

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Convert the arrays (float64; seeds int64), then check names, shapes, finiteness,
        signs and `meta`; raise `DatasetError` naming the first problem."""
        for name in _ARRAYS:
            setattr(self, name, _as_array(name, getattr(self, name)))
        if not isinstance(self.states, (list, tuple)):
            raise DatasetError(
                f"states must be a list of (T, k) arrays, one per example, got "
                f"{type(self.states).__name__}"
            )
        self.states = [_as_array(f"states[{i}]", s) for i, s in enumerate(self.states)]
        for name in ("task", "task_version"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise DatasetError(f"{name} must be a non-empty string, got {value!r}")
        _check_meta(self.meta)
        n = len(self.theta) if self.theta.ndim >= 1 else -1
        if n < 1:
            raise DatasetError(f"theta must be an (N, d) array with N >= 1, got {self.theta.shape}")
        shapes = {name: getattr(self, name).shape for name in _ARRAYS}
        d = shapes["theta"][1] if len(shapes["theta"]) == 2 else 0
        k = shapes["error"][1] if len(shapes["error"]) == 2 else 0
        expected = {
            **{name: (n, d) for name in _POLICY_ARRAYS},
            **{name: (n, k) for name in _STATE_ARRAYS},
            "cost": (n,),
            "instance_seed": (n,),
        }
        if d < 1 or k < 1 or any(shapes[name] != shape for name, shape in expected.items()):
            raise DatasetError(
                "arrays disagree in shape: expected theta, delta, theta_star (N, d), error, "
                f"goal (N, k), cost, instance_seed (N,) with N, d, k >= 1; got {shapes}"
            )
        if len(self.states) != n:
            raise DatasetError(f"states has {len(self.states)} trajectories for {n} examples")
        for i, s in enumerate(self.states):
            if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] != k:
                raise DatasetError(
                    f"states[{i}] has shape {s.shape}, expected (T, {k}) with T >= 1"
                )
            if not np.all(np.isfinite(s)):
                raise DatasetError(f"states[{i}] (example {i}) has non-finite values")
        for name in _ARRAYS:
            value = getattr(self, name)
            if name == "instance_seed":
                if np.any(value < 0):
                    raise DatasetError(f"instance_seed must be >= 0, got minimum {value.min()}")
            elif not np.all(np.isfinite(value)):
                bad = np.argwhere(~np.isfinite(value))[0].tolist()
                raise DatasetError(f"{name} has non-finite values (first at index {bad})")
        if np.any(self.cost < 0):
            raise DatasetError(f"cost must be >= 0, got a minimum of {self.cost.min()}")

    def __len__(self) -> int:
        return len(self.theta)

    @property
    def inputs(self) -> np.ndarray:
        """The KNN key v = [theta, e] of every example (Sec. 4.3), shape (N, d + k)."""
        return np.hstack([self.theta, self.error])

    @property
    def training_seeds(self) -> set[int]:
        return {int(s) for s in np.unique(self.instance_seed)}

    def summary(self) -> list[tuple[str, str]]:
        """What the dataset holds, as (label, value) rows (``icpi dataset show``): task and
        version, size, training seeds, the ranges of theta, delta theta and error, the cost
        and every entry of `meta` (nested keys joined by dots)."""
        seeds = sorted(self.training_seeds)
        rows = [
            ("task", f"{self.task} (version {self.task_version})"),
            ("examples", str(len(self))),
            ("training instances", f"{len(seeds)} (seeds {seeds[0]}..{seeds[-1]})"),
        ]
        for label, values in (("theta", self.theta), ("delta theta", self.delta),
                              ("error", self.error)):  # fmt: skip
            lo, hi = np.min(values, axis=0), np.max(values, axis=0)
            ranges = ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in zip(lo, hi, strict=True))
            rows.append((f"{label} range", ranges))
        rows.append(("cost", f"min {self.cost.min():.4f}, median {np.median(self.cost):.4f}, "
                             f"max {self.cost.max():.4f}"))  # fmt: skip
        rows.append(("format", f"version {FORMAT_VERSION}, content sha256 verified"))
        return rows + [(key, str(value)) for key, value in _flat_items(self.meta)]

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's arrays (without the header), as `save` writes them."""
        lengths = [len(s) for s in self.states]
        return {
            "states": np.concatenate(self.states).astype(np.float64),
            "state_offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            **{name: getattr(self, name) for name in _ARRAYS},
        }

    def save(self, path: str | Path) -> Path:
        """Validate, then write the dataset to `path` atomically (temporary file, rename)."""
        self.validate()
        path = Path(path)
        kept = f"{path} is unchanged (the dataset was not saved)"
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise storage_error(exc, path, kept) from None
        arrays = self.arrays()
        header: dict[str, Any] = {
            "format_version": FORMAT_VERSION,
            "task": self.task,
            "task_version": self.task_version,
            "n_examples": len(self),
            "meta": self.meta,
        }
        header["sha256"] = content_sha256(header, arrays)
        write_atomically(
            path,
            lambda fh: np.savez_compressed(fh, header=np.array(_canonical(header)), **arrays),
            kept=kept,
        )
        return path


def _flat_items(mapping: dict, prefix: str = "") -> list[tuple[str, object]]:
    """("settings.search.tol", 0.005)-style rows of a nested dict, keys sorted."""
    rows: list[tuple[str, object]] = []
    for key, value in sorted(mapping.items()):
        if isinstance(value, dict) and value:
            rows += _flat_items(value, f"{prefix}{key}.")
        else:
            rows.append((f"{prefix}{key}", value))
    return rows


def _as_array(name: str, value: object) -> np.ndarray:
    """`value` as float64 (int64 for seeds); refuse text, objects, booleans, complex numbers."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{name} is not an array of numbers: {exc}") from exc
    if name == "instance_seed":
        if array.dtype.kind not in "iu":
            raise DatasetError(f"instance_seed must be integers, got dtype {array.dtype}")
        return array.astype(np.int64, copy=False)
    if array.dtype.kind not in "iuf":
        raise DatasetError(f"{name} must be real numbers, got dtype {array.dtype}")
    return array.astype(np.float64, copy=False)


def _check_meta(meta: object) -> None:
    if not isinstance(meta, dict):
        raise DatasetError(f"meta must be a JSON object (dict), got {type(meta).__name__}")
    for key, kind in META_KEYS.items():
        if not isinstance(meta.get(key), kind):
            raise DatasetError(
                f"meta must hold {key!r} as a {kind.__name__} (how the dataset was built), got "
                f"{meta.get(key)!r}"
            )
    if not meta["builder"]:
        raise DatasetError("meta['builder'] must name the function that built the dataset")
    try:
        _canonical(meta)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"meta must hold JSON values only (no NaN): {exc}") from exc


def _canonical(obj: object) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def content_sha256(header: dict, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) of a dataset's content: the header without ``sha256`` as canonical JSON,
    then each array of `_FILE_ARRAYS` (after the header) as name, dtype, shape and C-order
    bytes."""
    digest = hashlib.sha256()
    rest = {k: v for k, v in header.items() if k != "sha256"}
    digest.update(_canonical(rest).encode())
    for name in _FILE_ARRAYS[1:]:
        array = np.asarray(arrays[name])
        digest.update(f"\0{name}\0{array.dtype.str}\0{array.shape}\0".encode())
        digest.update(array.tobytes(order="C"))
    return digest.hexdigest()


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the zip at `path`, each member read to its end (so its CRC is checked)."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            expected = {f"{name}.npy" for name in _FILE_ARRAYS}
            if sorted(names) != sorted(expected):
                raise DatasetError(
                    f"dataset file {path} holds {sorted(names)}, expected exactly "
                    f"{sorted(expected)}; {_rebuild_hint(path=path)}"
                )
            arrays = {}
            for name in names:
                with zf.open(name) as fh:
                    arrays[name[: -len(".npy")]] = np.lib.format.read_array(fh, allow_pickle=False)
                    if fh.read(1):
                        raise ValueError(f"{name} has bytes after its array")
    except DatasetError:
        raise
    except Exception as exc:
        # The bytes are untrusted and everything in this block only parses them, so every
        # failure is the file's: a corrupt zip or deflate stream (BadZipFile, zlib.error,
        # EOFError), a flag bit read as an unsupported compression or as encryption
        # (NotImplementedError, RuntimeError), a garbled .npy header (ValueError,
        # SyntaxError, UnicodeDecodeError), a size field read as huge (MemoryError), ...
        raise DatasetError(
            f"dataset file {path} is corrupted, truncated or not an icpi dataset "
            f"({_qualified(type(exc))}: {exc}); {_rebuild_hint(path=path)}"
        ) from exc
    return arrays


def _qualified(kind: type) -> str:
    module = kind.__module__
    return kind.__qualname__ if module == "builtins" else f"{module}.{kind.__qualname__}"


def _read_header(path: Path, array: np.ndarray) -> dict:
    if array.shape != () or array.dtype.kind != "U":
        raise DatasetError(f"dataset file {path} has a header that is not one JSON string")

    def refuse_constant(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    try:
        header = json.loads(str(array), parse_constant=refuse_constant)
        _canonical(header)  # e.g. 1e400 parses as inf, which JSON cannot hold
    except (ValueError, RecursionError) as exc:
        raise DatasetError(f"dataset file {path} has an unreadable header: {exc}") from exc
    if not isinstance(header, dict):
        raise DatasetError(
            f"dataset file {path} has a header that is a JSON {type(header).__name__}, not an "
            f"object with keys {sorted(_HEADER_KEYS)}"
        )
    version = header.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        raise DatasetError(
            f"dataset file {path} has format version {version!r}; this icpi reads version "
            f"{FORMAT_VERSION} only; {_rebuild_hint(header.get('task'), path)}"
        )
    for key, kind in _HEADER_KEYS.items():
        value = header.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise DatasetError(
                f"dataset file {path} has a header without {key!r} as a JSON "
                f"{kind.__name__.replace('dict', 'object')} (got {value!r})"
            )
    extra = sorted(set(header) - set(_HEADER_KEYS))
    if extra:
        raise DatasetError(f"dataset file {path} has unknown header keys {extra}")
    return header


def load(path: str | Path) -> ImprovementDataset:
    """Read a dataset file, refusing anything missing, corrupted, foreign or malformed."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"dataset file {path} does not exist; {_rebuild_hint(path=path)}")
    arrays = _read_arrays(path)
    header = _read_header(path, arrays.pop("header"))
    if content_sha256(header, arrays) != header["sha256"]:
        raise DatasetError(
            f"dataset file {path} fails its integrity check (the SHA-256 of its content differs "
            f"from the header's): it is corrupted or was edited; "
            f"{_rebuild_hint(header['task'], path)}"
        )
    try:
        states = _split_states(arrays["states"], arrays["state_offsets"], header["n_examples"])
        return ImprovementDataset(
            task=header["task"],
            task_version=header["task_version"],
            states=states,
            meta=header["meta"],
            **{name: arrays[name] for name in _ARRAYS},
        )
    except DatasetError as exc:
        raise DatasetError(f"dataset file {path}: {exc}") from exc


def _split_states(flat: np.ndarray, offsets: np.ndarray, n: int) -> list[np.ndarray]:
    if flat.ndim != 2 or flat.dtype.kind != "f":
        raise DatasetError(f"states must be an (M, k) float array, got {flat.dtype} {flat.shape}")
    if offsets.ndim != 1 or offsets.dtype.kind not in "iu" or len(offsets) != n + 1:
        raise DatasetError(
            f"state_offsets must be {n + 1} integers (n_examples + 1), got {offsets.dtype} "
            f"{offsets.shape}"
        )
    steps = np.diff(offsets)
    if offsets[0] != 0 or offsets[-1] != len(flat) or np.any(steps <= 0):
        where = (
            f", first not rising at index {int(np.argmax(steps <= 0)) + 1}"
            if np.any(steps <= 0)
            else ""
        )
        raise DatasetError(
            f"state_offsets must rise strictly from 0 to {len(flat)} (the number of states), "
            f"got {offsets[0]} .. {offsets[-1]}{where}"
        )
    return [flat[a:b] for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist(), strict=True)]


def shipped_path(task: str) -> Path:
    """Where the dataset shipped with the package for `task` lives."""
    return Path(str(resources.files("icpi.data").joinpath("files", f"{task}.npz")))


#: the environment variable that overrides `data_dir`
DATA_DIR_ENV = "ICPI_DATA_DIR"


def data_dir() -> Path:
    """Where ``icpi dataset build`` saves datasets by default: ``$ICPI_DATA_DIR``, else the
    platform's user data directory + ``icpi/datasets`` (``$XDG_DATA_HOME`` or
    ``~/.local/share`` on Linux, ``~/Library/Application Support`` on macOS,
    ``%LOCALAPPDATA%`` on Windows). Never inside the installed package."""
    env = os.environ.get(DATA_DIR_ENV, "").strip()
    if env:
        return Path(env).expanduser().resolve()
    home = Path.home()
    if sys.platform == "darwin":
        base = home / "Library" / "Application Support"
    elif os.name == "nt":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_DATA_HOME") or home / ".local" / "share")
    return base / "icpi" / "datasets"


def user_path(task: str) -> Path:
    """Where ``icpi dataset build --task TASK`` saves TASK's dataset by default."""
    return data_dir() / f"{task}.npz"


def default_path(task: str) -> Path | None:
    """The dataset a task uses when none is given: the shipped one, else the one in the user
    data directory (`user_path`), else None."""
    for path in (shipped_path(task), user_path(task)):
        if path.is_file():
            return path
    return None


def load_for(
    task_name: str, task_version: str, path: str | Path | None = None
) -> ImprovementDataset:
    """Load the dataset for a task (its `default_path` unless `path` is given) and check it
    fits."""
    if path is None:
        path = default_path(task_name)
        if path is None:
            raise DatasetError(
                f"task {task_name!r} has no dataset: none is shipped, and none is in "
                f"{user_path(task_name)}; build one with `icpi dataset build --task "
                f"{task_name}` (saved there), or pass --dataset FILE"
            )
    dataset = load(path)
    if dataset.task != task_name:
        raise DatasetError(f"dataset {path} is for task {dataset.task!r}, not {task_name!r}")
    if dataset.task_version != task_version:
        raise DatasetError(
            f"dataset {path} for {task_name!r} was built with task version "
            f"{dataset.task_version!r}, the task is now version {task_version!r}; "
            f"{_rebuild_hint(task_name, path)}"
        )
    return dataset


class ExampleRows:
    """A dataset gathered one example at a time (the builders' accumulator).

    `add` takes a rollout (its theta, e, cost and states s_0..s_T) with its label theta* on the
    instance `instance_seed`; delta = theta* - theta. `goal` is the example's goal tau_g, the
    rollout's own unless a builder relabels it (hindsight, paper Sec. 4.4).
    """

    def __init__(self) -> None:
        self._rows: dict[str, list] = {name: [] for name in (*_ARRAYS, "states")}

    def __len__(self) -> int:
        return len(self._rows["cost"])

    def add(
        self,
        rollout: Any,
        theta_star: np.ndarray,
        instance_seed: int,
        goal: np.ndarray | None = None,
    ) -> None:
        rows = self._rows
        rows["theta"].append(rollout.theta)
        rows["error"].append(rollout.error)
        rows["delta"].append(theta_star - rollout.theta)
        rows["theta_star"].append(theta_star)
        rows["cost"].append(rollout.cost)
        rows["goal"].append(rollout.goal if goal is None else goal)
        rows["instance_seed"].append(instance_seed)
        rows["states"].append(np.asarray(rollout.states, dtype=float))

    @property
    def costs(self) -> np.ndarray:
        """The cost of every example so far (task units)."""
        return np.asarray(self._rows["cost"], dtype=float)

    def dataset(self, task: str, task_version: str, meta: dict) -> ImprovementDataset:
        """The examples as a validated dataset of `task` at `task_version`."""
        arrays = {
            name: np.asarray(self._rows[name], dtype=np.int64 if name == "instance_seed" else float)
            for name in _ARRAYS
        }
        return ImprovementDataset(
            task=task, task_version=task_version, states=list(self._rows["states"]), meta=meta,
            **arrays,
        )  # fmt: skip
