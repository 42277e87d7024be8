"""The result store of a benchmark run: one folder, a config and one JSON line per iteration.

A run folder holds

* ``config.json`` -- what was asked for (written by :func:`icpi.experiments.config.make_config`;
  fields below). All keys but the informative ones (``created``, ``dataset_files``,
  ``cost_units``, ``format``, ``executor``, ``cache``) must be equal for a run to be resumed.
* ``results.jsonl`` -- one JSON object per executed iteration (fields below), appended,
  flushed and fsynced as soon as the iteration is done, so a killed run loses at most the
  iterations in flight.
* the report's files (``table.md``, ``table.csv``, ... -- :mod:`icpi.report.tables`);
* ``run.lock`` -- the lock the run writing the folder holds (:mod:`icpi.experiments.locks`);
* ``executions.jsonl`` -- for a real system, every executor call's intent and outcome
  (:mod:`icpi.experiments.executions`).

Both files are checked on read against the schemas below (:data:`RECORD_SCHEMA`,
:data:`CONFIG_SCHEMA`, the one place the formats are written down: the tables here are
generated from them, and the writer checks every record against the same schema). A missing
key, a value of the wrong type, a line that is not a JSON object or a float that strict JSON
cannot hold (NaN) is one :class:`StoreError` naming the file, the line and the key. Keys the
schema does not know are kept as they are.

Formats. Format 3 (this version) came with chat models and numerics fingerprints. The spec
``openai:MODEL`` now selects the chat API and ``openai-text:MODEL`` raw completion, each record
says which API its model was asked through (``api``) and its own format (``format``), and the
config records the chat system message (``system``), the request parameters never sent
(``omit_params``) and the start policies the run was given (``theta_0``, ``--theta0``). Each
record also gives the numerics fingerprint of the process that executed
its rollout (``numerics``, :func:`icpi.tasks.numerics.fingerprint`) and, on the first record an
episode writes after it was replayed on other numerics, what the replay found (``replay``;
docs/reproducibility.md). In formats 1 and 2 ``openai:MODEL`` was raw completion: their configs
and records read it as ``openai-text:MODEL`` (and ``api`` as that spec selects), so an old
folder resumes with the API it used and its report names it; they had no system message
and omitted nothing, and started every task from its own ``theta_0`` (a config without
``theta_0`` reads as {}); their records read with ``numerics`` and ``replay`` null: numerics
unknown, so a resume compares their outcomes within the task's tolerance, as for any other
numerics. Format 2 gave each record the method's own request (``requested_theta``,
``clipped``) and, beside it, what the rollout was handed (``rollout_requested_theta``,
``rollout_clipped``). Format 1 (the first release) had only ``requested_theta`` and
``clipped``, and they described the rollout's input; a format-1 record is read with the
method's request taken from its ``proposal`` info (``requested_theta``, recorded by every
method that clips its own request) when there is one. A format-1 config had one ``model``
instead of ``models`` and no ``options``. Old run folders are read (and resumed) through these
rules, one format after the other; nothing is rewritten (records appended on resume are format
3, and a reader tells them apart by their ``format`` key). A folder of format 3 is refused by an
icpi that reads only formats 1-2.

Three config keys came later (in format 3; a folder of any format written before them reads
as follows): ``task_sources`` (where each task came from: built in, a plugin's entry point, a
module) is absent, and resume then does not compare it (the tasks are found by name, as
then); ``cache`` (the response cache directory) is absent, and being informative it is never
compared; ``dataset_files`` held paths as given (relative to the directory the run was started
from) where it now holds absolute ones: resume looks a relative path up from the current
directory, then beside the run folder, then among the default datasets (shipped, and the
user data directory), taking only a file whose sha256 is the recorded one
(:func:`icpi.experiments.settings.locate_datasets`).

Floats are written with Python's shortest round-trip repr, so a value read back is the value
that was written, bit for bit (resume relies on this). The file is strict JSON: a
non-finite float (in a method's request, ``proposal`` or ``rollout_info``) is written as the
string ``"nan"``, ``"inf"`` or ``"-inf"``.

A last line without its newline, or one that is not valid JSON, is what a run killed
mid-write leaves; :func:`read_results` drops it with a warning and :meth:`ResultWriter.open`
cuts it off before appending. A bad line anywhere else is corruption and is refused.

Record format (one line of ``results.jsonl``); units are the task's (``icpi tasks``; cost and
error in ``config["cost_units"]``):

{record_table}

Config format (``config.json``):

{config_table}
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from icpi.errors import InputError, storage_error, write_atomically
from icpi.tasks.numerics import is_fingerprint

CONFIG_FILE = "config.json"
RESULTS_FILE = "results.jsonl"
#: the record and config format written by this version (see the module docstring)
FORMAT = 3
#: spec prefixes renamed in format 3: before it, ``openai:`` was raw completion
RENAMED_SPEC_PREFIXES = {"openai:": "openai-text:"}


class StoreError(InputError):
    """A results file or run folder that cannot be read or does not match the request."""


class TruncatedLineWarning(UserWarning):
    """The last line of a results file was cut off (a run killed mid-write) and is ignored."""


# ----------------------------------------------------------------------------- the schema


@dataclass(frozen=True)
class Kind:
    """A JSON value type of the schema: how the tables write it, and its test."""

    text: str
    accepts: Callable[[Any], bool]

    def __or__(self, other: Kind) -> Kind:
        return Kind(f"{self.text} | {other.text}", lambda v: self.accepts(v) or other.accepts(v))


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_float(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_name(v: Any) -> bool:
    return isinstance(v, str) and bool(v)


def _list_of(item: Callable[[Any], bool], *, nonempty: bool = True) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, list) and (bool(v) or not nonempty) and all(map(item, v))


def _dict_of(item: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: (
        isinstance(v, dict) and all(isinstance(k, str) and item(x) for k, x in v.items())
    )


NULL = Kind("null", lambda v: v is None)
STR = Kind("str", lambda v: isinstance(v, str))
NAME = Kind("str", _is_name)
BOOL = Kind("bool", lambda v: isinstance(v, bool))
COUNT = Kind("int >= 0", lambda v: _is_int(v) and v >= 0)
POSITIVE = Kind("int >= 1", lambda v: _is_int(v) and v >= 1)
FLOAT = Kind("float", _is_float)
SECONDS = Kind("float >= 0", lambda v: _is_float(v) and v >= 0)
VECTOR = Kind("[float]", _list_of(_is_float))
#: a policy as asked for: numbers; a non-finite one as "nan"/"inf"/"-inf" and anything else
#: that is no number (a method's bad output) as its repr
REQUEST = Kind(
    "[float | str]", _list_of(lambda x: _is_float(x) or isinstance(x, str), nonempty=False)
)
TRAJECTORY = Kind("[[float]]", _list_of(_list_of(_is_float)))
FLOAT_MAP = Kind("{str: float}", _dict_of(_is_float))
OBJECT = Kind("object", lambda v: isinstance(v, dict))
NAMES = Kind("[str]", _list_of(_is_name))
MAYBE_NAMES = Kind("[str]", _list_of(_is_name, nonempty=False))
SEEDS = Kind("[int >= 0]", _list_of(lambda x: _is_int(x) and x >= 0))
STR_MAP = Kind("{str: str}", _dict_of(lambda x: isinstance(x, str)))
PATH_MAP = Kind("{str: str | null}", _dict_of(lambda x: x is None or isinstance(x, str)))
OBJECT_MAP = Kind("{str: object | null}", _dict_of(lambda x: x is None or isinstance(x, dict)))
VECTOR_MAP = Kind("{str: [float]}", _dict_of(_list_of(_is_float)))
OPTIONS = Kind("{str: {str: value}}", _dict_of(lambda x: isinstance(x, dict)))
CONSTRAIN = Kind('"auto" | "on" | "off"', lambda v: v in ("auto", "on", "off"))
API = Kind('"chat" | "completions"', lambda v: v in ("chat", "completions"))
FINGERPRINT = Kind("{id: str, ...}", is_fingerprint)


@dataclass(frozen=True)
class Field:
    """One key of a record or config: its type, meaning and the format that added it."""

    name: str
    kind: Kind
    meaning: str
    since: int = 1
    #: False for keys a reader does without (their absence is not an error)
    required: bool = True


RECORD_SCHEMA: tuple[Field, ...] = (
    Field("task", NAME, 'task registry name, e.g. "slide"'),
    Field("method", NAME, 'method registry name, e.g. "knn-5"'),
    Field("model", NAME | NULL, "LLM spec for methods that query a model, else null"),
    Field("instance", COUNT, "seed of the held-out task instance tau"),
    Field(
        "iteration",
        COUNT,
        "0 = executing ``task.theta_0``; 1..K = the method's proposals (K = "
        '``config["iterations"]``)',
    ),
    Field(
        "theta",
        VECTOR | NULL,
        "executed policy (inside the bounds); null when the proposal was no policy at all "
        "(wrong size, non-finite)",
    ),
    Field(
        "requested_theta",
        REQUEST,
        "the policy the *method* asked for, before any clipping (``Proposal.request``; "
        "``theta_0`` at iteration 0)",
    ),
    Field("clipped", BOOL, "whether the method's request was clipped: ``theta`` differs from it"),
    Field(
        "rollout_requested_theta",
        REQUEST,
        "what the rollout was handed (``Proposal.theta``; a method that clips its own request "
        "hands over the clipped one)",
        since=2,
    ),
    Field("rollout_clipped", BOOL, "whether the task clipped the rollout's input", since=2),
    Field("cost", FLOAT | NULL, "C_tau of the rollout; null when the rollout failed"),
    Field("error", VECTOR | NULL, "e = s_t - tau_g (paper Sec. 4.2); null on failure"),
    Field("goal", VECTOR, "tau_g of the instance"),
    Field(
        "best_cost",
        FLOAT | NULL,
        "lowest cost of iterations 0..iteration (null while no rollout has succeeded)",
    ),
    Field("best_iteration", COUNT | NULL, "the iteration that reached ``best_cost`` (earliest)"),
    Field(
        "tau",
        FLOAT_MAP,
        "hidden task parameters of the instance (analysis only; never shown to a method)",
    ),
    Field("failed", BOOL, "the rollout raised (simulation unstable, bad theta)"),
    Field("failure", STR | NULL, '``"ExceptionType: message"`` when ``failed``'),
    Field(
        "proposal",
        OBJECT | NULL,
        "``Proposal.info`` of the method (LLM ``prompt``, ``reply``/``replies``, "
        "``attempts``, ``fallback``...); null at iteration 0 and for methods that record "
        "nothing",
    ),
    Field(
        "rollout_info",
        OBJECT | NULL,
        "the task's ``Rollout.info`` (diagnostics such as simulation steps); null on failure",
    ),
    Field(
        "states",
        TRAJECTORY | NULL,
        "the tracked states s_1..T, kept only for a task that cannot re-execute a rollout "
        "(``Task.deterministic`` False: resume reads the outcome from here); else null",
        since=2,
    ),
    Field("times", VECTOR | NULL, "the times of ``states`` (s), when they are kept", since=2),
    Field(
        "api",
        API | NULL,
        'the API the model was asked through: "chat" (``openai:``) or "completions" (raw: '
        "``embedded``, ``openai-text:``); null for methods without a model (and models of a "
        "custom factory, whose spec names no API)",
        since=3,
    ),
    Field(
        "format",
        Kind("3", lambda v: _is_int(v) and v == 3),
        "the record's format; absent before format 3 (a reader tells formats 1 and 2 apart by "
        "their keys)",
        since=3,
    ),
    Field(
        "numerics",
        FINGERPRINT | NULL,
        "numerics fingerprint of the process that executed the rollout (``id``, CPU, SIMD, "
        "libc, Python, numpy, BLAS kernels, MuJoCo, environment: "
        ":func:`icpi.tasks.numerics.fingerprint`); null in a record of an older format",
        since=3,
    ),
    Field(
        "replay",
        OBJECT | NULL,
        "set on the first record after the episode's earlier records were re-executed on "
        "other numerics than recorded them: ``iterations``, ``numerics`` (this process's id), "
        "``recorded_numerics`` (their ids, null: unknown), ``identical`` (bit-identical ones), "
        "``max_difference`` (cost, error), ``tolerance``, ``unit``; else null",
        since=3,
    ),
    Field("propose_s", SECONDS, "wall time of the proposal (s); 0 at iteration 0"),
    Field("rollout_s", SECONDS, "wall time of the rollout (s)"),
    Field("time", STR, "UTC ISO 8601 time the record was written"),
)

#: every field of a record, in the order written
RECORD_FIELDS = tuple(f.name for f in RECORD_SCHEMA)

CONFIG_SCHEMA: tuple[Field, ...] = (
    Field("tasks", NAMES, "task registry names, in run order"),
    Field("task_versions", STR_MAP, "task -> ``Task.version`` (physics version)"),
    Field("methods", NAMES, "method registry names, in run order"),
    Field(
        "models",
        MAYBE_NAMES,
        "LLM specs; every LLM method runs once per model on the same instances",
        since=2,
    ),
    Field(
        "options",
        OPTIONS,
        "method -> {option: value} given to the method registry's ``make`` (``--option``)",
        since=2,
    ),
    Field(
        "constrain",
        CONSTRAIN,
        "grammar-constrained LLM replies (``--constrain``: auto, on, off); a folder written "
        'before the key existed reads as "off"',
        since=2,
        required=False,
    ),
    Field(
        "theta_0",
        VECTOR_MAP,
        "task -> the start policy of its episodes when the run gave one (``--theta0``); a task "
        "not listed starts from its own ``theta_0`` (the centre of its bounds); a folder "
        "without the key (formats 1 and 2) reads as {} (every task from its own)",
        since=3,
        required=False,
    ),
    Field(
        "system",
        STR | NULL,
        "the system message chat models get before every prompt (``--system``); null: none",
        since=3,
        required=False,
    ),
    Field(
        "omit_params",
        MAYBE_NAMES,
        "request parameters never sent to endpoint models (``--omit-param``), sorted",
        since=3,
        required=False,
    ),
    Field("instances", SEEDS, "seeds of the held-out instances"),
    Field("iterations", POSITIVE, "K, the proposals after theta_0"),
    Field("icpi_version", STR, "version of icpi that started the run"),
    Field(
        "datasets",
        OBJECT_MAP,
        "task -> sha256 of its dataset file, examples and training instances (null: none)",
    ),
    Field(
        "dataset_files",
        PATH_MAP,
        "task -> absolute path of its dataset file (informative: resume finds the file by it, "
        "checked by the sha256 of ``datasets``; see above for folders with relative paths)",
    ),
    Field(
        "task_sources",
        OBJECT_MAP,
        'task -> where it came from: ``{"kind": "builtin" | "entry-point" | "module" | '
        '"registered", "module", "distribution", "version", "entry_point"}`` '
        "(`icpi.tasks.TaskSource`); resume refuses another source (a module task is found "
        "again as MODULE:NAME); absent in folders written before it (not compared then)",
        since=3,
        required=False,
    ),
    Field(
        "cost_units",
        STR_MAP,
        'task -> unit of cost and error ("m", "px"); informative',
        since=2,
        required=False,
    ),
    Field(
        "executor",
        STR | NULL,
        "how a real system's rollouts are executed (``--executor``); informative",
        since=2,
        required=False,
    ),
    Field(
        "cache",
        STR | NULL,
        "the response cache directory the run's models used (null: none); informative",
        since=2,
        required=False,
    ),
    Field("created", STR, "UTC ISO 8601 time the run started (informative)"),
    Field("format", POSITIVE, "format of the folder's files (see above); informative", since=2),
)

#: config keys that are informative only: they may differ when a run is resumed
INFORMATIVE_CONFIG_KEYS = frozenset(
    {"created", "dataset_files", "cost_units", "format", "executor", "cache"}
)
#: config keys compared on resume only when the folder's config holds them (added later
#: within a format: an older folder did not record them)
COMPARED_WHEN_RECORDED = frozenset({"task_sources"})


def schema_table(schema: Sequence[Field]) -> str:
    """The reStructuredText table of a schema (as in this module's docstring)."""
    head = ("field", "type", "meaning")
    rows = [
        (f"``{f.name}``", f.kind.text, f.meaning + (f" (format {f.since})" if f.since > 1 else ""))
        for f in schema
    ]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(3)]
    rule = "  ".join("=" * w for w in widths)

    def line(row: tuple[str, str, str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()

    return "\n".join([rule, line(head), rule, *map(line, rows), rule])


def _shown(value: Any, limit: int = 80) -> str:
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def check_fields(
    where: str, data: Mapping[str, Any], schema: Sequence[Field], fmt: int = FORMAT
) -> None:
    """Refuse `data` unless it holds every required key of format `fmt` with its type.

    `where` names the place ("FILE: line N") in the message, which also names the key, its
    expected type and what was found.
    """
    for field in schema:
        if field.since > fmt:
            continue
        if field.name not in data:
            if field.required:
                raise StoreError(
                    f"{where}: lacks key {field.name!r} ({field.kind.text}: {field.meaning})"
                )
            continue
        value = data[field.name]
        if not field.kind.accepts(value):
            raise StoreError(
                f"{where}: key {field.name!r} must be {field.kind.text}, got {_shown(value)}"
            )


def record_format(record: Mapping[str, Any]) -> int:
    """The newest format whose added keys the record holds (1 when it holds none); a record
    of format 3 and later also says its format."""
    return max((f.since for f in RECORD_SCHEMA if f.name in record), default=1)


def check_record(where: str, record: Any) -> dict:
    """A record read from a file, checked against :data:`RECORD_SCHEMA` and given in the
    current format (an older record is upgraded, see the module docstring)."""
    if not isinstance(record, dict):
        raise StoreError(f"{where}: is not a JSON object but {type(record).__name__}")
    fmt = record_format(record)
    check_fields(where, record, RECORD_SCHEMA, fmt)
    if fmt == 1:
        record = _upgrade_record_1(record)
    if fmt <= 2:
        record = _upgrade_record_2(record)
    return record


def model_api(spec: str | None) -> str | None:
    """The API a model spec selects ("chat", "completions"); None without a model or for a
    spec that names no API (a model built by a custom factory)."""
    if spec is None:
        return None
    from icpi.llm import LLMError, spec_api

    try:
        return spec_api(spec)
    except LLMError:
        return None


def renamed_spec(spec: str) -> str:
    """A model spec of a format 1 or 2 folder in format 3 (``openai:`` -> ``openai-text:``)."""
    for old, new in RENAMED_SPEC_PREFIXES.items():
        if spec.startswith(old):
            return new + spec[len(old) :]
    return spec


def _ordered(record: Mapping[str, Any]) -> dict:
    """The schema's fields in the order written, then any others."""
    ordered = {name: record[name] for name in RECORD_FIELDS}
    return ordered | {k: v for k, v in record.items() if k not in ordered}


def _upgrade_record_2(old: Mapping[str, Any]) -> dict:
    """A format-2 record in format 3: every model of those formats was asked through raw
    completion, and ``openai:`` named it; the numerics that made it are unknown, and it says
    nothing about a replay."""
    record = dict(old)
    model = record.get("model")
    record["model"] = renamed_spec(model) if isinstance(model, str) else model
    record["api"] = model_api(record["model"])
    record["format"] = FORMAT
    return _ordered({**record, "numerics": None, "replay": None})


def _upgrade_record_1(old: Mapping[str, Any]) -> dict:
    """A format-1 record in format 2: its ``requested_theta`` and ``clipped`` were what the
    rollout was handed; the method's request is in its proposal info when it clipped it."""
    record = dict(old)
    record["rollout_requested_theta"] = old["requested_theta"]
    record["rollout_clipped"] = old["clipped"]
    asked = (old.get("proposal") or {}).get("requested_theta")
    if REQUEST.accepts(asked) and asked:
        record["requested_theta"] = asked
    theta = old["theta"]
    record["clipped"] = bool(old["clipped"]) or (
        theta is not None and list(theta) != list(record["requested_theta"])
    )
    record["states"] = None
    record["times"] = None
    return record


def check_config(where: str, config: Any) -> dict:
    """A config read from a file, checked against :data:`CONFIG_SCHEMA` and given in the
    current format (format 1: ``model`` becomes ``models``, ``options`` is empty)."""
    if not isinstance(config, dict):
        raise StoreError(f"{where}: does not hold a JSON object but {type(config).__name__}")
    fmt = config.get("format", 1 if "model" in config else FORMAT)
    if not POSITIVE.accepts(fmt):
        raise StoreError(f"{where}: key 'format' must be int >= 1, got {_shown(fmt)}")
    if fmt > FORMAT:
        raise StoreError(
            f"{where}: is format {fmt}, written by a newer icpi (this one reads formats "
            f"1..{FORMAT}); upgrade icpi"
        )
    if fmt == 1:
        if "model" not in config:
            raise StoreError(f"{where}: lacks key 'models' (or the older 'model')")
        model = config["model"]
        if not (model is None or _is_name(model)):
            raise StoreError(f"{where}: key 'model' must be str | null, got {_shown(model)}")
        config = {k: v for k, v in config.items() if k != "model"}
        config |= {"format": 1, "models": [model] if model is not None else [], "options": {}}
    check_fields(where, config, CONFIG_SCHEMA, min(int(fmt), FORMAT))
    if "constrain" not in config:  # written before constrained decoding: no grammars were sent
        config = {**config, "constrain": "off"}
    if fmt <= 2:  # before chat: openai: was raw completion; no system message, nothing omitted
        config = {**config, "models": [renamed_spec(m) for m in config["models"]]}
    # theta_0 is checked whatever the format: a format-2 folder of a pre-release may hold it
    check_fields(where, config, [f for f in CONFIG_SCHEMA if f.name == "theta_0"])
    # absent keys: no system message, nothing omitted, every task from its own theta_0
    config = {"system": None, "omit_params": [], "theta_0": {}, **config}
    return config


# ------------------------------------------------------------------------------ the files


def to_jsonable(value: Any) -> Any:
    """Convert numpy values and containers into plain JSON types; a non-finite float becomes
    its repr ("nan", "inf", "-inf").

    Anything else that JSON cannot hold becomes its ``repr`` (method info is for reading).
    """
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else repr(value)
    if value is None or isinstance(value, str):
        return value
    return repr(value)


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def new_run_folder(root: str | Path = "runs") -> Path:
    """A fresh timestamped folder under `root` (./runs by default)."""
    root = Path(root)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    folder = root / stamp
    n = 1
    while folder.exists():
        n += 1
        folder = root / f"{stamp}-{n}"
    return folder


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not strict JSON")


def parse_line(raw: bytes | str) -> Any:
    """One line of strict JSON (NaN and Infinity refused); raises ValueError or
    RecursionError."""
    return json.loads(raw, parse_constant=_refuse_constant)


def dump_line(record: Mapping[str, Any]) -> str:
    """One record as one line of strict JSON (no NaN), without the newline."""
    return json.dumps(to_jsonable(record), allow_nan=False, separators=(",", ":"))


@dataclass
class ReadResult:
    """Records of a results file, and how many bytes of the file are sound."""

    records: list[dict]
    good_bytes: int
    dropped_last_line: bool


def _read(path: Path) -> ReadResult:
    data = path.read_bytes()
    records: list[dict] = []
    offset = 0
    lines = data.split(b"\n")
    # A file that ends with "\n" splits into [..., b""]; anything else in the last slot is a
    # line that was never finished.
    for number, raw in enumerate(lines, start=1):
        is_last = number == len(lines)
        if is_last and raw == b"":
            break
        try:
            record = parse_line(raw)
        except ValueError as exc:  # json.JSONDecodeError and UnicodeDecodeError included
            if is_last:
                warnings.warn(
                    f"{path}: line {number} is cut off ({len(raw)} bytes, {exc}); it is "
                    "ignored (the run was killed while writing it)",
                    TruncatedLineWarning,
                    stacklevel=3,
                )
                return ReadResult(records, offset, True)
            raise StoreError(
                f"{path}: line {number} is not a JSON record ({exc}); the file is corrupted"
            ) from None
        except RecursionError:
            raise StoreError(
                f"{path}: line {number} is nested too deeply to be a record; the file is corrupted"
            ) from None
        if is_last:
            # valid JSON but no newline: the write of the newline itself was cut off
            warnings.warn(
                f"{path}: line {number} lacks its newline; it is ignored (the run was killed "
                "while writing it)",
                TruncatedLineWarning,
                stacklevel=3,
            )
            return ReadResult(records, offset, True)
        records.append(check_record(f"{path}: line {number}", record))
        offset += len(raw) + 1
    return ReadResult(records, offset, False)


def results_path(results: str | Path) -> Path:
    """The results.jsonl of a run folder, or the file itself."""
    path = Path(results)
    if path.is_dir():
        path = path / RESULTS_FILE
    return path


def read_results(results: str | Path) -> list[dict]:
    """All complete records of a run folder or results.jsonl, in the order written, checked
    and in the current format.

    A cut-off last line is dropped with a :class:`TruncatedLineWarning`; any other bad line
    raises :class:`StoreError` naming the file, line and key.
    """
    path = results_path(results)
    if not path.is_file():
        raise StoreError(
            f"no results at {results}: expected a run folder holding {RESULTS_FILE} "
            "or a results .jsonl file"
        )
    return _read(path).records


def count_records(results: str | Path) -> int:
    """How many complete records a run folder (or results file) holds; 0 when it has none
    yet. A cut-off last line is not counted (and not warned about: the run cuts it off)."""
    path = results_path(results)
    if not path.is_file():
        return 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedLineWarning)
        return len(_read(path).records)


class ResultWriter:
    """Appends records to a results file, each one checked, written whole, flushed and
    fsynced before returning. A write that fails (a full disk) is cut back off the file and
    raised as one `StorageError` line: the file then holds exactly the records before it."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fd: int | None = None
        self.count = 0

    def _kept(self) -> str:
        return (
            f"the {self.count} record(s) before it are kept; free space (or make the folder "
            "writable) and resume"
        )

    def open(self) -> list[dict]:
        """Open for appending; returns the records already there (cut-off line removed)."""
        existing: list[dict] = []
        try:
            if self.path.exists():
                result = _read(self.path)
                existing = result.records
                if result.dropped_last_line:
                    with open(self.path, "r+b") as fh:
                        fh.truncate(result.good_bytes)
                        fh.flush()
                        os.fsync(fh.fileno())
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise storage_error(exc, self.path, "nothing was written") from None
        self.count = len(existing)
        return existing

    def write(self, record: Mapping[str, Any]) -> dict:
        """Append one record, checked against the schema first (a reader must accept it);
        returns it as a reader will see it."""
        if self._fd is None:
            raise RuntimeError("ResultWriter.write before open")
        line = dump_line(record)
        written = parse_line(line)
        check_fields(f"a record for {self.path}", written, RECORD_SCHEMA)
        data = (line + "\n").encode("utf-8")
        size = os.fstat(self._fd).st_size
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(self._fd, view) :]
            os.fsync(self._fd)
        except OSError as exc:
            try:  # the file ends with the last whole record again
                os.ftruncate(self._fd, size)
            except OSError:  # pragma: no cover - a reader drops a cut-off last line anyway
                pass
            raise storage_error(exc, self.path, self._kept()) from None
        self.count += 1
        return written

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_config(folder: str | Path, config: Mapping[str, Any]) -> Path:
    """Write config.json atomically (temporary file, fsync, rename; the temporary file is
    removed when that fails)."""
    path = Path(folder) / CONFIG_FILE
    check_config(f"the config for {path}", to_jsonable(config))
    text = json.dumps(to_jsonable(config), indent=2, sort_keys=True, allow_nan=False) + "\n"
    return write_atomically(path, text, kept="nothing of the run was written")


def read_config(folder: str | Path) -> dict | None:
    """The config.json of a run folder, checked and in the current format, or None when
    there is none."""
    path = Path(folder) / CONFIG_FILE
    if not path.is_file():
        return None
    try:
        config = parse_line(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise StoreError(f"{path} is not readable JSON ({exc})") from None
    return check_config(str(path), config)


#: (task, method, model, instance): what the records of one episode share
EpisodeKey = tuple[str, str, "str | None", int]


def episode_key(record: Mapping[str, Any]) -> EpisodeKey:
    """(task, method, model, instance) of a record."""
    model = record.get("model")
    return (
        str(record["task"]),
        str(record["method"]),
        None if model is None else str(model),
        int(record["instance"]),
    )


def group_episodes(
    records: Iterable[Mapping[str, Any]],
    *,
    iterations: int | None = None,
    folder: str | Path | None = None,
) -> dict[EpisodeKey, list[dict]]:
    """Records grouped by episode, in iteration order, refusing duplicates and gaps.

    `iterations` (K) and `folder` (the run folder) make the refusal exact: it names the
    iterations an episode may hold (0..K) and the command that repairs the folder."""
    episodes: dict[EpisodeKey, list[dict]] = {}
    for record in records:
        episodes.setdefault(episode_key(record), []).append(dict(record))
    for (task, method, model, instance), recs in episodes.items():
        recs.sort(key=lambda r: int(r["iteration"]))
        found = [int(r["iteration"]) for r in recs]
        if found != list(range(len(recs))):
            shown = f" model={model!r}" if model is not None else ""
            listed = ", ".join(map(str, found[:20])) + (", ..." if len(found) > 20 else "")
            duplicated = len(set(found)) != len(found)
            problem = "duplicated" if duplicated else "missing"
            if iterations is not None:
                expected = f"0..{iterations} at most (K = {iterations})"
            else:
                expected = "0, 1, 2, ..."
            run = str(folder) if folder is not None else "RUN"
            raise StoreError(
                f"episode task={task!r} method={method!r}{shown} instance={instance} has "
                f"iterations [{listed}]: {problem} records; expected {expected}, each once and "
                f"in order (two runs wrote the folder at once?). `icpi repair {run}` keeps the "
                "first record of each iteration and moves the others aside"
            )
    return episodes


__doc__ = __doc__.replace("{record_table}", schema_table(RECORD_SCHEMA)).replace(
    "{config_table}", schema_table(CONFIG_SCHEMA)
)
