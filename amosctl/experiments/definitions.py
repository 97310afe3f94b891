"""The paper's experiments as data: what to walk, what to measure, the paper's claim, the figure.

Each :class:`Experiment` names its figure of Manoonpong, Parlitz & Wörgötter (2013), a :class:`Grid` of
cells (fixed parameters, named conditions, swept axes, seeds) for the full run and a smaller one for
``--quick``, the cell function (:func:`amosctl.experiments.measure.walk_trace` for all of them), a
``summarise`` step (the cells' results -> the experiment's numbers and table rows), a :class:`Criterion`
(the paper's result as a check of those numbers, giving a :class:`Verdict`) and a ``figures`` builder
(numbers -> named matplotlib figures, :mod:`amosctl.experiments.figures`). :data:`REGISTRY` holds them by
name; ``amosctl experiment NAME`` and the report (docs/experiments.md) read nothing else.

Verdicts: ``pass`` (the simulator shows what the paper found, by the criterion), ``fail`` (the experiment
ran and the measured value misses the paper's) and ``not-reproduced`` (the simulator gave nothing to
compare: every cell fell or stuck, or a needed library, such as the camera's GL, is missing). Every
verdict is computed from the numbers of this run; none is written down in advance.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

from amosctl.experiments.sweep import Cell, ParamValue

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CELL_FN = "amosctl.experiments.measure:walk_trace"
Status = Literal["pass", "fail", "not-reproduced"]
Results = Sequence[tuple[Cell, Mapping[str, Any]]]


# ------------------------------------------------------------------------------------------- data types


@dataclass(frozen=True, slots=True)
class Grid:
    """The cells of an experiment: ``fixed`` parameters, each named condition's parameters (one
    condition when empty), the product of the ``axes`` values, and seeds 0..``seeds``-1."""

    fixed: Mapping[str, ParamValue]
    axes: tuple[tuple[str, tuple[ParamValue, ...]], ...] = ()
    conditions: tuple[tuple[str, Mapping[str, ParamValue]], ...] = ()
    seeds: int = 1

    def cells(self, experiment: str, seeds: int | None = None) -> list[Cell]:
        """Every cell, conditions outermost, then the axes in order, then seeds."""
        names = [name for name, _ in self.axes]
        conditions = self.conditions or (("", {}),)
        out = []
        for label, extra in conditions:
            for values in itertools.product(*(v for _, v in self.axes)):
                params: dict[str, ParamValue] = {
                    **self.fixed,
                    **extra,
                    **dict(zip(names, values, strict=True)),
                }
                if label:
                    params["condition"] = label
                out.extend(Cell.of(experiment, params, seed=s) for s in range(seeds or self.seeds))
        return out


@dataclass(frozen=True, slots=True)
class Verdict:
    status: Status
    paper: str
    """The paper's value, in words and numbers."""
    measured: str
    """What this run measured, with the numbers."""


@dataclass(frozen=True, slots=True)
class Criterion:
    """The paper's claim (``text``) as a check of an experiment's numbers."""

    text: str
    check: Callable[[Mapping[str, Any]], Verdict]


@dataclass(frozen=True, slots=True)
class Experiment:
    name: str
    figure: str
    """The paper's figure, e.g. ``Figure 3B``."""
    title: str
    paper: str
    """What the paper found (the report's caption)."""
    grid: Grid
    quick: Grid
    """The ``--quick`` version: fewer MIs, seeds and shorter walks (docs/experiments.md#quick)."""
    summarise: Callable[[Results], dict[str, Any]]
    """The cells' results -> the numbers (JSON) with ``rows`` (the CSV table)."""
    criterion: Criterion
    figures: Callable[[Mapping[str, Any]], dict[str, Figure]]
    fn: str = CELL_FN
    needs: tuple[str, ...] = ()
    """System libraries the cells need (``gl``: the simulator's camera)."""
    notes: str = ""

    def command(self, out: str = "experiments", *, quick: bool = False) -> str:
        """The command line that regenerates this experiment's files."""
        return f"amosctl experiment {self.name}{' --quick' if quick else ''} --out {out}"


# ----------------------------------------------------------------------------------------------- helpers


def median(values: Sequence[float | None]) -> float | None:
    xs = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(xs) if xs else None


def spread(values: Sequence[float | None]) -> tuple[float | None, float | None]:
    xs = [v for v in values if v is not None and math.isfinite(v)]
    return (min(xs), max(xs)) if xs else (None, None)


def rank_correlation(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's rho of paired values (average ranks for ties); None for fewer than three pairs."""
    if len(x) < 3:
        return None

    def ranks(v: Sequence[float]) -> list[float]:
        order = sorted(range(len(v)), key=lambda i: v[i])
        r = [0.0] * len(v)
        i = 0
        while i < len(order):
            j = i
            while j + 1 < len(order) and v[order[j + 1]] == v[order[i]]:
                j += 1
            for k in range(i, j + 1):
                r[order[k]] = (i + j) / 2
            i = j + 1
        return r

    rx, ry = ranks(x), ranks(y)
    mx, my = statistics.fmean(rx), statistics.fmean(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry, strict=True))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return None if sxx == 0 or syy == 0 else sxy / math.sqrt(sxx * syy)


def _groups(results: Results, *keys: str) -> dict[tuple[Any, ...], list[Mapping[str, Any]]]:
    """Results grouped by the cell parameters ``keys`` (in cell order)."""
    out: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for cell, r in results:
        p = cell.param_dict
        out.setdefault(tuple(p.get(k) for k in keys), []).append(r)
    return out


def _speed(r: Mapping[str, Any]) -> float | None:
    f, d = r.get("forward_m"), r.get("duration_s")
    return None if f is None or not d else f / d


def _fmt(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}"


def world_terrain(world: str) -> str:
    """The terrain class of the ground a world's robot starts on (the patch under the start)."""
    from amosctl.drivers.sim import load_world

    w = load_world(world)
    for p in w.patches:
        if p.x[0] <= w.start.x <= p.x[1] and p.y[0] <= w.start.y <= p.y[1]:
            return str(p.terrain)
    return str(w.patches[0].terrain) if w.patches else "hard"


def profile_for_ground(world: str) -> str:
    """The shipped profile made for a world's ground: the one whose ``[walk] terrain`` is the world's
    terrain class (``profiles/loose.toml`` for loose, ...), else ``flat`` (the base, hard ground).

    Read from the profiles themselves, so whoever tunes a ground's profile (its body lift) changes what
    the energy experiment walks with, with no second table to keep in step."""
    from amosctl import paths
    from amosctl.profile import load_profile

    terrain = world_terrain(world)
    for name in paths.list_named("profiles"):
        try:
            if load_profile(name).profile.walk.terrain == terrain:
                return name
        except Exception:  # noqa: BLE001 - a profile being edited elsewhere is not this ground's
            continue
    return "flat"


def world_object_edge(world: str, name: str) -> float | None:
    """The far-side x (m) of a world object's box in the walking direction's start: its near edge for
    a step, its far edge for a platform the robot starts on (chosen by whether the start is inside)."""
    from amosctl.drivers.sim import load_world

    w = load_world(world)
    for o in w.objects:
        if o.name == name:
            lo, hi = o.center[0] - o.size[0] / 2, o.center[0] + o.size[0] / 2
            return float(hi if lo <= w.start.x <= hi else lo)
    return None


def mi_axis(lo: float, hi: float, step: float) -> tuple[float, ...]:
    n = int(round((hi - lo) / step))
    return tuple(round(lo + i * step, 4) for i in range(n + 1))


def _traces(results: Results, **match: Any) -> Mapping[str, Any]:
    for cell, r in results:
        p = cell.param_dict
        if all(p.get(k) == v for k, v in match.items()) and "traces" in r:
            return r["traces"]
    return {}


# --------------------------------------------------------------------------------- Figure 3B: frequency


def _cpg_summary(results: Results) -> dict[str, Any]:
    rows = []
    for (mi,), rs in _groups(results, "mi").items():
        lo, hi = spread([_speed(r) for r in rs])
        rows.append(
            {"mi": mi, "cpg_hz": median([r.get("cpg_hz") for r in rs]),
             "speed_m_s": median([_speed(r) for r in rs]), "speed_min": lo, "speed_max": hi,
             "fell": sum(bool(r.get("fell")) for r in rs), "runs": len(rs)}
        )  # fmt: skip
    return {"rows": rows}


def _cpg_check(n: Mapping[str, Any]) -> Verdict:
    rows = n["rows"]
    freq = [(r["mi"], r["cpg_hz"]) for r in rows if r["cpg_hz"] is not None]
    upto = [(r["mi"], r["speed_m_s"]) for r in rows if r["speed_m_s"] is not None and r["mi"] <= 0.19 + 1e-9]
    rho_f = rank_correlation([a for a, _ in freq], [b for _, b in freq])
    rho_v = rank_correlation([a for a, _ in upto], [b for _, b in upto])
    paper = "CPG frequency rises with MI; walking speed proportional to MI up to 0.19 (rank correlation 1)"
    if rho_f is None or rho_v is None:
        return Verdict(
            "not-reproduced", paper, f"too few measurable MIs ({len(freq)} frequencies, {len(upto)} speeds)"
        )
    best = max(upto, key=lambda p: p[1])
    measured = (
        f"rank correlation with MI: frequency {rho_f:.2f}, speed (MI <= 0.19) {rho_v:.2f}; "
        f"fastest at MI {best[0]:g} ({best[1]:.3f} m/s)"
    )
    ok = rho_f >= 0.9 and rho_v >= 0.8
    return Verdict("pass" if ok else "fail", paper, measured)


def _cpg_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import Curve, CurvePanel, plot_curves

    rows = n["rows"]
    x = [r["mi"] for r in rows]
    return {
        "cpg-frequency": plot_curves(
            [
                CurvePanel("CPG frequency", "MI", "frequency (Hz)",
                           (Curve("CPG output", x, [r["cpg_hz"] for r in rows]),)),
                CurvePanel("walking speed on flat", "MI", "speed (m/s)", (
                    Curve("median (bar: min..max)", x, [r["speed_m_s"] for r in rows],
                          [r["speed_min"] for r in rows], [r["speed_max"] for r in rows]),)),
            ],
            title="CPG frequency and walking speed vs MI (paper Figure 3B)",
        )
    }  # fmt: skip


CPG_FREQUENCY = Experiment(
    name="cpg-frequency",
    figure="Figure 3B",
    title="CPG frequency and walking speed vs MI",
    paper="The CPG's output frequency rises with MI (0-0.20); walking speed on a flat floor is proportional "
    "to MI and drops above 0.19, where the motors cannot follow.",
    grid=Grid(
        {"profile": "flat", "world": "flat", "duration_s": 20.0}, axes=(("mi", mi_axis(0.0, 0.20, 0.01)),)
    ),
    quick=Grid(
        {"profile": "flat", "world": "flat", "duration_s": 8.0}, axes=(("mi", (0.02, 0.08, 0.14, 0.19)),)
    ),
    summarise=_cpg_summary,
    criterion=Criterion(
        "Spearman rank correlation with MI >= 0.9 for the CPG frequency and >= 0.8 for the speed "
        "(MI <= 0.19)",
        _cpg_check,
    ),
    figures=_cpg_figures,
)


# --------------------------------------------------------------------------------- Figures 4, A3: gaits

PAPER_GAIT_FAMILIES: tuple[tuple[float, float, str], ...] = (
    (0.01, 0.04, "wave"),
    (0.05, 0.06, "tetrapod"),
    (0.07, 0.10, "caterpillar"),
    (0.15, 0.19, "tripod"),
)
"""Paper Figure A3's text: wave 0.01-0.04, tetrapod 0.05-0.06, caterpillar 0.07-0.10, tripod 0.15-0.19."""


def paper_gait(mi: float) -> str | None:
    for lo, hi, label in PAPER_GAIT_FAMILIES:
        if lo - 1e-9 <= mi <= hi + 1e-9:
            return label
    return None


def _gait_summary(results: Results) -> dict[str, Any]:
    rows = []
    for (mi,), rs in _groups(results, "mi").items():
        r = rs[0]
        rows.append({"mi": mi, "label": r.get("gait_label"), "nearest": r.get("gait_nearest"),
                     "paper": paper_gait(float(mi)), "stride_s": r.get("stride_s"),
                     "cpg_hz": r.get("cpg_hz")})  # fmt: skip
    strips = {str(cell.param_dict["mi"]): r.get("traces", {}) for cell, r in results if cell.seed == 0}
    return {
        "rows": rows,
        "strips": {k: {kk: v.get(kk) for kk in ("swing", "gait_t0", "step_s")} for k, v in strips.items()},
    }


def _gait_check(n: Mapping[str, Any]) -> Verdict:
    judged = [r for r in n["rows"] if r["paper"] is not None]
    paper = "; ".join(f"MI {lo:g}-{hi:g}: {g}" for lo, hi, g in PAPER_GAIT_FAMILIES)
    if not judged:
        return Verdict("not-reproduced", paper, "no MI of the paper's gait families was walked")
    hits = [r for r in judged if r["label"] == r["paper"]]
    measured = f"{len(hits)}/{len(judged)} MIs labelled as the paper's family: " + ", ".join(
        f"{r['mi']:g} {r['label']}" for r in judged
    )
    return Verdict("pass" if len(hits) >= 0.75 * len(judged) else "fail", paper, measured)


def _gait_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import GaitStrip, plot_gait_grid

    labels = {str(r["mi"]): r for r in n["rows"]}
    strips = []
    for mi, s in n["strips"].items():
        if not s.get("swing"):
            continue
        r = labels.get(mi, {})
        strips.append(GaitStrip(f"MI {float(mi):.2f}: {r.get('label')} (paper: {r.get('paper') or '-'})",
                                [[c == "1" for c in row] for row in s["swing"]],
                                s["gait_t0"], s["step_s"]))  # fmt: skip
    return {
        "gaits": plot_gait_grid(
            strips,
            title="Gait diagrams from simulated foot contacts (paper Figures 4, A3)",
            size_px=(1600, 1400),
        )
    }


GAITS = Experiment(
    name="gaits",
    figure="Figures 4, A3",
    title="Gait diagrams and gait labels per MI",
    paper="20 walking patterns for MI 0.00-0.19: wave gaits (MI 0.01-0.04), tetrapod (0.05-0.06), "
    "caterpillar (0.07-0.10) and tripod gaits (0.15-0.19), intermixed gaits between.",
    grid=Grid(
        {"profile": "flat", "world": "flat", "duration_s": 25.0, "keep": "gait"},
        axes=(("mi", mi_axis(0.0, 0.19, 0.01)),),
    ),
    quick=Grid(
        {"profile": "flat", "world": "flat", "duration_s": 12.0, "keep": "gait"},
        axes=(("mi", (0.04, 0.06, 0.09, 0.19)),),
    ),
    summarise=_gait_summary,
    criterion=Criterion(
        "the measured label (amosctl.analysis.gait, from foot contacts) equals the paper's family for "
        "at least 75 % of the MIs the paper names a family for",
        _gait_check,
    ),
    figures=_gait_figures,
)


# ------------------------------------------------------------------------------ Figure 6: forward model


def _fm_summary(results: Results) -> dict[str, Any]:
    cell, r = results[0]
    stride = r.get("stride_s") or None
    step_s = r.get("traces", {}).get("step_s", 0.0372)
    rows = []
    for leg, v in r.get("legs", {}).items():
        loop = r.get("hysteresis", {}).get(leg, {})
        steps = v.get("steps_to_convergence")
        rows.append({"leg": leg, "converged": v.get("converged"), "steps_to_convergence": steps,
                     "walking_steps": (None if steps is None or not stride
                                       else round(steps * step_s / stride, 1)),
                     "w_rec": v.get("w_rec"), "w_in": v.get("w_in"), "bias": v.get("bias"),
                     "switch_up": loop.get("switch_up"), "switch_down": loop.get("switch_down")})  # fmt: skip
    return {"rows": rows, "mi": cell.param_dict.get("mi"), "stride_s": stride, "traces": r.get("traces", {}),
            "hysteresis": {leg: {k: v[k] for k in ("input", "output")}
                           for leg, v in r.get("hysteresis", {}).items()},
            "stop_criterion": r.get("stop_criterion")}  # fmt: skip


def _fm_check(n: Mapping[str, Any]) -> Verdict:
    rows = n["rows"]
    paper = (
        "every leg converges after about 8-20 walking steps (R1: ~7, 1300 time steps); "
        "a hysteresis loop (R1: up at -0.55, down at -0.715)"
    )
    if not rows:
        return Verdict("not-reproduced", paper, "the calibration walk gave no forward models")
    conv = [r for r in rows if r["converged"]]
    loops = [
        r
        for r in rows
        if r["switch_up"] is not None and r["switch_down"] is not None and r["switch_up"] > r["switch_down"]
    ]
    ws = [r["walking_steps"] for r in conv if r["walking_steps"] is not None]
    measured = (
        f"{len(conv)}/6 converged, walking steps {min(ws):g}-{max(ws):g}; "
        if ws
        else f"{len(conv)}/6 converged; "
    ) + (
        f"{len(loops)}/6 hysteresis loops; R1 up {_fmt(rows[0]['switch_up'])}, "
        f"down {_fmt(rows[0]['switch_down'])}"
    )
    ok = len(conv) == 6 and len(loops) == 6 and bool(ws) and max(ws) <= 40
    return Verdict("pass" if ok else "fail", paper, measured)


def _fm_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import Loop, TracePanel, plot_loops, plot_traces

    tr = n["traces"]
    fm = tr.get("fm", {})
    panels = [TracePanel(f"{name} per leg", name, tr.get("t", []), {leg: v[key] for leg, v in fm.items()})
              for key, name in (("w_rec", "W_R"), ("w_in", "W_I"), ("bias", "B"))]  # fmt: skip
    loops = [Loop(leg, v["input"], v["output"]) for leg, v in n["hysteresis"].items()]
    return {
        "forward-model-weights": plot_traces(
            panels, title=f"Forward-model parameters while learning, MI {n['mi']} (paper Figure 6B)"),
        "forward-model-hysteresis": plot_loops(
            loops, title="Hysteresis of the converged neuron F (paper Figure 6C)",
            xlabel="CTr input I", ylabel="output o_F"),
    }  # fmt: skip


FORWARD_MODEL = Experiment(
    name="forward-model",
    figure="Figure 6",
    title="Forward-model learning: W_R, W_I, B, convergence, hysteresis",
    paper="Learning from W_R = W_I = B = 1 at MI 0.02 on the floor, R1's parameters converged after about "
    "1300 time steps (about seven walking steps), the other legs after eight to twenty; the converged "
    "neuron shows a hysteresis loop (R1: output rises above input -0.55, falls below -0.715).",
    grid=Grid({"profile": "flat", "learn": True, "mi": 0.02, "trace_from_s": 0.0, "trace_s": 10000.0}),
    quick=Grid(
        {
            "profile": "flat",
            "learn": True,
            "mi": 0.02,
            "max_steps": 1500,
            "trace_from_s": 0.0,
            "trace_s": 10000.0,
        }
    ),
    summarise=_fm_summary,
    criterion=Criterion(
        "all six legs converge within 40 walking steps and each converged neuron is a hysteresis "
        "(switches up at a higher input than down)",
        _fm_check,
    ),
    figures=_fm_figures,
)


# ----------------------------------------------------------------------- Figure 7: searching, elevation


def _reflex_summary(results: Results) -> dict[str, Any]:
    rows = []
    traces = {}
    for cell, r in results:
        w = cell.param_dict["world"]
        rows.append({"world": w, "searching_onsets": sum(r.get("searching_events", {}).values()),
                     "elevation_onsets": sum(r.get("elevation_events", {}).values()),
                     "S_max": max((v for v in r.get("S_max", {}).values() if v is not None), default=None),
                     "E_max": max((v for v in r.get("E_max", {}).values() if v is not None), default=None),
                     "forward_m": r.get("forward_m"), "fell": r.get("fell")})  # fmt: skip
        traces[w] = {"trace": r.get("traces", {}),
                     "events": [e for e in r.get("events", []) if e["kind"].endswith("_onset")],
                     "thresholds": r.get("thresholds", {})}  # fmt: skip
    return {"rows": rows, "traces": traces}


def _searching_check(n: Mapping[str, Any]) -> Verdict:
    by = {r["world"]: r for r in n["rows"]}
    paper = (
        "S rises above its threshold where the ground drops (1.5, 2.5, 3.5 cm) and more for a deeper drop; "
        "the leg then depresses (CTr) and extends (FTi)"
    )
    drops = [w for w in ("drop-1.5cm", "drop-2.5cm", "drop-3.5cm") if w in by]
    flat = by.get("flat")
    if not drops or flat is None:
        return Verdict("not-reproduced", paper, "the drop worlds or the flat reference were not walked")
    s = [by[w]["S_max"] or 0.0 for w in drops]
    searched = all(by[w]["searching_onsets"] > 0 for w in drops)
    rising = all(b > a for a, b in zip(s, s[1:], strict=False))
    measured = f"onsets on flat {flat['searching_onsets']}, on " + ", ".join(
        f"{w}: {by[w]['searching_onsets']} (S max {_fmt(by[w]['S_max'])})" for w in drops)  # fmt: skip
    ok = flat["searching_onsets"] == 0 and searched and rising
    return Verdict("pass" if ok else "fail", paper, measured)


def _elevation_check(n: Mapping[str, Any]) -> Verdict:
    by = {r["world"]: r for r in n["rows"]}
    paper = (
        "E falls below its threshold when a foot hits an obstacle (~2.5 cm) in swing; the leg elevates. "
        "No elevation on the floor"
    )
    flat, obst = by.get("flat"), by.get("obstacles-2.5cm")
    if flat is None or obst is None:
        return Verdict("not-reproduced", paper, "the obstacle world or the flat reference was not walked")
    measured = (
        f"elevation onsets: flat {flat['elevation_onsets']}, obstacles {obst['elevation_onsets']} "
        f"(E max {_fmt(obst['E_max'])})"
    )
    ok = flat["elevation_onsets"] == 0 and obst["elevation_onsets"] > 0
    return Verdict("pass" if ok else "fail", paper, measured)


def _reflex_panels(n: Mapping[str, Any], world: str, leg: str) -> list[Any]:
    from amosctl.experiments.figures import TracePanel

    d = n["traces"].get(world, {})
    tr, th = d.get("trace", {}), d.get("thresholds", {})
    t = tr.get("t", [])
    marks = [(e["t"], e["kind"].replace("_onset", "")) for e in d.get("events", []) if e.get("leg") == leg]
    panels = [
        TracePanel(f"{world}: S per leg", "S", t, tr.get("S", {}), {"threshold": th.get("searching", 0.0)}),
        TracePanel(f"{world}: E per leg", "E", t, tr.get("E", {}), {"threshold": th.get("elevation", 0.0)}),
    ]
    joints = tr.get(f"joints.{leg}")
    if joints:
        panels.append(
            TracePanel(
                f"{world}: {leg} joint commands (onsets of {leg} marked)", "deg", t, joints, marks=marks
            )
        )
    return panels


def _searching_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import Bars, plot_conditions, plot_traces

    rows = n["rows"]
    return {
        "searching": plot_traces(_reflex_panels(n, "drop-2.5cm", "R1"),
                                 title="Foothold searching on a 2.5 cm drop (paper Figure 7C-F)"),
        "searching-depth": plot_conditions(
            [Bars("largest S", "S", [r["world"] for r in rows], [r["S_max"] for r in rows]),
             Bars("searching onsets", "onsets", [r["world"] for r in rows],
                  [r["searching_onsets"] for r in rows])],
            title="Searching vs drop depth"),
    }  # fmt: skip


def _elevation_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import plot_traces

    return {
        "elevation": plot_traces(
            _reflex_panels(n, "obstacles-2.5cm", "R1"),
            title="Leg elevation at 2.5 cm obstacles (paper Figure 7G-J)",
        )
    }


_REFLEX = {"profile": "flat", "mi": 0.06, "duration_s": 15.0, "keep": "reflex,joints:R1", "trace_from_s": 0.0}
SEARCHING = Experiment(
    name="searching",
    figure="Figure 7A-F",
    title="Foothold searching: S, onsets and joint angles on drops",
    paper="Lowering the ground 1.5, 2.5 or 3.5 cm in stance gives growing S; above the threshold the CTr "
    "joint depresses the leg and the FTi joint extends the tibia to search for a foothold.",
    grid=Grid(_REFLEX, axes=(("world", ("flat", "drop-1.5cm", "drop-2.5cm", "drop-3.5cm")),)),
    quick=Grid(
        {**_REFLEX, "duration_s": 10.0}, axes=(("world", ("flat", "drop-1.5cm", "drop-2.5cm", "drop-3.5cm")),)
    ),
    summarise=_reflex_summary,
    criterion=Criterion(
        "no searching on flat; searching onsets on every drop; the largest S grows with the drop depth",
        _searching_check,
    ),
    figures=_searching_figures,
    notes="The paper moved one leg with the others fixed; here the whole robot walks "
    "(MI 0.06) onto the drop.",
)
ELEVATION = Experiment(
    name="elevation",
    figure="Figure 7G-J",
    title="Leg elevation: E, onsets and joint angles at obstacles",
    paper="A foot hitting an obstacle in swing gives a negative accumulated error E; beyond the threshold "
    "the TC joint is inhibited and CTr/FTi lift the leg over it.",
    grid=Grid(_REFLEX, axes=(("world", ("flat", "obstacles-2.5cm")),)),
    quick=Grid({**_REFLEX, "duration_s": 10.0}, axes=(("world", ("flat", "obstacles-2.5cm")),)),
    summarise=_reflex_summary,
    criterion=Criterion(
        "no elevation on flat; at least one elevation onset on the obstacle world", _elevation_check
    ),
    figures=_elevation_figures,
    notes="The paper moved one leg with searching inhibited; here the whole robot walks "
    "(MI 0.06) into 2.5 cm blocks.",
)


# ------------------------------------------------------------------------------------- Figure 8: energy

ENERGY_GROUNDS: tuple[tuple[str, str], ...] = (
    ("hard", "flat"),
    ("loose", "loose"),
    ("rough", "rough"),
    ("vegetated", "vegetated"),
)
"""Terrain group -> the simulator world of that ground (the profile comes from :func:`profile_for_ground`)."""
PAPER_CHEAPEST: dict[str, float] = {"hard": 0.19, "loose": 0.04, "rough": 0.06, "vegetated": 0.19}
"""The paper's Figure 8: the MI with the lowest energy per metre per terrain group."""
STUCK_FRACTION = 0.2
"""A cell is stuck when its median forward distance is below this share of the hard ground's at that MI
(or every seed fell): the measure of ``benchmarks/ground_energy.py``."""
MI_TOLERANCE = 0.02
"""The cheapest MI agrees with the paper's when within this (one step of the paper's gait list)."""


def energy_rows(results: Results) -> list[dict[str, Any]]:
    """One row per (ground, MI): median and spread of J/m and forward distance, stuck or not."""
    groups = _groups(results, "condition", "mi")
    hard = {mi: median([r.get("forward_m") for r in rs]) for (g, mi), rs in groups.items() if g == "hard"}
    rows = []
    for (ground, mi), rs in groups.items():
        jm = [r.get("energy_per_m_j") if (r.get("forward_m") or 0.0) > 0.01 else None for r in rs]
        fwd = [r.get("forward_m") for r in rs]
        lo, hi = spread(jm)
        flo, fhi = spread(fwd)
        med_fwd = median(fwd)
        ref = hard.get(mi)
        fell = sum(bool(r.get("fell")) for r in rs)
        stuck = (
            fell == len(rs)
            or med_fwd is None
            or (ref is not None and ref > 0 and med_fwd < STUCK_FRACTION * ref)
        )
        rows.append({"ground": ground, "world": dict(ENERGY_GROUNDS).get(ground, ""), "mi": mi,
                     "runs": len(rs), "j_per_m_median": median(jm), "j_per_m_min": lo, "j_per_m_max": hi,
                     "forward_m_median": med_fwd, "forward_m_min": flo, "forward_m_max": fhi,
                     "fell": fell, "stuck": bool(stuck)})  # fmt: skip
    return rows


def cheapest(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any] | None]:
    """Per ground, the row of the lowest median J/m among the cells that are not stuck."""
    out: dict[str, dict[str, Any] | None] = {}
    for row in rows:
        g = row["ground"]
        out.setdefault(g, None)
        if row["stuck"] or row["j_per_m_median"] is None:
            continue
        best = out[g]
        if best is None or row["j_per_m_median"] < best["j_per_m_median"]:
            out[g] = dict(row)
    return out


def _energy_summary(results: Results) -> dict[str, Any]:
    rows = energy_rows(results)
    best = cheapest(rows)
    profiles = {cell.param_dict["condition"]: cell.param_dict["profile"] for cell, _ in results}
    return {"rows": rows, "cheapest_mi": {g: (None if b is None else b["mi"]) for g, b in best.items()},
            "paper_cheapest_mi": PAPER_CHEAPEST, "profiles": profiles}  # fmt: skip


def _energy_check(n: Mapping[str, Any]) -> Verdict:
    best = n["cheapest_mi"]
    paper = ", ".join(f"{g} {mi:g}" for g, mi in PAPER_CHEAPEST.items())
    if all(v is None for v in best.values()):
        return Verdict("not-reproduced", f"cheapest MI: {paper}", "every cell was stuck or fell")
    parts, ok = [], True
    for g, mi in PAPER_CHEAPEST.items():
        got = best.get(g)
        agree = got is not None and abs(got - mi) <= MI_TOLERANCE + 1e-9
        ok = ok and agree
        parts.append(
            f"{g} {'stuck everywhere' if got is None else f'{got:g}'}{'' if agree else ' (differs)'}"
        )
    return Verdict("pass" if ok else "fail", f"cheapest MI: {paper}", "cheapest MI: " + ", ".join(parts))


def _energy_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import Curve, CurvePanel, plot_curves

    panels = []
    for ground, _ in ENERGY_GROUNDS:
        rows = [r for r in n["rows"] if r["ground"] == ground]
        if not rows:
            continue
        x = [r["mi"] for r in rows]
        curve = Curve("median J/m (bar: min..max)", x, [r["j_per_m_median"] for r in rows],
                      [r["j_per_m_min"] for r in rows], [r["j_per_m_max"] for r in rows],
                      hollow=[r["stuck"] for r in rows], marked=n["cheapest_mi"].get(ground))  # fmt: skip
        paper = PAPER_CHEAPEST.get(ground)
        panels.append(
            CurvePanel(
                f"{ground} ({n['profiles'].get(ground)} profile); paper's cheapest MI {paper:g}",
                "MI",
                "energy per metre (J/m)",
                (curve,),
            )
        )
    return {
        "energy": plot_curves(
            panels, title="Energy per metre vs MI per ground (paper Figure 8)", size_px=(1600, 1200)
        )
    }


ENERGY_MIS = (0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.19)
ENERGY = Experiment(
    name="energy",
    figure="Figure 8",
    title="Energy per metre vs MI on hard, loose, rough and vegetated ground",
    paper="Five runs per cell: the cheapest gait is fast wave (MI 0.04) on loose, tetrapod (0.06) on rough "
    "and fast tripod (0.19) on hard and vegetated ground; the robot got stuck above MI 0.10 on loose and "
    "0.16 on rough.",
    grid=Grid({"duration_s": 30.0}, axes=(("mi", ENERGY_MIS),), seeds=5),
    quick=Grid({"duration_s": 8.0}, axes=(("mi", (0.04, 0.06, 0.19)),), seeds=1),
    summarise=_energy_summary,
    criterion=Criterion(
        f"per ground, the non-stuck MI with the lowest median J/m is within {MI_TOLERANCE:g} of the paper's "
        f"(stuck: median forward distance < {STUCK_FRACTION:.0%} of hard ground's at that MI, "
        "or all seeds fell)",
        _energy_check,
    ),
    figures=_energy_figures,
)


def energy_grid(grid: Grid) -> Grid:
    """``grid`` with one condition per ground: its world and the profile made for it, read now."""
    return replace(
        grid, conditions=tuple((g, {"world": w, "profile": profile_for_ground(w)}) for g, w in ENERGY_GROUNDS)
    )


# ------------------------------------------------------------------------------ Figure 9: terrain switch


def _switch_summary(results: Results) -> dict[str, Any]:
    _, r = results[0]
    tr = r.get("traces", {})
    events = r.get("events", [])
    mis = [m for m in tr.get("mi", []) if m is not None]
    sequence: list[float] = []
    for m in mis:
        if not sequence or abs(sequence[-1] - m) > 1e-9:
            sequence.append(round(m, 4))
    terrains = [e.get("to") for e in events if e["kind"] == "terrain"]
    return {"rows": [{"mi_sequence": " -> ".join(f"{m:g}" for m in sequence),
                      "terrain_sequence": " -> ".join(str(t) for t in terrains),
                      "forward_m": r.get("forward_m"),
                      "searching_onsets": sum(r.get("searching_events", {}).values()),
                      "elevation_onsets": sum(r.get("elevation_events", {}).values()),
                      "fell": r.get("fell")}],
            "mi_sequence": sequence, "terrains": terrains, "traces": tr, "events": events,
            "thresholds": r.get("thresholds", {})}  # fmt: skip


def _switch_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "MI 0.04 (fast wave, loose) -> 0.06 (tetrapod, rough) -> 0.19 (fast tripod, hard); "
        "searching, no elevation"
    )
    seq = n["mi_sequence"]
    want = [0.04, 0.06, 0.19]
    it = iter(seq)
    in_order = all(any(abs(m - w) < 1e-6 for m in it) for w in want)
    row = n["rows"][0]
    measured = (
        f"MI {row['mi_sequence'] or 'none'}; terrain {row['terrain_sequence'] or 'none'}; "
        f"elevation onsets {row['elevation_onsets']}"
    )
    return Verdict("pass" if in_order else "fail", paper, measured)


def _switch_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import GaitStrip, TracePanel, plot_gait_grid, plot_traces

    tr = n["traces"]
    t = tr.get("t", [])
    marks = [(e["t"], f"terrain: {e.get('to')}") for e in n["events"] if e["kind"] == "terrain"]
    th = n["thresholds"]
    panels = [
        TracePanel("MI (terrain changes marked)", "MI", t, {"MI": tr.get("mi", [])}, marks=marks, step=True),
        TracePanel("S per leg", "S", t, tr.get("S", {}), {"threshold": th.get("searching", 0.0)}),
        TracePanel("E per leg", "E", t, tr.get("E", {}), {"threshold": th.get("elevation", 0.0)}),
    ]
    if tr.get("joints.R2"):
        panels.append(TracePanel("R2 joint commands", "deg", t, tr["joints.R2"]))
    figs = {
        "terrain-switch": plot_traces(
            panels, title="Terrain course with --gait auto (paper Figure 9A-F)", size_px=(1600, 1200)
        )
    }
    if tr.get("swing"):
        figs["terrain-switch-gait"] = plot_gait_grid(
            [GaitStrip("gait diagram", [[c == "1" for c in row] for row in tr["swing"]],
                       tr["gait_t0"], tr["step_s"])],
            title="Gait diagram over the course (paper Figure 9G)")  # fmt: skip
    return figs


TERRAIN_SWITCH = Experiment(
    name="terrain-switch",
    figure="Figure 9",
    title="Terrain course with --gait auto: terrain class, MI, S/E and the gait",
    paper="From the camera's terrain class the robot walked fine gravel with MI 0.04 (fast wave), gravel "
    "with 0.06 (tetrapod) and the floor with 0.19 (fast tripod), searching on the way, no elevation.",
    grid=Grid(
        {
            "profile": "flat",
            "world": "terrain-course",
            "gait": "auto",
            "duration_s": 300.0,
            "keep": "gait,reflex,mi,joints:R2",
            "trace_from_s": 0.0,
            "trace_s": 10000.0,
        }
    ),  # fmt: skip
    quick=Grid(
        {
            "profile": "flat",
            "world": "terrain-course",
            "gait": "auto",
            "duration_s": 30.0,
            "keep": "gait,reflex,mi,joints:R2",
            "trace_from_s": 0.0,
            "trace_s": 10000.0,
        }
    ),  # fmt: skip
    summarise=_switch_summary,
    criterion=Criterion(
        "the MI the camera's terrain class chose passes 0.04, 0.06 and 0.19 in that order", _switch_check
    ),
    figures=_switch_figures,
    needs=("gl",),
    notes="Gait choice reads the profile's [terrain_gaits] table live; the camera needs "
    "an offscreen GL library.",
)


# -------------------------------------------------------------- Figures 10-12, A5: conditions compared


def _conditions_summary(results: Results) -> dict[str, Any]:
    rows, traces = [], {}
    for (cond, world), rs in _groups(results, "condition", "world").items():
        r = rs[0]
        rows.append({"condition": cond, "world": world, "forward_m": median([x.get("forward_m") for x in rs]),
                     "path_m": median([x.get("path_m") for x in rs]),
                     "distance_m": median([x.get("distance_m") for x in rs]),
                     "mean_power_w": median([x.get("mean_power_w") for x in rs]),
                     "bj_max_deg": median([x.get("bj_max_deg") for x in rs]),
                     "searching_onsets": sum(r.get("searching_events", {}).values()),
                     "elevation_onsets": sum(r.get("elevation_events", {}).values()),
                     "searching_by_leg": r.get("searching_events", {}),
                     "elevation_by_leg": r.get("elevation_events", {}),
                     "fell": sum(bool(x.get("fell")) for x in rs)})  # fmt: skip
        traces[f"{cond}|{world}"] = {
            "trace": r.get("traces", {}), "thresholds": r.get("thresholds", {}),
            "events": [e for e in r.get("events", []) if e["kind"].endswith("_onset")]}  # fmt: skip
    edges = {
        w: world_object_edge(w, name)
        for w, name in (("step-11cm", "step"), ("platform-3.5cm", "platform"), ("platform-7cm", "platform"))
    }
    return {"rows": rows, "traces": traces, "edges": {k: v for k, v in edges.items() if v is not None}}


def _row(n: Mapping[str, Any], cond: str, world: str | None = None) -> Mapping[str, Any] | None:
    for r in n["rows"]:
        if r["condition"] == cond and (world is None or r["world"] == world):
            return r
    return None


def _obstacles_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "R1 hits an obstacle in swing, E drops, the leg elevates, steps on it, searches after it, "
        "and the robot walks away from the obstacles"
    )
    course, flat = _row(n, "obstacles"), _row(n, "flat")
    if course is None or flat is None:
        return Verdict("not-reproduced", paper, "the obstacle course or the flat reference was not walked")
    front = sum(course["elevation_by_leg"].get(leg, 0) for leg in ("R1", "L1"))
    ratio = (course["forward_m"] or 0.0) / flat["forward_m"] if flat["forward_m"] else 0.0
    measured = (f"front-leg elevations {front}, searching onsets {course['searching_onsets']}; "
                f"forward {_fmt(course['forward_m'])} m = {ratio:.0%} of flat's "
                f"{_fmt(flat['forward_m'])} m")  # fmt: skip
    ok = front > 0 and course["searching_onsets"] > 0 and ratio >= 0.5
    return Verdict("pass" if ok else "fail", paper, measured)


def _condition_figures(
    title: str, world_leg: tuple[str, str], value: str = "forward_m", label: str = "forward (m)"
) -> Callable[[Mapping[str, Any]], dict[str, Figure]]:
    def build(n: Mapping[str, Any]) -> dict[str, Figure]:
        from amosctl.experiments.figures import Bars, TracePanel, plot_conditions, plot_traces

        rows = n["rows"]
        names = [f"{r['condition']} ({r['world']})" for r in rows]
        panels = [Bars(label, label, names, [r[value] for r in rows]),
                  Bars("searching / elevation onsets", "onsets",
                       [*(f"S: {x}" for x in names), *(f"E: {x}" for x in names)],
                       [*(r["searching_onsets"] for r in rows),
                        *(r["elevation_onsets"] for r in rows)])]  # fmt: skip
        figs = {"conditions": plot_conditions(panels, title=title)}
        key = next((k for k in n["traces"] if k.endswith(f"|{world_leg[0]}")), None)
        if key is not None:
            d = n["traces"][key]
            tr, th, leg = d["trace"], d["thresholds"], world_leg[1]
            t = tr.get("t", [])
            marks = [(e["t"], e["kind"].replace("_onset", "")) for e in d["events"] if e.get("leg") == leg]
            tp = [TracePanel(f"{key}: S", "S", t, tr.get("S", {}), {"threshold": th.get("searching", 0.0)}),
                  TracePanel(f"{key}: E", "E", t, tr.get("E", {}),
                             {"threshold": th.get("elevation", 0.0)})]  # fmt: skip
            if tr.get(f"joints.{leg}"):
                tp.append(TracePanel(f"{leg} joint commands", "deg", t, tr[f"joints.{leg}"], marks=marks))
            if tr.get("bj_deg"):
                tp.append(TracePanel("backbone joint", "deg", t, {"BJ": tr["bj_deg"]}))
            figs["traces"] = plot_traces(tp, title=title)
        return figs

    return build


_TRACE = {"keep": "reflex,joints:R1,bj", "trace_from_s": 0.0, "trace_s": 10000.0}
OBSTACLES = Experiment(
    name="obstacles",
    figure="Figure 10",
    title="Small obstacles at the slow wave gait",
    paper="Walking at MI 0.02 into ~2.5 cm obstacles, R1 hit one in swing (E), elevated, stepped on it (S), "
    "searched after it and the robot walked away from the obstacles without getting stuck.",
    grid=Grid(
        {"profile": "flat", "mi": 0.02, "duration_s": 40.0, **_TRACE},
        conditions=(("flat", {"world": "flat"}), ("obstacles", {"world": "obstacles-2.5cm"})),
    ),  # fmt: skip
    quick=Grid(
        {"profile": "flat", "mi": 0.02, "duration_s": 20.0, **_TRACE},
        conditions=(("flat", {"world": "flat"}), ("obstacles", {"world": "obstacles-2.5cm"})),
    ),  # fmt: skip
    summarise=_conditions_summary,
    criterion=Criterion(
        "a front leg elevates, some leg searches, and the robot covers >= 50 % of the flat walk's distance",
        _obstacles_check,
    ),
    figures=_condition_figures("Obstacles at MI 0.02 (paper Figure 10)", ("obstacles-2.5cm", "R1")),
)

NO_LOCAL = "controller.local_leg.searching=false;controller.local_leg.elevation=false"


def _climb_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "with local leg control and the backbone the robot climbs the 11 cm obstacle; "
        "without local leg control it does not move forward on rough ground"
    )
    edge = n["edges"].get("step-11cm")
    full, no_bj, no_local = _row(n, "full"), _row(n, "no backbone"), _row(n, "no local leg control")
    if edge is None or full is None:
        return Verdict("not-reproduced", paper, "the step world or the full condition was not walked")

    def climbed(r: Mapping[str, Any] | None) -> bool:
        return r is not None and (r["forward_m"] or 0.0) > edge + 0.1

    measured = "; ".join(f"{c}: forward {_fmt(r['forward_m'])} m ({'on top' if climbed(r) else 'not on top'})"
                         for c, r in (("full", full), ("no backbone", no_bj),
                                      ("no local leg control", no_local))
                         if r is not None)  # fmt: skip
    ok = climbed(full) and not climbed(no_bj)
    return Verdict("pass" if ok else "fail", paper, f"step edge at {edge:g} m; {measured}")


CLIMB = Experiment(
    name="climb",
    figure="Figure 11",
    title="Climbing an 11 cm obstacle with and without local leg control and backbone",
    paper="At MI 0.02 with local leg control and the reactive backbone joint, AMOS II climbed an 11 cm "
    "obstacle (13 cm at most); without local leg control it could not move forward on rough ground.",
    grid=Grid(
        {"profile": "climb", "world": "step-11cm", "mi": 0.02, "duration_s": 60.0, **_TRACE},
        conditions=(
            ("full", {}),
            ("no local leg control", {"overrides": NO_LOCAL}),
            ("no backbone", {"overrides": "controller.backbone.enabled=false"}),
        ),
    ),  # fmt: skip
    quick=Grid(
        {"profile": "climb", "world": "step-11cm", "mi": 0.02, "duration_s": 30.0, **_TRACE},
        conditions=(
            ("full", {}),
            ("no local leg control", {"overrides": NO_LOCAL}),
            ("no backbone", {"overrides": "controller.backbone.enabled=false"}),
        ),
    ),  # fmt: skip
    summarise=_conditions_summary,
    criterion=Criterion(
        "the trunk ends > 0.1 m past the step edge with everything on and does not without the backbone",
        _climb_check,
    ),
    figures=_condition_figures("Climbing an 11 cm step at MI 0.02 (paper Figure 11)", ("step-11cm", "L3")),
    notes="The paper's robot climbed on soil with stones; the shipped step world is a hard floor.",
)


def _damage_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "with L2's FTi limp, L2 searches; with local leg control the robot climbs down from a 3.5 cm "
        "(and 7 cm) object; without it, stuck on the object"
    )
    parts, ok = [], True
    for world in ("platform-3.5cm", "platform-7cm"):
        edge = n["edges"].get(world)
        on, off = _row(n, "local leg control", world), _row(n, "no local leg control", world)
        if edge is None or on is None:
            return Verdict("not-reproduced", paper, f"{world} was not walked")
        down = (on["forward_m"] or 0.0) > edge + 0.2
        ok = ok and down
        parts.append(f"{world}: with {_fmt(on['forward_m'])} m ({'off' if down else 'still on'}), "
                     f"L2 searched {on['searching_by_leg'].get('L2', 0)}x"
                     + ("" if off is None else f"; without {_fmt(off['forward_m'])} m"))  # fmt: skip
    searched = all(
        (_row(n, "local leg control", w) or {}).get("searching_by_leg", {}).get("L2", 0) > 0
        for w in ("platform-3.5cm", "platform-7cm")
    )
    return Verdict("pass" if ok and searched else "fail", paper, "; ".join(parts))


_DAMAGE = {"profile": "flat", "mi": 0.02, "duration_s": 45.0, "damage": "L2.FTi=limp@3", **_TRACE}
DAMAGE = Experiment(
    name="damage",
    figure="Figure 12",
    title="Walking on with a limp L2 FTi joint, down from 3.5 and 7 cm platforms",
    paper="After the FTi joint of L2 was disconnected, L2 searched for a foothold; on a 3.5 cm (up to 7 cm) "
    "high object the legs searched and the robot climbed down and walked on; without local leg control it "
    "got stuck.",
    grid=Grid(
        _DAMAGE,
        axes=(("world", ("platform-3.5cm", "platform-7cm")),),
        conditions=(("local leg control", {}), ("no local leg control", {"overrides": NO_LOCAL})),
    ),  # fmt: skip
    quick=Grid(
        {**_DAMAGE, "duration_s": 25.0},
        axes=(("world", ("platform-3.5cm", "platform-7cm")),),
        conditions=(("local leg control", {}), ("no local leg control", {"overrides": NO_LOCAL})),
    ),  # fmt: skip
    summarise=_conditions_summary,
    criterion=Criterion(
        "with local leg control the trunk ends > 0.2 m past each platform's edge and L2 searches",
        _damage_check,
    ),
    figures=_condition_figures(
        "Leg damage (L2 FTi limp at 3 s) on platforms (paper Figure 12)", ("platform-3.5cm", "L2")
    ),
)


def _clearance_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "with three legs' CTr/FTi limp, high ground clearance draws more power and turns (L2 stays down); "
        "low clearance draws less and walks straighter"
    )
    hi, lo = _row(n, "high clearance"), _row(n, "low clearance")
    if hi is None or lo is None or hi["mean_power_w"] is None or lo["mean_power_w"] is None:
        return Verdict("not-reproduced", paper, "a clearance condition was not walked")

    def straight(r: Mapping[str, Any]) -> float:
        return (r["distance_m"] or 0.0) / r["path_m"] if r["path_m"] else 0.0

    measured = (f"mean power high {hi['mean_power_w']:.2f} W vs low {lo['mean_power_w']:.2f} W; "
                "straightness (displacement/path) "
                f"high {straight(hi):.2f} vs low {straight(lo):.2f}")  # fmt: skip
    ok = hi["mean_power_w"] > lo["mean_power_w"] and straight(lo) >= straight(hi)
    return Verdict("pass" if ok else "fail", paper, measured)


_CLEAR = {"profile": "flat", "world": "flat", "mi": 0.02, "duration_s": 40.0, "keep": "reflex,joints:L2",
          "trace_from_s": 0.0, "trace_s": 10000.0,
          "damage": ("R3.CTr=limp@3,R3.FTi=limp@3,L3.CTr=limp@3,L3.FTi=limp@3,"
                     "L1.CTr=limp@3,L1.FTi=limp@3")}  # fmt: skip
_CPG_ONLY = NO_LOCAL
CLEARANCE = Experiment(
    name="clearance",
    figure="Figure A5",
    title="High vs low ground clearance with three damaged legs (CPG only)",
    paper="With the CTr and FTi joints of R3, L3 and L1 inactive and only CPG control, high ground clearance "
    "inclined the body (about -18 deg), drew more power and turned left; low clearance drew less power and "
    "walked straighter.",
    grid=Grid(
        _CLEAR,
        conditions=(
            ("high clearance", {"overrides": f"{_CPG_ONLY};controller.mapping.body_lift_deg=40.0"}),
            ("low clearance", {"overrides": f"{_CPG_ONLY};controller.mapping.body_lift_deg=0.0"}),
        ),
    ),  # fmt: skip
    quick=Grid(
        {**_CLEAR, "duration_s": 20.0},
        conditions=(
            ("high clearance", {"overrides": f"{_CPG_ONLY};controller.mapping.body_lift_deg=40.0"}),
            ("low clearance", {"overrides": f"{_CPG_ONLY};controller.mapping.body_lift_deg=0.0"}),
        ),
    ),  # fmt: skip
    summarise=_conditions_summary,
    criterion=Criterion(
        "high clearance draws more mean power than low, and low walks at least as straight "
        "(displacement / path)",
        _clearance_check,
    ),
    figures=_condition_figures(
        "Ground clearance with damaged legs (paper Figure A5)",
        ("flat", "L2"),
        "mean_power_w",
        "mean power (W)",
    ),
    notes="High clearance: body lift 40 deg; low: 0 deg (controller.mapping.body_lift_deg). "
    "The body's inclination is not in a run's log, so it is not measured.",
)


# --------------------------------------------------------------- Discussion, Video S13: another hexapod

TRANSFER_BODIES = (("amos2", "flat", 0.06), ("phantomx", "phantomx", 0.15))
"""(body, its profile, the MI its shipped forward models were learned at): AMOS II's searching experiment
walks at 0.06 with calibrations/amos2-sim.toml; the PhantomX's are learned at its tripod, 0.15."""
TRANSFER_MI = 0.15
"""The paper's MI for the other machine's tripod."""
TRANSFER_HZ = (0.65, 0.95)
"""'about 0.8 Hz' as a band for the stepping frequency (1 / stride period from the contacts)."""


def _transfer_conditions(walk_s: float, reflex_s: float, max_steps: int) -> tuple[tuple[str, Any], ...]:
    out: list[tuple[str, Any]] = []
    for body, profile, mi in TRANSFER_BODIES:
        out += [
            (f"{body} walk", {"profile": profile, "world": "flat", "mi": TRANSFER_MI, "duration_s": walk_s,
                              "keep": "gait"}),
            (f"{body} learn", {"profile": profile, "learn": True, "mi": TRANSFER_MI, "max_steps": max_steps}),
            (f"{body} flat", {"profile": profile, "world": "flat", "mi": mi, "duration_s": reflex_s}),
            (f"{body} drop", {"profile": profile, "world": "drop-2.5cm", "mi": mi, "duration_s": reflex_s}),
        ]  # fmt: skip
    return tuple(out)


def _transfer_summary(results: Results) -> dict[str, Any]:
    by = {cell.param_dict.get("condition"): r for cell, r in results}
    rows = []
    for body, _, mi in TRANSFER_BODIES:
        walk, learn = by.get(f"{body} walk", {}), by.get(f"{body} learn", {})
        stride = walk.get("stride_s")
        legs = learn.get("legs", {})
        rows.append(
            {
                "body": body,
                "speed_m_s": _speed(walk),
                "cpg_hz": walk.get("cpg_hz"),
                "stepping_hz": None if not stride else round(1.0 / stride, 4),
                "gait_label": walk.get("gait_label"),
                "gait_nearest": walk.get("gait_nearest"),
                "fell": walk.get("fell"),
                "converged": sum(bool(v.get("converged")) for v in legs.values()),
                "convergence_steps": {leg: v.get("steps_to_convergence") for leg, v in legs.items()},
                "searching_mi": mi,
                "searching_flat": sum(by.get(f"{body} flat", {}).get("searching_events", {}).values()),
                "searching_drop": sum(by.get(f"{body} drop", {}).get("searching_events", {}).values()),
            }
        )
    strip_keys = ("swing", "gait_t0", "step_s")
    strips = {body: {k: by.get(f"{body} walk", {}).get("traces", {}).get(k) for k in strip_keys}
              for body, _, _ in TRANSFER_BODIES}  # fmt: skip
    return {"rows": rows, "strips": strips}


def _transfer_check(n: Mapping[str, Any]) -> Verdict:
    paper = (
        "with the same network and only joint ranges and forward models changed, another hexapod walks a "
        "tripod at MI 0.15 at about 0.8 Hz; its forward models learn online; foothold searching works"
    )
    r = next((x for x in n["rows"] if x["body"] == "phantomx"), None)
    if r is None or r["speed_m_s"] is None:
        return Verdict("not-reproduced", paper, "the second body's walk gave no numbers")
    hz = r["stepping_hz"]
    tripod = r["gait_label"] == "tripod"  # the paper: "walks a tripod", the label from its contacts
    in_band = hz is not None and TRANSFER_HZ[0] <= hz <= TRANSFER_HZ[1]
    steps = ", ".join(f"{leg} {v if v is not None else '-'}" for leg, v in r["convergence_steps"].items())
    measured = (
        f"phantomx: {_fmt(r['speed_m_s'])} m/s forward, gait {r['gait_label']} "
        f"(nearest {r['gait_nearest']}), "
        f"stepping {_fmt(hz)} Hz; {r['converged']}/6 forward models converged ({steps}); searching onsets "
        f"flat {r['searching_flat']}, drop-2.5cm {r['searching_drop']}"
    )
    ok = (r["speed_m_s"] > 0 and tripod and in_band and r["converged"] == 6
          and r["searching_flat"] == 0 and r["searching_drop"] > 0)  # fmt: skip
    return Verdict("pass" if ok else "fail", paper, measured)


def _transfer_figures(n: Mapping[str, Any]) -> dict[str, Figure]:
    from amosctl.experiments.figures import Bars, GaitStrip, plot_conditions, plot_gait_grid

    rows = n["rows"]
    names = [r["body"] for r in rows]
    legs = ("R1", "R2", "R3", "L1", "L2", "L3")
    conv = [f"{r['body']} {leg}" for r in rows for leg in legs]
    figs = {
        "transfer": plot_conditions(
            [Bars("forward speed, MI 0.15", "m/s", names, [r["speed_m_s"] for r in rows]),
             Bars("stepping frequency, MI 0.15", "Hz", names, [r["stepping_hz"] for r in rows], 0.8, "paper"),
             Bars("steps to convergence", "steps", conv,
                  [r["convergence_steps"].get(leg) for r in rows for leg in legs]),
             Bars("searching onsets (flat | drop-2.5cm)", "onsets",
                  [f"{r['body']} {w}" for r in rows for w in ("flat", "drop")],
                  [r[f"searching_{w}"] for r in rows for w in ("flat", "drop")])],
            title="The unchanged network on a second body (paper discussion, Video S13)",
            size_px=(1600, 900)),
    }  # fmt: skip
    strips = [GaitStrip(f"{body}: MI 0.15", [[c == "1" for c in row] for row in s["swing"]],
                        s["gait_t0"], s["step_s"])
              for body, s in n["strips"].items() if s.get("swing")]  # fmt: skip
    if strips:
        figs["transfer-gaits"] = plot_gait_grid(
            strips, title="Gait diagrams at MI 0.15 from each body's contacts"
        )
    return figs


TRANSFER = Experiment(
    name="transfer",
    figure="Discussion, Video S13",
    title="Transfer: the unchanged network on a PhantomX-class hexapod",
    paper="The controller transfers to another six-legged machine with the same internal network: only the "
    "joint ranges and the forward models' parameters change, the forward models re-learn online, and with "
    "MI 0.15 the other machine walks a tripod at about 0.8 Hz.",
    grid=Grid({}, conditions=_transfer_conditions(30.0, 15.0, 10_000)),
    quick=Grid({}, conditions=_transfer_conditions(12.0, 10.0, 3_000)),
    summarise=_transfer_summary,
    criterion=Criterion(
        "the second body walks forward at MI 0.15 with the tripod gait label at 0.65-0.95 Hz "
        "(1 / stride from its contacts), all six forward models converge, and searching fires on drop-2.5cm "
        "but not on flat",
        _transfer_check,
    ),
    figures=_transfer_figures,
    notes="The second body is bodies/phantomx.toml (docs/bodies.md#phantomx); its foot contact is estimated "
    "from each leg's three servo loads and angles (the leg's static foot force, "
    "docs/bodies.md#load-contact-sensor), its servos at the AX-12A's softest compliance slope, 128. The "
    "searching cells use each body's shipped forward models at the MI they were learned at (AMOS II 0.06, "
    "PhantomX 0.15).",
)


REGISTRY: dict[str, Experiment] = {
    e.name: e
    for e in (
        CPG_FREQUENCY,
        GAITS,
        FORWARD_MODEL,
        SEARCHING,
        ELEVATION,
        ENERGY,
        TERRAIN_SWITCH,
        OBSTACLES,
        CLIMB,
        DAMAGE,
        CLEARANCE,
        TRANSFER,
    )
}
"""Every experiment by name, in the order ``amosctl experiment all`` runs them and the report shows them."""


def cells_of(experiment: Experiment, *, quick: bool = False, seeds: int | None = None) -> list[Cell]:
    """The cells ``amosctl experiment NAME`` runs (``seeds`` replaces the grid's seed count)."""
    grid = experiment.quick if quick else experiment.grid
    if experiment is ENERGY:
        grid = energy_grid(grid)
    return grid.cells(experiment.name, seeds)


__all__ = [
    "ENERGY_GROUNDS",
    "PAPER_CHEAPEST",
    "REGISTRY",
    "STUCK_FRACTION",
    "Criterion",
    "Experiment",
    "Grid",
    "Verdict",
    "cells_of",
    "cheapest",
    "energy_rows",
    "profile_for_ground",
    "rank_correlation",
    "world_terrain",
]
