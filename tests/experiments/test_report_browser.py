"""The report page in a real browser: headless Chromium loads ``index.html`` of a quick suite (a subset
of ``amosctl experiment all --quick``, to keep the test near a minute), every figure decodes
(``naturalWidth > 0``) and the console stays silent. Skipped with the reason where Chromium is absent
outside CI (tests/browser_helpers.py); ``.ci/run`` installs it."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
from browser_helpers import require_chromium

from amosctl.app.experiment import ExperimentRequest, run_all

SUBSET = ["cpg-frequency", "searching", "elevation"]
CHECKER = (
    """<html><body><iframe id="f" src="index.html"></iframe><pre id="out">pending</pre><script>
document.getElementById("f").onload = () => {
  const imgs = [...document.getElementById("f").contentDocument.images];
  Promise.all(imgs.map(i => i.complete ? 0 : new Promise(r => { i.onload = i.onerror = r; }))).then(() => {
    document.getElementById("out").textContent = """
    """JSON.stringify(imgs.map(i => [i.getAttribute("src"), i.naturalWidth]));
  });
};
</script></body></html>"""
)


@pytest.mark.slow
def test_every_figure_of_the_report_loads_in_chromium_without_console_errors(tmp_path: Path) -> None:
    browser = require_chromium()
    out = tmp_path / "report"
    suite = run_all(ExperimentRequest(name="all", out=out, quick=True, workers=1), names=SUBSET)
    assert suite.index == out / "index.html"
    (tmp_path / "check.html").write_text(CHECKER.replace("index.html", "report/index.html"))
    cmd = [browser, "--headless", "--disable-gpu", "--no-sandbox", "--enable-logging=stderr", "--v=0",
           "--allow-file-access-from-files", "--virtual-time-budget=10000", "--dump-dom",
           (tmp_path / "check.html").as_uri()]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    match = re.search(r'<pre id="out">([^<]*)</pre>', done.stdout)
    assert match, done.stdout[-2000:] + done.stderr[-2000:]
    images = json.loads(match.group(1))
    expected = sum(1 for r in suite.results for k in r.files if k.endswith(".png"))
    assert len(images) == expected >= len(SUBSET)
    assert all(width > 0 for _, width in images), images
    console = [line for line in done.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console
