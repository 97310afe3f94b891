"""How every benchmark reports: the machine's load, a timing's percentiles, a figure against its target.

The scripts run as ``python benchmarks/NAME.py`` from the repository root, so ``import _report`` finds
this file. The machine is shared (2 cores, other work running): the median is the headline figure, p95
and p99 show the tail, and every report says what the load was, so a noisy run can be told apart.

* :func:`load_line` / :func:`load_average`: ``os.getloadavg()`` as text / as a JSON value;
* :func:`percentiles` / :func:`percentiles_text`: median, p95 and p99 of a list of samples;
* :func:`vs_target`: a measured figure as a ratio of its target, and whether the target is met;
* :func:`ratio_text`: one median against another (e.g. the camera's cost: with / without).
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np

PERCENTILES = ("median", "p95", "p99")
"""The keys of :func:`percentiles`, in report order."""


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (for a JSON report)."""
    return [round(x, 2) for x in os.getloadavg()]


def load_line(before: Iterable[float] | None = None) -> str:
    """``load average 0.52 0.40 0.30 (1/5/15 min, 2 CPUs)``; with ``before`` (a :func:`load_average`
    taken at the start) also the 1 minute figure then."""
    one, five, fifteen = os.getloadavg()
    text = f"load average {one:.2f} {five:.2f} {fifteen:.2f} (1/5/15 min, {os.cpu_count()} CPUs)"
    if before is not None:
        text += f"; {list(before)[0]:.2f} at the start"
    return text


def percentiles(values: Iterable[float]) -> dict[str, float]:
    """Median, p95 and p99 of ``values`` (numpy's linear interpolation)."""
    a = np.asarray(list(values), dtype=float)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)),
    }


def percentiles_text(values: Iterable[float] | dict[str, float], unit: str, digits: int = 1) -> str:
    """``median 12.3 us, p95 14.0 us, p99 20.1 us`` from samples or from a :func:`percentiles` dict."""
    p = values if isinstance(values, dict) else percentiles(values)
    return ", ".join(f"{key} {p[key]:.{digits}f} {unit}" for key in PERCENTILES)


def vs_target(measured: float, target: float, unit: str = "", *, higher_is_better: bool = False) -> str:
    """``target <= 30 us: 0.41x of it, met``: the measured figure divided by its target."""
    ratio = measured / target
    met = ratio >= 1.0 if higher_is_better else ratio <= 1.0
    unit = f" {unit}" if unit else ""
    sign = ">=" if higher_is_better else "<="
    return f"target {sign} {target:g}{unit}: {ratio:.2f}x of it, {'met' if met else 'NOT met'}"


def ratio_text(numerator: float, denominator: float, what: str) -> str:
    """``with / without camera: 1.85x`` (``what`` names the two figures)."""
    return f"{what}: {numerator / denominator:.2f}x"
