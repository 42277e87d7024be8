"""Screenshots of a report.html in headless Chromium (Debian's chromium + chromium-driver,
driven by Selenium: ``pip install 'icpi[browser]'``), for docs/figures/.

    python scripts/report_screenshots.py runs/demo/report.html docs/figures

writes ``report-overview.png`` (the top of the page: the run, Table 1, the convergence plot)
and ``report-episode.png`` (the first LLM episode's page with a proposal opened). The browser
runs with a fresh profile and every background service off (no network).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars",
)  # fmt: skip


def main(page: Path, out: Path) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = "/usr/bin/chromium"
        for flag in (*FLAGS, f"--user-data-dir={profile}", "--window-size=1280,1400"):
            options.add_argument(flag)
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
        try:
            driver.get(page.resolve().as_uri())
            driver.save_screenshot(str(out / "report-overview.png"))
            link = driver.find_element(By.CSS_SELECTOR, "#episodes tr a")
            llm = driver.find_elements(By.CSS_SELECTOR, 'section.episode details[data-llm="true"]')
            if llm:
                section = llm[0].find_element(By.XPATH, "./ancestor::section")
                link = driver.find_element(
                    By.CSS_SELECTOR, f'#episodes a[href="#{section.get_attribute("id")}"]'
                )
            link.click()
            opened = driver.find_elements(
                By.CSS_SELECTOR, 'section.episode:target details[data-llm="true"] summary'
            )
            if len(opened) > 1:
                opened[1].click()
            driver.execute_script("window.scrollTo(0, document.querySelector(':target').offsetTop)")
            driver.save_screenshot(str(out / "report-episode.png"))
        finally:
            driver.quit()
    print(f"wrote {out / 'report-overview.png'} and {out / 'report-episode.png'}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))
