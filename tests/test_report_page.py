"""report.html is a real page: an HTML table with one row per method (the figures of the
text table), every figure embedded, a sorting script; rendered by a headless Chromium with no
console error, and a screenshot kept."""

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import pytest

from aej import cli

TASK = """\
robot: planar_3r
path: {kind: circle, center: [0.9, 1.2], radius: 0.3, laps: 1, points: 60}
initial: {q1: 0.3}
"""


class _Table(HTMLParser):
    """The rows of the page's table (header cells and data cells as text), and its images."""

    def __init__(self):
        super().__init__()
        self.rows, self.images, self._cell, self.scripts = [], [], None, 0

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th") and self.rows:
            self._cell = ""
        elif tag == "img":
            self.images.append(dict(attrs)["alt"])
        elif tag == "script":
            self.scripts += 1

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append(self._cell)
            self._cell = None


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    (folder / "circle.yaml").write_text(TASK)
    assert cli.main([str(folder / "circle.yaml"), "--method", "pinv,adaptive", "--out",
                     str(folder / "out"), "--quiet"]) == 0
    return folder / "out"


def test_the_table_is_an_html_table_with_the_runs_figures(report):
    page = _Table()
    page.feed((report / "report.html").read_text())
    header, *rows = page.rows
    assert header[0] == "method" and "task GCI" in header and "solved points" in header
    assert [r[0] for r in rows] == ["pinv", "adaptive"]
    compare = json.loads((report / "compare.json").read_text())
    for row, summary in zip(rows, compare["methods"]):
        cell = row[header.index("task GCI")]
        assert float(cell) == pytest.approx(summary["task_gci"], rel=1e-4)
        assert row[header.index("solved points")] == "60/60"
    assert "compare_ci.png" in page.images
    assert page.images.count("ci.png") == 2 and page.images.count("joints.png") == 2
    assert page.scripts == 1


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (Debian: apt install "
                                             "chromium)")
def test_the_page_renders_in_chromium_without_console_errors(report):
    shot = report / "report.png"
    done = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr",
         "--v=0", "--window-size=1280,2000", f"--screenshot={shot}",
         (report / "report.html").as_uri()], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    console = [line for line in done.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console
    assert shot.stat().st_size > 10_000
    # The script ran: the DOM the browser holds has the table, and no error left it broken.
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
                          (report / "report.html").as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    assert len(re.findall(r"<tr>", dom)) == 3
