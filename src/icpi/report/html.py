"""A run as one self-contained web page: ``icpi report RUN --html`` writes ``report.html``.

The page needs nothing at view time: its CSS and JavaScript are inline (about forty lines of
plain JS, no framework), the convergence plots are PNGs embedded as data URIs, and the cost
curves of the episodes are inline SVG. Videos (``--videos``) are the one thing beside it:
``report-media/EPISODE.mp4``, referenced relatively, so the folder can be moved or zipped as a
whole. It holds, top to bottom:

* the run: folder, tasks, methods, models, K, instances, how the LLM was answered (replies
  from the response cache, model calls) and the report's notes;
* Table 1 and, when the run holds ICPI ablations, Table 2 (the same cells as ``table.md``;
  every cell carries its statistics as ``data-`` attributes: method, model, task, mean, std,
  n, so a script can check them against ``table.csv``);
* the convergence plots, linear and log;
* the list of episodes, sortable by any column (click its header) and filterable (text, task,
  method, status), each linking to its page;
* a page per episode (shown when its link is followed, ``#ep-N``): its facts, its cost curve
  (each iteration's cost and the best so far), a table of every iteration's theta under the
  parameters' names and units, cost, best, error and LLM requests, each proposal in full as
  ``icpi show`` prints it (the exact prompt with ICPI's examples and their distances, every
  reply and its parse result), and with ``--videos`` the best rollout rendered (simulated
  tasks; the render is re-executed from the recorded theta and must give the recorded cost).

Size: a proposal's text is about 2 kB with ICPI's 20 examples, so a paper-sized run (24,000 LLM
proposals) makes a page of about 50 MB; browsers open it, slowly.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from icpi.experiments.store import group_episodes
from icpi.report.plot import DPI, convergence_figure
from icpi.report.show import named_theta, param_names, proposal_text
from icpi.report.summary import (
    GROUP_TITLES,
    Row,
    Run,
    Summary,
    display_name,
    load_run,
    method_label,
    summarise_run,
)

REPORT_HTML = "report.html"
MEDIA_DIR = "report-media"
#: rendered video frames, pixels (even: H.264)
VIDEO_SIZE = (480, 360)

CSS = """
body{font:14px/1.45 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header,main{max-width:1180px;margin:0 auto;padding:0 16px}
header{padding-top:12px}
h1{font-size:22px;margin:8px 0} h2{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ccc}
h3{font-size:16px;margin:8px 0}
table{border-collapse:collapse;margin:8px 0;background:#fff}
th,td{border:1px solid #ddd;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#f0f0f0;position:sticky;top:0} td.l,th.l{text-align:left}
td.best{font-weight:bold} tr.group td{background:#f6f6f6;text-align:left;font-style:italic}
small,.dim{color:#666} .counts{font-size:12px;color:#666;display:block}
table.sortable th{cursor:pointer} table.sortable th:after{content:" \\2195";color:#aaa}
.filters{margin:8px 0} .filters input,.filters select{margin-right:8px;padding:2px 4px}
.episode{display:none;background:#fff;border:1px solid #ccc;padding:8px 14px;margin:16px 0}
.episode:target{display:block}
pre{background:#f7f7f7;border:1px solid #e3e3e3;padding:6px;overflow-x:auto;font-size:12px}
details{margin:4px 0} summary{cursor:pointer}
img.plot{max-width:100%;border:1px solid #ddd;background:#fff}
svg.curve{background:#fff;border:1px solid #ddd}
.facts td{text-align:left}
"""

# sortable and filterable tables, in plain JS
SCRIPT = """
(function () {
  function key(cell) {
    var v = cell.getAttribute("data-sort");
    if (v === null) { v = cell.textContent.trim(); }
    var n = parseFloat(v);
    return isNaN(n) || !/^[-+]?[0-9.]/.test(v) ? v.toLowerCase() : n;
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    table.querySelectorAll("th").forEach(function (th, col) {
      th.addEventListener("click", function () {
        var body = table.tBodies[0];
        var up = th.getAttribute("data-order") !== "up";
        table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("data-order"); });
        th.setAttribute("data-order", up ? "up" : "down");
        var rows = Array.prototype.slice.call(body.rows);
        rows.sort(function (a, b) {
          var x = key(a.cells[col]), y = key(b.cells[col]);
          var c = (typeof x === typeof y) ? (x < y ? -1 : x > y ? 1 : 0)
                                          : (typeof x === "number" ? -1 : 1);
          return up ? c : -c;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
  var list = document.getElementById("episodes");
  if (!list) { return; }
  var inputs = document.querySelectorAll("[data-filter]");
  function apply() {
    var shown = 0;
    Array.prototype.forEach.call(list.tBodies[0].rows, function (row) {
      var ok = true;
      inputs.forEach(function (input) {
        var want = input.value.trim().toLowerCase(), field = input.getAttribute("data-filter");
        if (!want) { return; }
        var have = field === "text" ? row.textContent.toLowerCase()
                                    : (row.getAttribute("data-" + field) || "").toLowerCase();
        if (field === "text" ? have.indexOf(want) < 0 : have !== want) { ok = false; }
      });
      row.style.display = ok ? "" : "none";
      shown += ok ? 1 : 0;
    });
    document.getElementById("shown").textContent = shown;
  }
  inputs.forEach(function (input) {
    input.addEventListener("input", apply);
    input.addEventListener("change", apply);
  });
  apply();
})();
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _png(fig: Any) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


# ---------------------------------------------------------------------------------- tables


def _cell(summary: Summary, row: Row, task: str, rows: Sequence[Row]) -> str:
    cell = summary.cell(row, task)
    if cell is None:
        return '<td class="empty">-</td>'
    best = " best" if row in summary.best_rows(task, rows) else ""
    attrs = {
        "data-method": row[0],
        "data-model": row[1] or "",
        "data-task": task,
        "data-mean": "" if cell.mean is None else repr(cell.mean),
        "data-std": "" if cell.std is None else repr(cell.std),
        "data-n": cell.n,
        "data-sort": "" if cell.mean is None else repr(cell.mean),
    }
    shown = " ".join(f'{k}="{_e(v)}"' for k, v in attrs.items())
    return (
        f'<td class="stat{best}" {shown}><span class="value">{_e(cell.text())}</span>'
        f'<span class="counts">{_e(cell.counts())}</span></td>'
    )


def _table1(summary: Summary) -> str:
    head = "".join(f"<th>{_e(t)} [{_e(summary.unit(t))}]</th>" for t in summary.tasks)
    body = []
    for group, rows in summary.groups():
        body.append(f'<tr class="group"><td colspan="{len(summary.tasks) + 1}">'
                    f"{_e(GROUP_TITLES[group])}</td></tr>")  # fmt: skip
        for row in rows:
            cells = "".join(_cell(summary, row, t, summary.rows) for t in summary.tasks)
            body.append(f'<tr><td class="l">{_e(summary.name(row))}</td>{cells}</tr>')
    return (
        f'<table id="table1" class="results"><thead><tr><th class="l">Method</th>{head}</tr>'
        f"</thead><tbody>{''.join(body)}</tbody></table>"
    )


def _table2(summary: Summary) -> str:
    from icpi.report.tables import table2

    second = table2(summary)
    if second is None:
        return ""
    head = "".join(f"<th>{_e(t)} [{_e(summary.unit(t))}]</th>" for t in summary.tasks)
    body = []
    for block in second.blocks:
        for row in block:
            cells = "".join(_cell(summary, row, t, second.rows) for t in summary.tasks)
            body.append(
                f'<tr><td class="l">{_e(second.inputs(row))}</td>'
                f'<td class="l">{_e(second.model(row))}</td>{cells}</tr>'
            )
        body.append(f'<tr class="group"><td colspan="{len(summary.tasks) + 2}"></td></tr>')
    return (
        f"<h2>Table 2: ICPI ablations</h2><p>{_e(second.last_row_note)}</p>"
        f'<table id="table2" class="results"><thead><tr><th class="l">Inputs</th>'
        f'<th class="l">LLM Model</th>{head}</tr></thead><tbody>{"".join(body[:-1])}</tbody>'
        "</table>"
    )


# -------------------------------------------------------------------------------- episodes


@dataclass
class EpisodePage:
    """One episode of the run as the page shows it."""

    anchor: str
    records: list[dict]
    status: str
    video: str | None = None

    @property
    def first(self) -> dict:
        return self.records[0]

    @property
    def last(self) -> dict:
        return self.records[-1]


def _cost_svg(records: Sequence[Mapping[str, Any]], unit: str) -> str:
    """Each iteration's cost (dots) and the best so far (a line), as a small inline SVG."""
    width, height, left, bottom, top, right = 460, 200, 58, 30, 26, 14
    costs = [(int(r["iteration"]), r["cost"]) for r in records if r.get("cost") is not None]
    bests = [
        (int(r["iteration"]), r["best_cost"]) for r in records if r.get("best_cost") is not None
    ]
    if not costs:
        return '<p class="dim">no rollout succeeded: no cost curve</p>'
    k = max(int(records[-1]["iteration"]), 1)
    high = _nice_ceiling(max(c for _, c in costs))

    def x(i: float) -> float:
        return left + (width - left - right) * i / k

    def y(c: float) -> float:
        return top + (height - top - bottom) * (1 - c / high)

    parts = [
        f'<svg class="curve" width="{width}" height="{height}" viewBox="0 0 {width} {height}" '
        'role="img" aria-label="cost per iteration">'
    ]
    parts.append(f'<line x1="{left}" y1="{y(0)}" x2="{width - right}" y2="{y(0)}" stroke="#999"/>')
    parts.append(f'<line x1="{left}" y1="{top}" x2="{left}" y2="{y(0)}" stroke="#999"/>')
    step = max(1, round(k / 10))
    for i in range(0, k + 1, step):
        parts.append(f'<text x="{x(i):.1f}" y="{height - 12}" font-size="11" '
                     f'text-anchor="middle">{i}</text>')  # fmt: skip
    for fraction in (0.0, 0.5, 1.0):
        value = high * fraction
        parts.append(f'<text x="{left - 4}" y="{y(value) + 4:.1f}" font-size="11" '
                     f'text-anchor="end">{value:.3g}</text>')  # fmt: skip
    parts.append(f'<text x="{(left + width) / 2}" y="{height - 1}" font-size="11" '
                 f'text-anchor="middle">iteration</text>')  # fmt: skip
    parts.append(f'<text x="12" y="{(top + height - bottom) / 2}" font-size="11" '
                 f'transform="rotate(-90 12 {(top + height - bottom) / 2})" '
                 f'text-anchor="middle">cost [{_e(unit)}]</text>')  # fmt: skip
    line = " ".join(f"{x(i):.1f},{y(c):.1f}" for i, c in bests)
    parts.append(f'<polyline points="{line}" fill="none" stroke="#D55E00" stroke-width="2"/>')
    for i, c in costs:
        parts.append(f'<circle cx="{x(i):.1f}" cy="{y(c):.1f}" r="3" fill="#0072B2">'
                     f"<title>iteration {i}: {c:.4f} {_e(unit)}</title></circle>")  # fmt: skip
    parts.append(f'<text x="{left}" y="14" font-size="11"><tspan fill="#0072B2">&#9679; cost '
                 'of the iteration</tspan>  <tspan fill="#D55E00">&#8212; best so far</tspan>'
                 "</text>")  # fmt: skip
    return "".join(parts) + "</svg>"


def _nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 2.5, 5 x 10^n at or above `value` (an axis's top)."""
    if not value > 0:
        return 1.0
    magnitude = 10 ** np.floor(np.log10(value))
    for step in (1, 2, 2.5, 5, 10):
        if step * magnitude >= value * (1 - 1e-12):
            return float(step * magnitude)
    return float(10 * magnitude)


def _iteration_table(run: Run, records: Sequence[Mapping[str, Any]], unit: str) -> str:
    task = records[0]["task"]
    dim = max((len(r["theta"]) for r in records if r.get("theta")), default=0)
    names = param_names(task, dim)
    head = "".join(f"<th>{_e(n)}</th>" for n in names)
    rows = []
    for r in records:
        theta = list(r.get("theta") or [])
        cells = "".join(f"<td>{float(v):.3f}</td>" for v in theta)
        cells += "<td>-</td>" * (dim - len(theta))
        cost = "failed" if r.get("failed") else f"{float(r['cost']):.4f}"
        best = "-" if r.get("best_cost") is None else f"{float(r['best_cost']):.4f}"
        error = " ".join(f"{float(v):.3f}" for v in r.get("error") or []) or "-"
        proposal = r.get("proposal") if isinstance(r.get("proposal"), Mapping) else {}
        attempts = proposal.get("attempts") if isinstance(proposal.get("attempts"), list) else None
        if attempts is None:
            llm = "-"
        else:
            cached = sum(bool(a.get("cached")) for a in attempts if isinstance(a, Mapping))
            llm = f"{len(attempts)} ({cached} cached)"
            llm += ", fallback" if proposal.get("fallback") else ""
        mark = ' class="best"' if r["iteration"] == records[-1].get("best_iteration") else ""
        rows.append(
            f"<tr{mark}><td>{r['iteration']}</td>{cells}<td>{cost}"
            f"{' (clipped)' if r.get('clipped') else ''}</td><td>{best}</td>"
            f'<td class="l">{error}</td><td class="l">{_e(llm)}</td></tr>'
        )
    return (
        f'<table class="iterations"><thead><tr><th>it</th>{head}<th>cost [{_e(unit)}]</th>'
        f'<th>best [{_e(unit)}]</th><th class="l">error [{_e(unit)}]</th>'
        f'<th class="l">LLM requests</th></tr></thead><tbody>{"".join(rows)}</tbody></table>'
    )


def _episode_section(run: Run, summary: Summary, page: EpisodePage) -> str:
    first, last = page.first, page.last
    task, method, model = first["task"], first["method"], first.get("model")
    unit = summary.unit(task)
    name = display_name(method, model, summary.models)
    title = f"{task} · {name} · instance {first['instance']}"
    facts = [
        ("status", f"{page.status}, iterations 0..{last['iteration']} of K = {run.iterations}"),
        ("goal", f"({', '.join(f'{float(v):.3f}' for v in first['goal'])}) {unit}"),
        ("hidden tau", ", ".join(f"{k} {v:.4g}" for k, v in (first.get("tau") or {}).items())),
    ]
    if last.get("best_cost") is not None:
        best = page.records[int(last["best_iteration"])]
        facts.append(
            ("best", f"iteration {best['iteration']}: cost {float(best['cost']):.4f} {unit}; "
                     f"{named_theta(task, best.get('theta'))}")
        )  # fmt: skip
    rows = "".join(f'<tr><th class="l">{_e(k)}</th><td>{_e(v)}</td></tr>' for k, v in facts)
    parts = [
        f'<section class="episode" id="{page.anchor}" data-task="{_e(task)}" '
        f'data-method="{_e(method)}" data-instance="{first["instance"]}">',
        f'<p><a href="#list">&#8592; all episodes</a></p><h3>{_e(title)}</h3>',
        f'<table class="facts">{rows}</table>',
        _cost_svg(page.records, unit),
    ]
    if page.video is not None:
        parts.append(
            f"<p>best rollout (iteration {last['best_iteration']}):</p>"
            f'<video controls muted preload="metadata" width="{VIDEO_SIZE[0]}" '
            f'height="{VIDEO_SIZE[1]}" src="{_e(page.video)}"></video>'
        )
    parts.append(_iteration_table(run, page.records, unit))
    proposals = [r for r in page.records if isinstance(r.get("proposal"), Mapping)]
    if proposals:
        parts.append("<h3>Proposals</h3>")
        for r in proposals:
            text = proposal_text(run, page.records, model, int(r["iteration"]))
            cost = "failed" if r.get("failed") else f"cost {float(r['cost']):.4f} {unit}"
            asked = "prompt" in r["proposal"]
            llm = "prompt and replies" if asked else "recorded values"
            open_ = " open" if len(proposals) == 1 else ""
            parts.append(
                f'<details class="proposal" data-iteration="{r["iteration"]}" '
                f'data-llm="{str(asked).lower()}"{open_}><summary>'
                f"iteration {r['iteration']}: {cost} ({llm})</summary><pre>{_e(text)}</pre>"
                "</details>"
            )
    parts.append("</section>")
    return "".join(parts)


def _episode_list(summary: Summary, pages: Sequence[EpisodePage]) -> str:
    def options(field: str, values: Sequence[str]) -> str:
        items = "".join(f'<option value="{_e(v)}">{_e(v)}</option>' for v in values)
        every = f'<option value="">every {field}</option>'
        return f'<select data-filter="{field}" aria-label="{field}">{every}{items}</select>'

    tasks = list(dict.fromkeys(p.first["task"] for p in pages))
    methods = list(dict.fromkeys(p.first["method"] for p in pages))
    statuses = list(dict.fromkeys(p.status for p in pages))
    filters = (
        '<div class="filters"><input data-filter="text" type="search" '
        'placeholder="filter episodes" aria-label="filter episodes">'
        f"{options('task', tasks)}{options('method', methods)}{options('status', statuses)}"
        f'<span class="dim"><span id="shown">{len(pages)}</span> of {len(pages)} shown</span>'
        "</div>"
    )
    head = "".join(
        f'<th class="{c}">{_e(h)}</th>'
        for h, c in (("task", "l"), ("method", "l"), ("model", "l"), ("instance", ""),
                     ("status", "l"), ("theta_0 cost", ""), ("final best cost", ""),
                     ("best iteration", ""), ("LLM fallbacks", ""), ("cached replies", ""))
    )  # fmt: skip
    rows = []
    for p in pages:
        first, last = p.first, p.last
        task, method, model = first["task"], first["method"], first.get("model")
        unit = summary.unit(task)
        start = "failed" if first.get("failed") else f"{float(first['cost']):.4f}"
        final = last.get("best_cost")
        proposals = [r["proposal"] for r in p.records if isinstance(r.get("proposal"), Mapping)]
        fallbacks = sum(bool(q.get("fallback")) for q in proposals)
        attempts = [
            a for q in proposals for a in (q.get("attempts") or []) if isinstance(a, Mapping)
        ]
        cached = sum(bool(a.get("cached")) for a in attempts)
        rows.append(
            f'<tr data-task="{_e(task)}" data-method="{_e(method)}" data-status="{p.status}">'
            f'<td class="l"><a href="#{p.anchor}">{_e(task)}</a></td>'
            f'<td class="l">{_e(method_label(method))}</td><td class="l">{_e(model or "-")}</td>'
            f'<td>{first["instance"]}</td><td class="l">{p.status}</td>'
            f'<td data-sort="{first.get("cost") or ""}">{start} {_e(unit)}</td>'
            f'<td data-sort="{"" if final is None else final}">'
            f"{'-' if final is None else f'{float(final):.4f}'} {_e(unit)}</td>"
            f"<td>{'' if last.get('best_iteration') is None else last['best_iteration']}</td>"
            f"<td>{fallbacks if proposals else '-'}</td>"
            f"<td>{f'{cached}/{len(attempts)}' if attempts else '-'}</td></tr>"
        )
    return (
        f'{filters}<table id="episodes" class="sortable"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table>"
    )


def _pages(run: Run, summary: Summary) -> list[EpisodePage]:
    status = {(e.task, e.method, e.model, e.instance): e.status for e in summary.episodes}
    episodes = group_episodes(run.records)
    order = {task: i for i, task in enumerate(summary.tasks)}
    rows = {row: i for i, row in enumerate(summary.rows)}
    keys = sorted(episodes, key=lambda k: (order.get(k[0], 0), rows.get((k[1], k[2]), 0), k[3]))
    return [
        EpisodePage(anchor=f"ep-{n}", records=episodes[key], status=status[key])
        for n, key in enumerate(keys)
    ]


# ---------------------------------------------------------------------------------- videos


def render_videos(
    pages: Sequence[EpisodePage], media: Path, notes: list[str],
    progress: Callable[[str], None] | None = None,
) -> None:  # fmt: skip
    """Render the best rollout of every episode of a simulated task into `media`, one .mp4 per
    episode (the same task, instance and theta rendered once); set each page's `video`."""
    import icpi.tasks

    media.mkdir(parents=True, exist_ok=True)
    done: dict[tuple, str] = {}
    for number, page in enumerate(pages, start=1):
        last = page.last
        task_name = page.first["task"]
        if last.get("best_iteration") is None or task_name not in icpi.tasks.names():
            continue
        task = icpi.tasks.make(task_name)
        if not task.deterministic:
            continue
        best = page.records[int(last["best_iteration"])]
        key = (task_name, int(page.first["instance"]), tuple(best["theta"]))
        if key not in done:
            if progress is not None:
                progress(f"video {number} of {len(pages)} ({task_name})")
            path = media / f"{page.anchor}.mp4"
            rendered = icpi.tasks.render_rollout(
                task.sample(int(page.first["instance"])), best["theta"], path,
                width=VIDEO_SIZE[0], height=VIDEO_SIZE[1],
            )  # fmt: skip
            if float(rendered.rollout.cost) != float(best["cost"]):
                notes.append(
                    f"{page.anchor}: the rendered rollout cost {rendered.rollout.cost!r}, the "
                    f"record {best['cost']!r} (the simulation does not reproduce the run)"
                )
            done[key] = f"{media.name}/{path.name}"
        page.video = done[key]


# ------------------------------------------------------------------------------------ page


def html_page(
    run: Run, summary: Summary, pages: Sequence[EpisodePage], notes: Sequence[str]
) -> str:
    """The whole report.html (module docstring)."""
    config = run.config or {}
    models = ", ".join(summary.models) or "none"
    facts = [
        ("run", str(run.folder)),
        ("tasks", ", ".join(f"{t} [{summary.unit(t)}]" for t in summary.tasks)),
        ("methods", ", ".join(summary.name(r) for r in summary.rows)),
        ("models", models),
        ("K (iterations)", str(run.iterations)),
        ("instances", ", ".join(map(str, config.get("instances", []))) or "-"),
        ("episodes", f"{len(pages)} ("
                     + ", ".join(f"{sum(p.status == s for p in pages)} {s}"
                                 for s in ("complete", "failed", "incomplete")) + ")"),
        ("icpi version", str(config.get("icpi_version", "-"))),
        ("created", str(config.get("created", "-"))),
    ]  # fmt: skip
    if summary.llm.proposals:
        facts.append(("LLM", summary.llm.text().removeprefix("LLM: ")))
    fact_rows = "".join(f'<tr><th class="l">{_e(k)}</th><td>{_e(v)}</td></tr>' for k, v in facts)
    note_items = "".join(f"<li>{_e(n)}</li>" for n in notes)
    caption = (
        f"Final best cost after K = {summary.iterations} iterations, mean (std) over instances "
        "(std: ddof = 0), in each task's unit; lower is better; bold: lowest mean per task."
    )
    linear = _png(convergence_figure(summary))
    log = _png(convergence_figure(summary, log=True))
    return "".join(
        [
            '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            '<link rel="icon" href="data:,">',
            f"<title>icpi report: {_e(run.folder.name)}</title><style>{CSS}</style></head><body>",
            f"<header><h1>icpi report: {_e(run.folder.name)}</h1></header><main>",
            f'<table class="facts" id="facts">{fact_rows}</table>',
            f'<ul class="notes">{note_items}</ul>' if note_items else "",
            f"<h2>Table 1: final best cost</h2><p>{_e(caption)}</p>",
            _table1(summary),
            _table2(summary),
            "<h2>Convergence</h2>",
            f'<p><img class="plot" id="convergence" alt="best cost so far per iteration" '
            f'src="{linear}"></p>',
            f'<p><img class="plot" id="convergence-log" alt="best cost so far, log scale" '
            f'src="{log}"></p>',
            '<h2 id="list">Episodes</h2>',
            "<p>Click a column's header to sort, a task to open the episode.</p>",
            _episode_list(summary, pages),
            "".join(_episode_section(run, summary, p) for p in pages),
            f"</main><script>{SCRIPT}</script></body></html>\n",
        ]
    )


def write_html(
    results: str | Path,
    out: str | Path | None = None,
    *,
    videos: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Write ``report.html`` for a run folder into it (or `out`); returns its path. With
    `videos`, the best rollout of each simulated episode is rendered into ``report-media/``
    beside it (needs an offscreen GL backend, `icpi.tasks.render`)."""
    run = load_run(results)
    summary = summarise_run(run)
    notes = list(run.notes)
    target = Path(out) if out is not None else run.folder
    target.mkdir(parents=True, exist_ok=True)
    pages = _pages(run, summary)
    if videos:
        render_videos(pages, target / MEDIA_DIR, notes, progress)
    path = target / REPORT_HTML
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(html_page(run, summary, pages, notes), encoding="utf-8")
    tmp.replace(path)
    return path
