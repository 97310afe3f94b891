"""The report page of ``amosctl experiment all``: one self-contained ``index.html`` over every figure.

For each experiment: its figures (relative links to the PNGs beside the page, each linking its SVG), a
caption saying what the paper found, what this run measured and the verdict, the criterion, and the exact
command that regenerates it; a table of all verdicts on top. No script, no stylesheet or font from the
network: the page opens from a folder, a zip or an artefact store as it is (the browser test,
``tests/experiments/test_report_browser.py``, checks every image loads and the console stays clean).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from amosctl.app.experiment import ExperimentResult

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin-bottom: 2em; }
td, th { border: 1px solid #bbb; padding: 4px 8px; vertical-align: top; font-size: 0.9em; }
.pass { background: #d8f5d0; } .fail { background: #f8d7d3; } .not-reproduced { background: #eee; }
figure { margin: 1em 0; } img { max-width: 100%; border: 1px solid #ddd; }
code { background: #f3f3f3; padding: 1px 4px; }
"""


def _esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def render_report(results: Sequence[ExperimentResult], out: Path, *, quick: bool) -> str:
    """The page's HTML; image links are relative to ``out`` (the page's folder)."""
    from amosctl import __version__
    from amosctl.outputs import REPORT_GENERATOR

    rows = []
    for r in results:
        rows.append(
            f'<tr class="{_esc(r.verdict.status)}"><td><a href="#{_esc(r.name)}">{_esc(r.name)}</a></td>'
            f"<td>{_esc(r.figure)}</td><td>{_esc(r.verdict.paper)}</td><td>{_esc(r.verdict.measured)}</td>"
            f"<td><b>{_esc(r.verdict.status)}</b></td></tr>"
        )
    sections = []
    for r in results:
        figs = []
        for key, path in r.files.items():
            if not key.endswith(".png"):
                continue
            rel = Path(path).resolve().relative_to(out.resolve()).as_posix()
            svg = rel[: -len(".png")] + ".svg"
            figs.append(
                f'<figure><a href="{_esc(svg)}"><img src="{_esc(rel)}" alt="{_esc(r.name)}: {_esc(key)}"></a>'
                f'<figcaption>{_esc(key)} (<a href="{_esc(svg)}">SVG</a>)</figcaption></figure>'
            )
        numbers = [
            Path(r.files[k]).resolve().relative_to(out.resolve()).as_posix()
            for k in ("json", "csv")
            if k in r.files
        ]
        links = " ".join(f'<a href="{_esc(n)}">{_esc(Path(n).name)}</a>' for n in numbers)
        failed = f"<p>Failed cells: {_esc('; '.join(r.failed))}</p>" if r.failed else ""
        notes = f"<p>Note: {_esc(r.notes)}</p>" if r.notes else ""
        sections.append(
            f'<section id="{_esc(r.name)}"><h2>{_esc(r.name)}: {_esc(r.title)} (paper {_esc(r.figure)})</h2>'
            f'<p class="{_esc(r.verdict.status)}"><b>Verdict: {_esc(r.verdict.status)}</b></p>'
            f"<p><b>Paper:</b> {_esc(r.paper)}</p>"
            f"<p><b>Criterion:</b> {_esc(r.criterion)}</p>"
            f"<p><b>Paper's value:</b> {_esc(r.verdict.paper)}<br>"
            f"<b>Measured:</b> {_esc(r.verdict.measured)}</p>"
            f"{notes}{failed}"
            f"<p><b>Regenerate:</b> <code>{_esc(r.command)}</code> ({r.cells} cells: {r.ran} run, {r.cached} "
            f"cached, {r.wall_s:.0f} s). Numbers: {links}</p>"
            + ("".join(figs) or "<p>No figure: nothing was measured.</p>")
            + "</section>"
        )
    title = "amosctl: the experiments of Manoonpong, Parlitz &amp; Wörgötter (2013) in the simulator"
    kind = "quick version (--quick: fewer MIs, seeds and shorter walks)" if quick else "full version"
    return (
        "<!DOCTYPE html>\n"
        f'<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="{REPORT_GENERATOR} '
        f'{_esc(__version__)}"><title>amosctl experiments</title>'
        '<link rel="icon" href="data:,">'
        f"<style>{STYLE}</style></head><body>"
        f"<h1>{title}</h1><p>{_esc(kind)}; docs/experiments.md explains each experiment and its criterion. "
        f"Regenerate everything: <code>amosctl experiment all{' --quick' if quick else ''} "
        f"--out {_esc(out)}</code></p>"
        "<table><tr><th>experiment</th><th>paper</th><th>paper's result</th>"
        "<th>ours</th><th>verdict</th></tr>"
        + "".join(rows)
        + "</table>"
        + "".join(sections)
        + "</body></html>\n"
    )


def write_report(results: Sequence[ExperimentResult], out: Path, *, quick: bool, force: bool = False) -> Path:
    """Write ``out/index.html`` through the output guard; its path."""
    from amosctl.outputs import REPORT_PAGE, write_output

    path = out / "index.html"
    write_output(path, render_report(results, out, quick=quick).encode("utf-8"), REPORT_PAGE, force=force)
    return path


__all__ = ["render_report", "write_report"]
