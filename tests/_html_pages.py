"""Helpers for the report-page tests: the links of a page, and its width in a real headless browser.

:func:`local_targets` parses a page with :mod:`html.parser` and returns every ``src`` / ``href``;
:func:`page_tables` and :func:`page_figures` return the text of its tables and its images.
:func:`browser_scroll_width` opens a copy of the page with a one-line probe script in headless
Chromium at a 1280 x 900 window (``--dump-dom``) and reads ``document.documentElement.scrollWidth``;
:func:`browser_screenshot` writes a PNG of the page. Both need a Chromium or Chrome executable
(``BORESIGHT_BROWSER``, else ``chromium``, ``chromium-browser``, ``google-chrome`` on ``PATH``);
:func:`find_browser` returns None where there is none, and the tests skip with that reason.
"""

import html.parser
import os
import pathlib
import re
import shutil
import subprocess

import pytest

__all__ = [
    "BROWSER",
    "browser_screenshot",
    "browser_scroll_width",
    "check_links_resolve",
    "check_page_width",
    "find_browser",
    "local_targets",
    "needs_browser",
    "page_figures",
    "page_tables",
]

WINDOW = (1280, 900)
_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
_PROBE = (
    '<script>window.addEventListener("load",()=>{document.body.insertAdjacentHTML("beforeend",'
    '"<pre id=\\"probe\\">scrollWidth="+document.documentElement.scrollWidth+" innerWidth="'
    '+window.innerWidth+"</pre>")})</script>'
)


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.targets = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("src", "href"):
                self.targets.append((tag, name, value))


def local_targets(text):
    """Every ``(tag, attribute, value)`` of a ``src`` or ``href`` in the HTML ``text``."""
    p = _Links()
    p.feed(text)
    p.close()
    return p.targets


class _Tables(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.tables = {}
        self.figures = []
        self._section = None
        self._title = None
        self._row = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        if tag == "h2":
            self._title = ""
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "img":
            a = dict(attrs)
            self.figures.append((a.get("alt"), a.get("src")))

    def handle_endtag(self, tag):
        if tag == "h2":
            self._section, self._title = self._title, None
        elif tag in ("td", "th"):
            self._row.append(self._cell)
            self._cell = None
        elif tag == "tr":
            self.tables.setdefault(self._section, []).append(tuple(self._row))
            self._row = None

    def handle_data(self, data):
        if self._title is not None:
            self._title += data
        elif self._cell is not None:
            self._cell += data


def _parse_tables(text):
    p = _Tables()
    p.feed(text)
    p.close()
    return p


def page_tables(text):
    """The rows (tuples of cell text, the column names first) of each table of the HTML ``text``, by the
    title of the section it is in (None for the top table)."""
    return _parse_tables(text).tables


def page_figures(text):
    """``(alt, src)`` of every image of the HTML ``text``, in page order."""
    return _parse_tables(text).figures


def find_browser():
    """Path of a Chromium/Chrome executable, or None."""
    env = os.environ.get("BORESIGHT_BROWSER")
    if env:
        return shutil.which(env) or (env if os.path.isfile(env) else None)
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(browser, *args, timeout=90):
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           f"--window-size={WINDOW[0]},{WINDOW[1]}", *args]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


def browser_scroll_width(browser, page, tmp_dir):
    """``(scrollWidth, innerWidth)`` [CSS px] of ``page`` in a 1280 x 900 headless window.

    The probe copy is written beside ``page`` (so relative images load) under ``tmp_dir``'s name
    and removed afterwards.
    """
    probe = page.with_name(f"_probe_{tmp_dir.name}.html")
    probe.write_text(
        page.read_text(encoding="utf-8").replace("</body>", _PROBE + "</body>"), encoding="utf-8"
    )
    try:
        res = _run(browser, "--dump-dom", probe.resolve().as_uri())
    finally:
        probe.unlink()
    m = re.search(r"scrollWidth=(\d+) innerWidth=(\d+)", res.stdout)
    if m is None:
        raise AssertionError(
            f"no probe output from {browser} (status {res.returncode}): {res.stderr[-2000:]}"
        )
    return int(m.group(1)), int(m.group(2))


def browser_screenshot(browser, page, png, height=WINDOW[1]):
    """A PNG of ``page`` at 1280 px wide and ``height`` px high; returns the path."""
    _run(browser, "--hide-scrollbars", f"--window-size={WINDOW[0]},{height}", f"--screenshot={png}",
         page.resolve().as_uri())  # fmt: skip
    return png


def check_links_resolve(report_dir):
    """Every src/href of REPORT_DIR/index.html is a relative path to a file inside REPORT_DIR."""
    report_dir = pathlib.Path(report_dir)
    targets = local_targets((report_dir / "index.html").read_text(encoding="utf-8"))
    assert targets, "no links at all"
    root = report_dir.resolve()
    for tag, attr, value in targets:
        assert "://" not in value, (tag, attr, value)
        assert not value.startswith(("/", "#", "data:")), (tag, attr, value)
        path = (report_dir / value).resolve()
        assert path.is_relative_to(root), (tag, attr, value)
        assert path.is_file(), (tag, attr, value)
    return {v for _, _, v in targets}


BROWSER = find_browser()
needs_browser = pytest.mark.skipif(
    BROWSER is None, reason="no Chromium/Chrome executable (set BORESIGHT_BROWSER or install chromium)"
)


def check_page_width(page, tmp_dir):
    """The page's scroll width in the 1280 px headless window is at most the window's width."""
    width, inner = browser_scroll_width(BROWSER, page, tmp_dir)
    assert inner == WINDOW[0]
    assert width <= WINDOW[0], f"{page} is {width} px wide in a {WINDOW[0]} px window"
    return width
