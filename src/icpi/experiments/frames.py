"""A run's records as pandas DataFrames: `load` (one row per iteration) and `load_attempts`
(one row per LLM request). pandas is an optional extra: ``pip install 'icpi[pandas]'``.

>>> import icpi.experiments
>>> df = icpi.experiments.load("runs/mine")
>>> df[df.final].groupby(["task", "method", "model"], dropna=False).best_cost.agg(
...     ["mean", lambda c: c.std(ddof=0), "count"])          # Table 1: mean, std, n

The records are read and checked as every reader reads them (:mod:`icpi.experiments.store`;
a format-1 folder reads in the current format). Columns of `load` (units are the task's, as
``unit`` says; vectors are lists):

{iteration_table}

``final`` marks what Table 1 averages: the last record of every complete or failed episode
(an incomplete one has none); its ``best_cost`` is the episode's final best cost, NaN when
not even theta_0 succeeded (counted, never averaged).

Columns of `load_attempts` (one row per request an LLM proposal made, in order;
:mod:`icpi.methods.llm_attempts`):

{attempt_table}

Keys that a record's proposal holds beyond these (an LLM method's own, e.g. ICSI's
``target_cost``) stay in the ``proposal`` column of `load`; keys an attempt holds beyond
these (e.g. token counts) become columns of `load_attempts` as they are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from icpi.errors import InputError
from icpi.experiments.episodes import episode_status
from icpi.experiments.store import group_episodes, read_config, read_results, results_path

if TYPE_CHECKING:
    import pandas

#: (name, meaning) of each column of `load`, in order
ITERATION_COLUMNS: tuple[tuple[str, str], ...] = (
    ("task", "task registry name"),
    ("method", "method registry name"),
    ("label", "the method's display label in the tables (registry), its name if unregistered"),
    ("model", "LLM spec of an LLM method, else None"),
    ("instance", "seed of the held-out instance"),
    ("iteration", "0 = theta_0, 1..K = proposals"),
    ("theta", "executed policy (list), None when the proposal was no policy"),
    ("requested_theta", "what the method asked for, before clipping (list)"),
    ("clipped", "whether the request was clipped to the bounds"),
    ("cost", "C_tau of the rollout (float, NaN when it failed)"),
    ("error", "e = s_t - tau_g (list), None when it failed"),
    ("goal", "tau_g (list)"),
    ("best_cost", "lowest cost of iterations 0..iteration (NaN before any success)"),
    ("best_iteration", "the iteration that reached best_cost (<NA> before any success)"),
    ("failed", "the rollout failed"),
    ("failure", '"ExceptionType: message" when failed'),
    ("status", 'the episode\'s: "complete", "failed" or "incomplete"'),
    ("final", "the episode's last record, counted in Table 1 (complete or failed episodes)"),
    ("unit", 'cost and error unit of the task ("m", "px"; from config.json, else None)'),
    ("prompt", "the LLM prompt of the proposal (None for other methods and iteration 0)"),
    ("reply", "the reply whose value was used (None: fallback, or no LLM)"),
    ("fallback", "the LLM proposal fell back to a perturbation (None: no LLM proposal)"),
    ("n_attempts", "requests the LLM proposal made (0 without one)"),
    ("cached", "of those, replies served by the response cache"),
    ("model_calls", "of those, replies the model computed (n_attempts - cached)"),
    ("attempts", "the attempt records (list of dicts; `load_attempts` flattens them)"),
    ("proposal", "the method's whole proposal info (dict or None)"),
    ("tau", "hidden task parameters (dict)"),
    ("propose_s", "wall time of the proposal, s"),
    ("rollout_s", "wall time of the rollout, s"),
    ("time", "UTC ISO 8601 time the record was written"),
)

#: (name, meaning) of the columns of `load_attempts`, in order
ATTEMPT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("task", "task registry name"),
    ("method", "method registry name"),
    ("model", "LLM spec"),
    ("instance", "seed of the held-out instance"),
    ("iteration", "the proposal's iteration (1..K)"),
    ("attempt", "0, 1, ... in the order asked"),
    ("round", "0 = first round, then retry rounds"),
    ("temperature", "sampling temperature of the request"),
    ("seed", "sampling seed of the request"),
    ("constrained", "a reply grammar was sent"),
    ("cached", "served by the response cache (no model call)"),
    ("reply", "the reply text (bounded), None when the backend gave no text"),
    ("parse_error", "why the reply was refused, None when it parsed"),
    ("value", "the parsed numbers (list), None when refused"),
    ("used", "this attempt's value is the one the proposal used (with self-consistency: "
             "every attempt of the accepted round)"),
)  # fmt: skip


class PandasMissing(InputError):
    """pandas is not installed (it is the optional extra ``icpi[pandas]``)."""


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise PandasMissing(
            "icpi.experiments.load needs pandas: pip install 'icpi[pandas]'"
        ) from None
    return pandas


def _attempts(proposal: Mapping[str, Any] | None) -> list[dict]:
    attempts = (proposal or {}).get("attempts")
    if not isinstance(attempts, list):
        return []
    return [dict(a) for a in attempts if isinstance(a, Mapping)]


def _used_round(proposal: Mapping[str, Any] | None) -> int | None:
    """The round whose answer the proposal used (None: it fell back, or no LLM)."""
    attempts = _attempts(proposal)
    if not attempts or (proposal or {}).get("fallback"):
        return None
    return max(int(a.get("round", 0)) for a in attempts)


def _used_reply(proposal: Mapping[str, Any] | None) -> str | None:
    """The first reply of the accepted round that parsed (None: a fallback, or no LLM)."""
    used = _used_round(proposal)
    for attempt in _attempts(proposal) if used is not None else []:
        if attempt.get("round") == used and attempt.get("value") is not None:
            return attempt.get("reply")
    return None


def _label(method: str) -> str:
    import icpi.methods

    try:
        return icpi.methods.spec(method).label
    except icpi.methods.MethodError:
        return method


def _read(run: str | Path) -> tuple[list[dict], int, dict]:
    path = results_path(run)
    records = read_results(path)
    config = read_config(path.parent) or {}
    iterations = config.get("iterations")
    if not isinstance(iterations, int):
        iterations = max((int(r["iteration"]) for r in records), default=0)
    return records, iterations, config


def iteration_rows(records: Sequence[Mapping[str, Any]], iterations: int,
                   units: Mapping[str, str] | None = None) -> list[dict]:  # fmt: skip
    """The rows of `load` as plain dicts (episodes in the order first recorded, iterations
    in order)."""
    units = units or {}
    labels: dict[str, str] = {}
    rows = []
    for recs in group_episodes(records).values():
        status = episode_status(recs, iterations)
        last = int(recs[-1]["iteration"])
        for record in recs:
            proposal = record.get("proposal")
            proposal = proposal if isinstance(proposal, Mapping) else None
            attempts = _attempts(proposal)
            cached = sum(bool(a.get("cached")) for a in attempts)
            method = str(record["method"])
            if method not in labels:
                labels[method] = _label(method)
            rows.append(
                {
                    "task": record["task"],
                    "method": method,
                    "label": labels[method],
                    "model": record.get("model"),
                    "instance": int(record["instance"]),
                    "iteration": int(record["iteration"]),
                    "theta": record.get("theta"),
                    "requested_theta": record.get("requested_theta"),
                    "clipped": bool(record.get("clipped")),
                    "cost": record.get("cost"),
                    "error": record.get("error"),
                    "goal": record.get("goal"),
                    "best_cost": record.get("best_cost"),
                    "best_iteration": record.get("best_iteration"),
                    "failed": bool(record.get("failed")),
                    "failure": record.get("failure"),
                    "status": status,
                    "final": status != "incomplete" and int(record["iteration"]) == last,
                    "unit": units.get(str(record["task"])),
                    "prompt": (proposal or {}).get("prompt"),
                    "reply": _used_reply(proposal),
                    "fallback": (
                        bool(proposal["fallback"])
                        if proposal is not None and "fallback" in proposal
                        else None
                    ),
                    "n_attempts": len(attempts),
                    "cached": cached,
                    "model_calls": len(attempts) - cached,
                    "attempts": attempts,
                    "proposal": proposal,
                    "tau": record.get("tau"),
                    "propose_s": record.get("propose_s"),
                    "rollout_s": record.get("rollout_s"),
                    "time": record.get("time"),
                }
            )
    return rows


def attempt_rows(records: Sequence[Mapping[str, Any]]) -> list[dict]:
    """The rows of `load_attempts` as plain dicts."""
    known = [name for name, _ in ATTEMPT_COLUMNS]
    rows = []
    for recs in group_episodes(records).values():
        for record in recs:
            proposal = record.get("proposal")
            proposal = proposal if isinstance(proposal, Mapping) else None
            used = _used_round(proposal)
            for number, attempt in enumerate(_attempts(proposal)):
                row = {
                    "task": record["task"],
                    "method": record["method"],
                    "model": record.get("model"),
                    "instance": int(record["instance"]),
                    "iteration": int(record["iteration"]),
                    "attempt": number,
                    "round": attempt.get("round"),
                    "temperature": attempt.get("temperature"),
                    "seed": attempt.get("seed"),
                    "constrained": attempt.get("constrained"),
                    "cached": bool(attempt.get("cached")),
                    "reply": attempt.get("reply"),
                    "parse_error": attempt.get("parse_error"),
                    "value": attempt.get("value"),
                    "used": used is not None
                    and attempt.get("round") == used
                    and attempt.get("value") is not None,
                }
                row |= {k: v for k, v in attempt.items() if k not in known}
                rows.append(row)
    return rows


def load(run: str | Path) -> pandas.DataFrame:
    """The records of a run folder (or results.jsonl) as a DataFrame, one row per iteration
    (columns: the module docstring's table)."""
    pd = _pandas()
    records, iterations, config = _read(run)
    units = config.get("cost_units") if isinstance(config.get("cost_units"), dict) else {}
    frame = pd.DataFrame(
        iteration_rows(records, iterations, units), columns=[n for n, _ in ITERATION_COLUMNS]
    )
    frame["best_iteration"] = frame["best_iteration"].astype("Int64")
    for column in ("cost", "best_cost", "propose_s", "rollout_s"):
        frame[column] = frame[column].astype(float)
    frame.attrs["iterations"] = iterations
    frame.attrs["run"] = str(results_path(run).parent)
    return frame


def load_attempts(run: str | Path) -> pandas.DataFrame:
    """Every LLM request of a run as a DataFrame, one row per attempt (columns: the module
    docstring's table, then any further keys the attempts recorded)."""
    pd = _pandas()
    records, _, _ = _read(run)
    rows = attempt_rows(records)
    columns = [n for n, _ in ATTEMPT_COLUMNS]
    columns += [k for k in dict.fromkeys(k for r in rows for k in r) if k not in columns]
    return pd.DataFrame(rows, columns=columns)


def _table(columns: Sequence[tuple[str, str]]) -> str:
    width = max(len(n) for n, _ in columns) + 4
    rule = "=" * width + "  " + "=" * 60
    lines = [rule, "column".ljust(width) + "  meaning", rule]
    lines += [f"``{name}``".ljust(width) + "  " + meaning for name, meaning in columns]
    return "\n".join([*lines, rule])


__doc__ = __doc__.replace("{iteration_table}", _table(ITERATION_COLUMNS)).replace(
    "{attempt_table}", _table(ATTEMPT_COLUMNS)
)
