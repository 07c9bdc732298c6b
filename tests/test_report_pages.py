"""The report page of ``boresight calibrate`` in a parser and in a real headless browser.

Every ``src`` and ``href`` of ``index.html`` names a file of the report directory; the page links
``result.json``, ``alignment.apm``, ``residuals.csv`` and each figure; in a 1280 px window it is no
wider than the window (wide tables scroll inside their own box). The browser test needs Chromium
(``apt-get install chromium``) and is skipped where there is none.
"""

import pytest

from boresight.jobs.calibrate import calibrate_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from tests._html_pages import (
    BROWSER,
    WINDOW,
    browser_screenshot,
    browser_scroll_width,
    check_links_resolve,
    needs_browser,
)
from tests._scenarios import SHORT


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    base = tmp_path_factory.mktemp("pages")
    simulate_to_dir(parse_scenario(SHORT), base / "run")
    calibrate_run(base / "run", base / "report", truth_path=base / "run" / "truth.json")
    return base / "report"


def test_every_src_and_href_resolves_to_a_report_file(report):
    linked = check_links_resolve(report)
    assert {"result.json", "alignment.apm", "residuals.csv"} <= linked
    figures = {f"figures/{p.name}" for p in (report / "figures").glob("*.png")}
    assert len(figures) == 4
    assert figures <= linked


@needs_browser
def test_page_fits_a_1280_px_window_in_a_real_browser(report, tmp_path):
    width, inner = browser_scroll_width(BROWSER, report / "index.html", tmp_path)
    assert inner == WINDOW[0]
    assert width <= WINDOW[0]
    png = browser_screenshot(BROWSER, report / "index.html", tmp_path / "page.png")
    assert png.stat().st_size > 10_000  # something was drawn
