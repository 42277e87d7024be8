"""What a run did, as plain text: `icpi show RUN --task T --method M --instance I`.

Without an iteration: one episode's header (task, method and its label, model, instance,
status, goal, hidden parameters, best) and a compact table, one line per iteration: the
executed theta under the policy parameters' names and units, the cost, the best so far, the
error, and for LLM methods the requests, cache hits and fallbacks of the proposal.

With an iteration K >= 1: that one proposal in full: the best rollout it started from, the
exact prompt (each line behind a ``|`` gutter, so the text after ``| `` is the prompt as
sent), ICPI's dataset examples marked in the gutter by their dataset index and their distance
to the query (in the neighbour index's normalised coordinates, `icpi.methods.neighbours`;
the prompt lists them nearest last), every attempt (round, temperature, seed, whether a
grammar was sent, whether the reply came from the response cache or was a model call, the
reply, and what parsing made of it), the method's other recorded values, and the outcome:
the requested and executed theta, whether it was clipped, the cost and error.

The text holds no colour or markup (headings are passed through `emphasis`, identity by
default; the CLI makes them bold on a terminal only), no line is wrapped, and it pipes
into ``less``, ``grep`` or a file as it is.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from icpi.errors import InputError
from icpi.experiments.episodes import episode_status
from icpi.report.summary import Run, cost_units, display_name, run_models

#: proposal keys shown in their own sections (the rest are listed as "recorded")
_SHOWN_KEYS = frozenset(
    {"prompt", "attempts", "n_attempts", "neighbours", "distances", "fallback", "model",
     "repeats", "requested_theta", "clipped", "delta", "messages", "usage"}
)  # fmt: skip
#: an attempt's keys shown on its own lines
_ATTEMPT_KEYS = frozenset(
    {"round", "temperature", "seed", "constrained", "cached", "reply", "parse_error", "value",
     "usage"}
)  # fmt: skip


class ShowError(InputError):
    """An episode or iteration the run does not hold."""


def _listing(values: Sequence[Any], limit: int = 20) -> str:
    shown = ", ".join(map(str, values[:limit]))
    return shown + (" ..." if len(values) > limit else "")


def _choose(name: str, option: str, given: Any, held: Sequence[Any], where: str) -> Any:
    """`given` if the run holds it; the only value when none is given and there is one."""
    if given is None:
        if len(held) == 1:
            return held[0]
        raise ShowError(
            f"the run holds several {name}s{where}: {_listing(held)}; choose one with {option}"
        )
    if given not in held:
        raise ShowError(
            f"the run holds no {name} {given!r}{where}; its {name}s: {_listing(held) or 'none'}"
        )
    return given


def find_episode(
    run: Run,
    task: str | None = None,
    method: str | None = None,
    instance: int | None = None,
    model: str | None = None,
) -> tuple[list[dict], str | None]:
    """The records of one episode (iteration order) and its model. A value left out is the
    run's only one (else refused, listing the choices); a model left out is the run's first
    for the method."""
    records = run.records
    task = _choose("task", "--task", task, sorted({r["task"] for r in records}), "")
    records = [r for r in records if r["task"] == task]
    where = f" on task {task!r}"
    method = _choose("method", "--method", method, sorted({r["method"] for r in records}), where)
    records = [r for r in records if r["method"] == method]
    models = [
        m for m in run_models(run.records, run.config) if any(r.get("model") == m for r in records)
    ]
    if model is None:
        model = models[0] if models else None
    elif model not in models:
        raise ShowError(
            f"method {method!r} did not run with model {model!r} on task {task!r}; its "
            f"models: {', '.join(models) or 'none'}"
        )
    records = [r for r in records if r.get("model") == model]
    where += f" for method {method!r}"
    held = sorted({int(r["instance"]) for r in records})
    instance = _choose("instance", "--instance", instance, held, where)
    episode = sorted(
        (r for r in records if int(r["instance"]) == instance), key=lambda r: int(r["iteration"])
    )
    return episode, model


# ------------------------------------------------------------------------------ formatting


def _task(name: str) -> Any:
    import icpi.tasks

    return icpi.tasks.make(name) if name in icpi.tasks.names() else None


def param_names(task_name: str, dim: int) -> list[str]:
    """ "angle [rad]", ... from the registered task; "theta1", ... when it is unknown here."""
    task = _task(task_name)
    if task is not None and task.space.dim == dim:
        return [f"{n} [{u}]" for n, u in zip(task.space.names, task.space.units, strict=True)]
    return [f"theta{i + 1}" for i in range(dim)]


def named_theta(task_name: str, theta: Sequence[Any] | None) -> str:
    """theta with each parameter's name and unit: "angle 0.000 rad, distance 0.231 m, ..."."""
    if theta is None:
        return "none (the proposal was no policy)"
    task = _task(task_name)
    values = [_number(v) for v in theta]
    if task is not None and task.space.dim == len(values):
        return ", ".join(
            f"{n} {v} {u}"
            for n, u, v in zip(task.space.names, task.space.units, values, strict=True)
        )
    return "(" + ", ".join(values) + ")"


def _number(value: Any, digits: int = 3) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, (int, float)):
        return f"{float(value):.{digits}f}"
    return str(value)  # "nan", or a method's bad output as its repr


def _vector(values: Sequence[Any] | None, digits: int = 3) -> str:
    if values is None:
        return "-"
    return " ".join(_number(v, digits) for v in values)


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], right: set[int]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        parts = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  ".join(parts).rstrip()

    return [line(headers), line(["-" * w for w in widths]), *map(line, rows)]


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _llm_cell(proposal: Mapping[str, Any] | None) -> str:
    if not isinstance(proposal, Mapping) or not isinstance(proposal.get("attempts"), list):
        return "-"
    attempts = proposal["attempts"]
    cached = sum(bool(a.get("cached")) for a in attempts if isinstance(a, Mapping))
    text = f"{len(attempts)} request{'' if len(attempts) == 1 else 's'}"
    if cached:
        text += f", {cached} cached"
    if proposal.get("fallback"):
        text += ", fallback"
    return text


def _unit(run: Run, task: str) -> str:
    return cost_units([task], run.config)[task]


def _header(run: Run, records: Sequence[Mapping[str, Any]], model: str | None) -> list[str]:
    first, last = records[0], records[-1]
    task, method = first["task"], first["method"]
    unit = _unit(run, task)
    status = episode_status(records, run.iterations)
    name = display_name(method, model, run_models(run.records, run.config))
    lines = [
        f"task {task}, method {method}: {name}, instance {first['instance']}",
        f"status {status}: iterations 0..{last['iteration']} of K = {run.iterations}; "
        f"goal ({', '.join(_number(v) for v in first['goal'])}) {unit}",
    ]
    tau = first.get("tau") or {}
    if tau:
        lines.append("hidden tau: " + ", ".join(f"{k} {_number(v, 4)}" for k, v in tau.items()))
    if last.get("best_cost") is not None:
        lines.append(
            f"best: iteration {last['best_iteration']}, cost {float(last['best_cost']):.4f} {unit}"
        )
    return lines


def episode_text(
    run: Run, records: Sequence[Mapping[str, Any]], model: str | None,
    emphasis: Callable[[str], str] = str,
) -> str:  # fmt: skip
    """The episode header and its iteration table (module docstring)."""
    task = records[0]["task"]
    unit = _unit(run, task)
    dim = max((len(r["theta"]) for r in records if r.get("theta")), default=0)
    names = param_names(task, dim)
    headers = ["it", *names, f"cost [{unit}]", f"best [{unit}]", f"error [{unit}]", "LLM"]
    rows = []
    for r in records:
        theta = list(r.get("theta") or [])
        cells = [_number(v) for v in theta] + ["-"] * (dim - len(theta))
        cost = "failed" if r.get("failed") else f"{float(r['cost']):.4f}"
        best = "-" if r.get("best_cost") is None else f"{float(r['best_cost']):.4f}"
        clipped = " (clipped)" if r.get("clipped") else ""
        rows.append(
            [str(r["iteration"]), *cells, cost + clipped, best, _vector(r.get("error")),
             _llm_cell(r.get("proposal"))]
        )  # fmt: skip
    lines = [emphasis(_header(run, records, model)[0]), *_header(run, records, model)[1:], ""]
    lines += _table(headers, rows, right=set(range(dim + 3)))
    failures = [r for r in records if r.get("failed")]
    for r in failures:
        lines.append(f"iteration {r['iteration']} failed: {r.get('failure')}")
    last = int(records[-1]["iteration"])
    if last >= 1:
        lines += ["", f"a proposal in full: icpi show ... --iteration K (1..{last})"]
    return "\n".join(lines) + "\n"


def _gutter(prompt: str, proposal: Mapping[str, Any]) -> list[str]:
    """The prompt's lines behind a gutter; ICPI's examples marked "#index d=distance"."""
    distances = proposal.get("distances")
    neighbours = proposal.get("neighbours")
    lines = prompt.split("\n")
    marks = [""] * len(lines)
    if isinstance(distances, list) and distances:
        # the examples are the one paragraph with a line per recorded distance
        start = 0
        for paragraph in prompt.split("\n\n"):
            count = paragraph.count("\n") + 1
            if count == len(distances):
                for k, d in enumerate(distances):
                    index = (
                        f"#{neighbours[k]} "
                        if isinstance(neighbours, list) and k < len(neighbours)
                        else ""
                    )
                    marks[start + k] = f"{index}d={_number(d)}"
                break
            start += count + 1
    width = max((len(m) for m in marks), default=0)
    return [f"  {m.rjust(width)} | {line}".rstrip() for m, line in zip(marks, lines, strict=True)]


def _short(text: str, limit: int = 160) -> str:
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def _tokens(usage: Any) -> str:
    """ "1234 in, 8 out" from a usage record with token counts; "" without them."""
    if not isinstance(usage, Mapping):
        return ""
    prompt, completion = usage.get("prompt_tokens"), usage.get("completion_tokens")
    if prompt is None or completion is None:
        return ""
    return f"{prompt} in, {completion} out"


def _attempt_lines(attempts: Sequence[Any]) -> list[str]:
    lines = []
    for number, attempt in enumerate(attempts, start=1):
        if not isinstance(attempt, Mapping):
            lines.append(f"  {number}. {attempt!r}")
            continue
        source = "from the response cache" if attempt.get("cached") else "model call"
        grammar = ", grammar" if attempt.get("constrained") else ""
        lines.append(
            f"  {number}. round {attempt.get('round')}, temperature {attempt.get('temperature')}, "
            f"seed {attempt.get('seed')}{grammar}, {source}"
        )
        extra = {k: v for k, v in attempt.items() if k not in _ATTEMPT_KEYS and v is not None}
        tokens = _tokens(attempt.get("usage"))
        if tokens:
            extra = {"tokens": tokens, **extra}
        reply = attempt.get("reply")
        lines.append(f"     reply:  {json.dumps(reply) if reply is not None else 'none (no text)'}")
        if attempt.get("parse_error"):
            lines.append(f"     refused: {attempt['parse_error']}")
        else:
            lines.append(f"     parsed: {_vector(attempt.get('value'))}")
        if extra:
            shown = ", ".join(
                f"{k} {v if k == 'tokens' else _short(json.dumps(v))}" for k, v in extra.items()
            )
            lines.append(f"     also:   {shown}")
    return lines


def proposal_text(
    run: Run, records: Sequence[Mapping[str, Any]], model: str | None, iteration: int,
    emphasis: Callable[[str], str] = str,
) -> str:  # fmt: skip
    """One iteration in full (module docstring)."""
    held = [int(r["iteration"]) for r in records]
    if iteration not in held:
        raise ShowError(
            f"the episode has iterations 0..{held[-1]}; there is no iteration {iteration}"
        )
    record = records[held.index(iteration)]
    task = record["task"]
    unit = _unit(run, task)
    header = _header(run, records, model)
    lines = [emphasis(f"{header[0]}, iteration {iteration}"), *header[1:], ""]
    proposal = record.get("proposal")
    if iteration == 0:
        lines.append("iteration 0 executes theta_0, the start of every method (no proposal)")
    else:
        before = records[held.index(iteration) - 1]
        if before.get("best_cost") is not None:
            best = records[held.index(int(before["best_iteration"]))]
            lines.append(
                f"the best before it: iteration {best['iteration']}, "
                f"{named_theta(task, best.get('theta'))}; cost {float(best['cost']):.4f} {unit}"
            )
    if isinstance(proposal, Mapping):
        prompt = proposal.get("prompt")
        if isinstance(prompt, str):
            distances = proposal.get("distances")
            about = f"{len(prompt)} characters"
            if isinstance(distances, list) and distances:
                about += (
                    f"; {len(distances)} dataset examples, nearest last, marked #index and d = "
                    "distance to the query in the neighbour index's normalised coordinates"
                )
            lines += ["", emphasis(f"prompt ({about}):"), *_gutter(prompt, proposal)]
        messages = proposal.get("messages")
        if isinstance(messages, list):
            lines += ["", emphasis(f"chat messages ({len(messages)}):")]
            for message in messages:
                if not isinstance(message, Mapping):
                    continue
                role, content = message.get("role"), message.get("content")
                if content == prompt:
                    lines.append(f"  {role}: the prompt above, byte for byte")
                else:
                    lines.append(f"  {role}:")
                    lines += _gutter(str(content), {})
        attempts = proposal.get("attempts")
        if isinstance(attempts, list):
            cached = sum(bool(a.get("cached")) for a in attempts if isinstance(a, Mapping))
            usage = proposal.get("usage")
            asked = isinstance(usage, Mapping) and bool(usage.get("queries"))
            tokens = _tokens(usage) if asked else ""  # cached replies cost no tokens
            lines += [
                "",
                emphasis(
                    f"attempts ({len(attempts)}: {cached} from the response cache, "
                    f"{_count(len(attempts) - cached, 'model call')}"
                    f"{'; tokens ' + tokens if tokens else ''}):"
                ),
                *_attempt_lines(attempts),
            ]
            if proposal.get("repeats"):
                lines.append(
                    f"  rounds {proposal['repeats']} re-proposed an executed policy and were "
                    "asked again"
                )
            if proposal.get("fallback"):
                lines.append(
                    "  no round gave a usable answer: fell back to a small perturbation of the "
                    "best policy"
                )
        other = {k: v for k, v in proposal.items() if k not in _SHOWN_KEYS}
        if other:
            lines += ["", emphasis("recorded by the method:")]
            for key, value in other.items():
                text = json.dumps(value)
                lines.append(f"  {key}: {text if len(text) <= 200 else text[:196] + ' ...'}")
    lines += ["", emphasis("outcome:")]
    if isinstance(proposal, Mapping) and isinstance(proposal.get("delta"), list):
        lines.append(f"  delta theta: {_vector(proposal['delta'])}")
    clipped = " (clipped to the bounds)" if record.get("clipped") else ""
    lines.append(f"  requested: {named_theta(task, record.get('requested_theta'))}{clipped}")
    lines.append(f"  executed:  {named_theta(task, record.get('theta'))}")
    if record.get("failed"):
        lines.append(f"  the rollout failed: {record.get('failure')}")
    else:
        lines.append(
            f"  cost {float(record['cost']):.4f} {unit}, error ({_vector(record['error'])}) "
            f"{unit}; best so far {float(record['best_cost']):.4f} {unit} (iteration "
            f"{record['best_iteration']})"
        )
    return "\n".join(lines) + "\n"


def show_text(
    results: Any,
    *,
    task: str | None = None,
    method: str | None = None,
    instance: int | None = None,
    model: str | None = None,
    iteration: int | None = None,
    emphasis: Callable[[str], str] = str,
) -> str:
    """The text of `icpi show` for a run folder (module docstring)."""
    from icpi.report.summary import load_run

    run = load_run(results)
    records, model = find_episode(run, task, method, instance, model)
    if iteration is None:
        return episode_text(run, records, model, emphasis)
    return proposal_text(run, records, model, iteration, emphasis)
