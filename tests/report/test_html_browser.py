"""report.html opened in a real browser: Debian's headless Chromium, driven by Selenium
through Debian's matching chromedriver.

Skipped, saying why, where the browser, its driver or Selenium is missing
(``bash scripts/setup.sh --browser`` installs them; CI does it). The browser runs with a fresh
profile and every background service off, so it opens no connection of its own.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest
from report_fakes import icpi_run

from icpi.report import write_html, write_report

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1280,1000",
)  # fmt: skip

pytestmark = pytest.mark.browser


def _missing() -> str | None:
    for path, package in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not Path(path).is_file():
            return (
                f"no {path}: install Debian's {package} (apt-get install -y chromium "
                "chromium-driver, or bash scripts/setup.sh --browser)"
            )
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "Selenium is not installed (pip install 'icpi[browser]')"
    return None


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    reason = _missing()
    if reason:
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


@pytest.fixture(autouse=True)
def fake_task(monkeypatch):
    from experiment_fakes import FakeTask, register_task

    register_task(monkeypatch, "fake", FakeTask)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    folder = icpi_run(tmp_path_factory.mktemp("report") / "run", instances=(0, 1, 2))
    write_report(folder)
    return folder, write_html(folder)


def errors(driver) -> list[dict]:
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]


def test_the_page_loads_offline_without_console_errors(browser, page):
    _, path = page
    browser.get(path.as_uri())
    assert browser.title.startswith("icpi report")
    assert errors(browser) == []
    resources = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
    )
    assert all(r.startswith(("data:", "file:")) for r in resources), resources
    loaded = browser.execute_script(
        "return Array.from(document.images).map(i => [i.id, i.complete, i.naturalWidth])"
    )
    assert [i[0] for i in loaded] == ["convergence", "convergence-log"]
    assert all(complete and width > 0 for _, complete, width in loaded)


def test_the_shown_table_equals_table_csv(browser, page):
    folder, path = page
    browser.get(path.as_uri())
    cells = browser.execute_script(
        """return Array.from(document.querySelectorAll('#table1 td.stat')).map(td => ({
            method: td.dataset.method, model: td.dataset.model, task: td.dataset.task,
            mean: td.dataset.mean, std: td.dataset.std, n: td.dataset.n,
            shown: td.querySelector('.value').innerText}))"""
    )
    rows = list(csv.DictReader((folder / "table.csv").open()))
    assert len(cells) == len(rows) == 2
    by_key = {(c["method"], c["model"], c["task"]): c for c in cells}
    for row in rows:
        cell = by_key[(row["method"], row["model"], row["task"])]
        assert f"{float(cell['mean']):.6g}" == row["mean"]
        assert f"{float(cell['std']):.6g}" == row["std"]
        assert cell["n"] == row["n"]
        assert cell["shown"] == f"{float(row['mean']):.3f} ({float(row['std']):.3f})"
    assert errors(browser) == []


def test_an_episode_page_shows_its_prompt_and_replies(browser, page):
    from selenium.webdriver.common.by import By

    _, path = page
    browser.get(path.as_uri())
    section = browser.find_element(By.CSS_SELECTOR, 'section[data-method="icpi"]')
    assert not section.is_displayed()  # only the list shows until an episode is opened
    row = browser.find_element(By.CSS_SELECTOR, '#episodes tr[data-method="icpi"] a')
    row.click()
    assert section.is_displayed()
    details = section.find_element(By.CSS_SELECTOR, 'details[data-iteration="1"]')
    details.find_element(By.TAG_NAME, "summary").click()
    text = details.find_element(By.TAG_NAME, "pre").text
    assert "You are a pattern generator machine." in text
    assert 'reply: "nonsense"' in " ".join(text.split())
    assert "d=" in text
    assert errors(browser) == []


def test_the_episode_list_sorts_and_filters(browser, page):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    _, path = page
    browser.get(path.as_uri())

    def column(index: int) -> list[str]:
        rows = browser.find_elements(By.CSS_SELECTOR, "#episodes tbody tr")
        return [r.find_elements(By.TAG_NAME, "td")[index].text for r in rows if r.is_displayed()]

    headers = browser.find_elements(By.CSS_SELECTOR, "#episodes th")
    final = [h.text for h in headers].index("final best cost")
    headers[final].click()
    values = [float(v.split()[0]) for v in column(final)]
    assert values == sorted(values) and len(values) == 6
    headers[final].click()
    assert [float(v.split()[0]) for v in column(final)] == sorted(values, reverse=True)
    Select(browser.find_element(By.CSS_SELECTOR, 'select[data-filter="method"]')).select_by_value(
        "icpi"
    )
    assert len(column(1)) == 3 and set(column(1)) == {"ICPI"}
    assert browser.find_element(By.ID, "shown").text == "3"
    search = browser.find_element(By.CSS_SELECTOR, 'input[data-filter="text"]')
    search.send_keys("halfway")  # with method icpi chosen: nothing is both
    assert column(1) == []
    assert errors(browser) == []


def test_videos_of_the_best_rollouts_play(browser, tmp_path):
    """`--videos`: a real simulated episode's best rollout, rendered beside the page, plays."""
    import time

    from icpi.experiments import build_plans, run_benchmark
    from icpi.tasks.render import RenderError, check_backend

    try:
        check_backend()
    except RenderError as exc:
        pytest.skip(f"no offscreen rendering here: {exc}")
    folder = tmp_path / "slide"
    run_benchmark(build_plans(["slide"], ["lin-knn-20"]), instances=[0], iterations=1, out=folder)
    path = write_html(folder, videos=True)
    videos = sorted((folder / "report-media").glob("*.mp4"))
    assert [v.name for v in videos] == ["ep-0.mp4"]
    browser.get(path.as_uri() + "#ep-0")
    state = None
    for _ in range(50):  # metadata loads asynchronously
        state = browser.execute_script(
            "const v = document.querySelector('#ep-0 video');"
            "return [v.readyState, v.error && v.error.code, v.duration, v.videoWidth];"
        )
        if state[0] >= 1 or state[1]:
            break
        time.sleep(0.1)
    ready, error, duration, width = state
    assert error is None and ready >= 1, state  # Chromium decodes the H.264 file
    assert width == 480 and duration > 1.0
    assert errors(browser) == []
