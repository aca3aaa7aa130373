"""The HTML report in a real browser: headless Chromium loads it without console errors, and
every figure the report made is on the page and decodes to an image.

Skipped, with a message, where Chromium is not installed (Debian: ``apt-get install
chromium``).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest
from cli_helpers import run_cli

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                               "google-chrome")) if p), None)

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                "(apt-get install chromium); the HTML report was not "
                                "checked in a browser")

#: a page beside the report that loads it in a frame and writes what it found into its DOM
#: (the report itself holds no script)
PROBE = """<!DOCTYPE html><html><body><iframe id="r" src="report.html"
style="width:1200px;height:900px"></iframe><script>
document.getElementById("r").addEventListener("load", function () {
  var d = this.contentDocument, imgs = Array.from(d.images);
  var out = {figures: d.querySelectorAll("figure").length, images: imgs.length,
             decoded: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; })
                          .length,
             banner: (d.getElementById("verdict") || {}).textContent || "",
             first: (d.querySelector("section.summary h3") || {}).textContent || ""};
  var p = document.createElement("pre"); p.id = "probe";
  p.textContent = JSON.stringify(out); document.body.appendChild(p);
});
</script></body></html>"""


def _chromium(page, tmp_path):
    """(DOM after load, stderr) of ``page`` in headless Chromium."""
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--allow-file-access-from-files", "--enable-logging=stderr", "--v=0",
           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=20000",
           "--dump-dom", page.as_uri()]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180,
                          stdin=subprocess.DEVNULL)
    return done.stdout, done.stderr


def test_the_html_report_loads_in_chromium_with_every_figure(tmp_path, capsys):
    run = tmp_path / "run.h5"
    code, _, _ = run_cli(["iterate", "--plant", "lab", "--record", "northridge-sylmar-090",
                          "--pga", "0.1", "--iterations", "2", "-o", run, "--json"], capsys)
    assert code == 0
    rep = tmp_path / "rep"
    code, out, _ = run_cli(["report", run, "-o", rep, "--format", "html,png", "--json"],
                           capsys)
    assert code == 0
    figures = json.loads(out)["figures"]
    assert len(figures) >= 6
    (rep / "probe.html").write_text(PROBE)
    dom, err = _chromium(rep / "probe.html", tmp_path)
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, f"the probe did not run; chromium said: {err[-2000:]}"
    probe = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert probe["figures"] == probe["images"] == probe["decoded"] == len(figures), probe
    assert probe["banner"].startswith(("PASS", "FAIL"))
    assert probe["first"] == "Verdict"  # the one-page summary starts with the verdict
    # the report's own page: no console error, no failed load
    _, err = _chromium(rep / "report.html", tmp_path)
    console = [ln for ln in err.splitlines() if "CONSOLE" in ln or "Failed to load" in ln
               or "Uncaught" in ln]
    assert console == [], console
