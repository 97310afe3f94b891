"""The README's Python API example runs as written, in a fresh interpreter, and does what it says."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def api_example() -> str:
    """The first ```python block under the README's "## Python API" heading."""
    text = README.read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the README's Python API section has no python example"
    return blocks[0]


def test_the_readme_python_example_walks_and_replays_exactly(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", api_example()], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    walked = re.search(r"walked (-?[\d.]+) m forward at (\d+) J/m, ended: duration", done.stdout)
    assert walked is not None, done.stdout
    assert float(walked.group(1)) > 0.05  # 5 s on gravel: the robot really walked forward
    replayed = re.search(r"replayed (\d+) steps, max \|diff\| 0\.0$", done.stdout, flags=re.M)
    assert replayed is not None and int(replayed.group(1)) >= 134  # 5 s / 37.2 ms, plus the park
    assert (tmp_path / "logs" / "api-example.mcap").stat().st_size > 10_000
