"""report.html as written: self-contained, its tables the tables', a page per episode."""

from __future__ import annotations

import csv
import html
import re

import pytest
from report_fakes import episode, icpi_run

from icpi.report import write_html, write_report


@pytest.fixture(autouse=True)
def fake_task(monkeypatch):
    from experiment_fakes import FakeTask, register_task

    register_task(monkeypatch, "fake", FakeTask)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = icpi_run(tmp_path_factory.mktemp("html") / "run", instances=(0, 1))
    write_report(folder)
    return folder


def test_the_page_needs_nothing_from_outside(run):
    text = write_html(run).read_text()
    # every src and href is inline data or a fragment of the page itself
    for target in re.findall(r'(?:src|href)="([^"]*)"', text):
        assert target.startswith(("data:", "#")), target
    assert "<script src" not in text and "@import" not in text and "url(" not in text
    assert text.count("data:image/png;base64,") == 2  # both convergence plots, embedded


def test_table_cells_carry_the_values_of_table_csv(run):
    text = write_html(run).read_text()
    cells = re.findall(r'<td class="stat[^"]*" ([^>]*)><span class="value">([^<]*)</span>', text)
    found = {}
    for attrs, shown in cells:
        values = dict(re.findall(r'data-([a-z]+)="([^"]*)"', attrs))
        found[(values["method"], values["model"], values["task"])] = (values, shown)
    rows = list(csv.DictReader((run / "table.csv").open()))
    assert len(rows) == len(found) == 2
    for row in rows:
        values, shown = found[(row["method"], row["model"], row["task"])]
        assert f"{float(values['mean']):.6g}" == row["mean"]
        assert f"{float(values['std']):.6g}" == row["std"]
        assert values["n"] == row["n"]
        assert shown == f"{float(row['mean']):.3f} ({float(row['std']):.3f})"


def test_every_episode_has_a_page_with_its_iterations_and_proposals(run):
    text = write_html(run).read_text()
    sections = re.findall(r'<section class="episode" id="(ep-\d+)"', text)
    assert len(sections) == 4  # (icpi, halfway) x 2 instances
    links = re.findall(r'<a href="#(ep-\d+)">', text)
    assert sorted(links) == sorted(sections)
    icpi = text[text.index('data-method="icpi" data-instance="0"') :]
    icpi = icpi[: icpi.index("</section>")]
    assert icpi.count('<details class="proposal"') == 3
    assert "<svg" in icpi and "cost per iteration" in icpi
    assert "x [m]" in icpi  # parameters under their names and units
    assert html.escape("You are a pattern generator machine.") in icpi
    assert html.escape('reply:  "nonsense"') in icpi
    assert "d=" in icpi  # the examples' distances


def test_a_run_with_an_unfinished_episode_writes_too(tmp_path):
    import json

    folder = tmp_path / "partial"
    folder.mkdir()
    records = episode("fake", "halfway", 0, [0.9, 0.4]) + episode("fake", "halfway", 1, [None])
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    text = write_html(folder, tmp_path / "out").read_text()
    assert "no rollout succeeded" in text
    assert 'data-status="failed"' in text and "assuming K = 1" in text
