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
    page_figures,
    page_tables,
)
from tests._scenarios import SHORT
from tests.calibration._acquisition_runs import offset_nominal_copy

GAPS = "Tracker gaps (steps > 1 s)"
REPAIRS = "Repairs (records changed and kept, not rejected)"
ACQUISITION = "Star acquisition"
FIGURES = [
    ("Moving-window errors over the scan (δφe, δφx)", "figures/window_errors.png"),
    ("Transit residuals on the focal plane", "figures/focal_plane_residuals.png"),
    ("Star-tracker head availability", "figures/head_availability.png"),
    ("Trace of the CCD line on the sky ([SB] Fig. 4)", "figures/ccd_trace_sky.png"),
]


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


def test_extra_tables_and_figures_are_pinned(report):
    """The gap, repair and acquisition tables and the figures of the page, as the code gave them."""
    text = (report / "index.html").read_text(encoding="utf-8")
    tables = page_tables(text)
    assert tables[GAPS] == [
        ("series", "start t_s", "end t_s", "duration [s]", "heads without usable data", "inside the gap"),
        ("none", "–", "–", "–", "–", "–"),
    ]
    streams = [
        "star_trackers",
        *(f"star_trackers[{k}]" for k in range(4)),
        "telescope_stars",
        "orbit",
        "catalog",
    ]
    assert tables[REPAIRS] == [
        ("stream", "records repaired", "repair: records"),
        *((s, "0", "none") for s in streams),
    ]
    assert tables[ACQUISITION] == [
        ("item", "value"),
        ("mode used", "a_priori"),
        ("consensus support (transits)", "27 (ok)"),
        ("alignment offset found, V axes [arcsec]", "49.71, -82.37, -139.21"),
        ("wide acquisition", "not run: the a-priori pass sufficed"),
    ]
    assert page_figures(text) == FIGURES


def test_wide_acquisition_rows_are_pinned(report, tmp_path):
    """With the nominal mount turned by 3000 arcsec in roll, the page lists the wide acquisition it ran."""
    run = offset_nominal_copy(report.parent / "run", tmp_path / "run", 3000.0, 0)
    calibrate_run(run, tmp_path / "report")
    text = (tmp_path / "report" / "index.html").read_text(encoding="utf-8")
    assert page_tables(text)[ACQUISITION] == [
        ("item", "value"),
        ("mode used", "acquisition"),
        ("consensus support (transits)", "27 (ok)"),
        ("alignment offset found, V axes [arcsec]", "3051.25, -81.35, -139.81"),
        ("wide acquisition", "ran (prior inconsistent): acquired"),
        ("candidate pairs that voted", "1160"),
        ("best mode support / significant from", "27 / 7"),
        ("false-lock probability", "3.2e-70"),
        ("acquired offset, V axes [arcsec]", "3051.2, -81.4, -139.8"),
        ("matched: a-priori pass / refined pass", "27 / 27"),
    ]
    assert page_figures(text) == FIGURES


@needs_browser
def test_page_fits_a_1280_px_window_in_a_real_browser(report, tmp_path):
    width, inner = browser_scroll_width(BROWSER, report / "index.html", tmp_path)
    assert inner == WINDOW[0]
    assert width <= WINDOW[0]
    png = browser_screenshot(BROWSER, report / "index.html", tmp_path / "page.png")
    assert png.stat().st_size > 10_000  # something was drawn
