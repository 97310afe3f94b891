"""The cells the paper's experiments are made of, and the measures taken from each walk's log.

One cell function, :func:`walk_trace`, serves every walking experiment (docs/experiments.md): it is one
:func:`amosctl.app.run` on the simulator, composed exactly as ``amosctl run`` composes it (the profile's
behaviour selector, so a profile's per-terrain body lift and ``--gait auto`` apply as on the command
line), with the run's log in the cell's working folder. The log is then read back and reduced to
numbers (CPG frequency, gait label, reflex onsets, distance, energy) and to short, rounded traces a
figure needs (gait diagram, S/E, joint angles, forward-model weights), so a cached result is small (the
sweep keeps at most 64 KiB per cell) and the figure can be redrawn without walking again.

Parameters of a cell (all optional but ``profile``):

* ``profile``, ``world``, ``mi``, ``gait``, ``duration_s``, ``damage`` (comma-separated
  ``JOINT=limp|locked[@S]``), ``calibration``, ``body``: the :class:`~amosctl.app.RunRequest` fields
  (``body`` with ``body_sha256``, its file's hash: :func:`amosctl.experiments.run_cell.body_params`);
* ``overrides``: ``dotted.key=toml-value`` pairs separated by ``;`` written into a profile that
  ``extends`` ``profile`` (``controller.local_leg.searching=false;controller.backbone.enabled=false``);
  the file lives in the working folder, so only the text is part of the cell's key;
* ``keep``: what traces to return, comma-separated: ``gait``, ``reflex``, ``joints:<leg>``, ``fm``,
  ``mi``, ``bj``; ``trace_from_s`` / ``trace_s``: the window of the traces (default: the last 12 s);
* ``learn``: walk the forward-model calibration instead (:func:`amosctl.app.calibrate`; ``mi``, ``world``
  and ``max_steps`` apply), for Figure 6.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from amosctl.experiments.run_cell import BODY_KEY
from amosctl.experiments.run_cell import SWEEP_PRELOAD as WALK_PRELOAD
from amosctl.experiments.sweep import Cell

SWEEP_PRELOAD = (*WALK_PRELOAD, "amosctl.analysis.gait")
"""What a walk imports, loaded once in a pool's fork server (docs/sweeps.md#start-method)."""
RUN_FIELDS = ("profile", "body", "world", "mi", "gait", "duration_s", "damage", "calibration")
CELL_FIELDS = (*RUN_FIELDS, BODY_KEY, "condition", "overrides", "keep", "trace_from_s", "trace_s", "learn",
               "max_steps")  # fmt: skip
TRACE_POINTS = 400
"""The most samples a trace keeps (a longer window is thinned by taking every n-th step)."""
TRACE_DIGITS = 4
GAIT_WINDOW_STEPS = 240
"""Steps of the gait diagram kept per cell (about 9 s: two strides of the slowest paper gait)."""
JOINTS = ("TC", "CTr", "FTi")


def _round(values: np.ndarray) -> list[float | None]:
    """A trace as JSON numbers (NaN -> None), rounded so a cell's result stays small."""
    return [None if not math.isfinite(v) else round(float(v), TRACE_DIGITS) for v in values]


def _thin(n: int, points: int = TRACE_POINTS) -> int:
    return max(1, math.ceil(n / points))


def derived_profile(base: str, overrides: str, workdir: Path) -> str:
    """A profile file in ``workdir`` that extends ``base`` (a name or a path) and sets ``overrides``
    (``a.b.c=value;...``, each value TOML); its path. Why a file: the run then loads, validates and logs
    the profile exactly as ``amosctl run --profile FILE`` would."""
    from amosctl import paths

    parent = paths.resolve("profiles", base)
    tables: dict[str, list[str]] = {}
    for item in (part.strip() for part in overrides.split(";")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep or "." not in key.strip():
            raise ValueError(
                f"override {item!r}: write table.key=value (e.g. controller.backbone.enabled=true)"
            )
        table, _, name = key.strip().rpartition(".")
        tables.setdefault(table, []).append(f"{name} = {value.strip()}")
    lines = [f'extends = "{parent.resolve().as_posix()}"', ""]
    for table, entries in tables.items():
        lines += [f"[{table}]", *entries, ""]
    path = workdir / "profile.toml"
    path.write_text("\n".join(lines), encoding="utf-8")
    return str(path)


def cpg_frequency_hz(signal: np.ndarray, step_s: float) -> float | None:
    """The CPG's frequency from its output: upward zero crossings over the time they span; None when
    fewer than two crossings fall in the window (a frequency below about 1 / window)."""
    x = signal[np.isfinite(signal)]
    x = x - float(np.median(x)) if len(x) else x
    ups = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    if len(ups) < 2:
        return None
    return float((len(ups) - 1) / ((ups[-1] - ups[0]) * step_s))


def _events(reader: Any) -> list[dict[str, Any]]:
    out = []
    for e in reader.events():
        if e.kind in ("searching_onset", "elevation_onset", "terrain", "gait", "mi", "damage"):
            out.append(
                {"t": round(e.t, 3), "kind": e.kind, **{k: v for k, v in e.data.items() if _scalar(v)}}
            )
    return out[:400]


def _scalar(v: object) -> bool:
    return v is None or isinstance(v, str | int | float | bool)


def read_log(path: Path, names: tuple[str, ...]) -> dict[str, Any]:
    """The per-step arrays of a log's walk (up to where the final park began): time, foot contacts,
    command, the snapshot signals ``names``, and the body it was recorded with (its metadata; an old
    log's: AMOS II)."""
    from amosctl.body import body_of_log
    from amosctl.runtime.log import open_log

    reader = open_log(path)
    park = reader.park_step()
    t: list[float] = []
    fc: list[np.ndarray] = []
    cmd: list[np.ndarray] = []
    current: list[float] = []
    sig: dict[str, list[float]] = {n: [] for n in names}
    for s in reader.steps(snapshot=True):
        if park is not None and s.step >= park:
            break
        t.append(s.t)
        fc.append(s.sensors.foot_contact)
        cmd.append(s.command.values)
        current.append(s.sensors.current_a)
        for n in names:
            sig[n].append(s.snapshot.get(n, math.nan))
    return {
        "t": np.array(t, dtype=float),
        "fc": np.array(fc, dtype=float).reshape(len(t), 6),
        "cmd": np.array(cmd, dtype=float).reshape(len(t), -1),
        "current": np.array(current, dtype=float),
        "signals": {n: np.array(v, dtype=float) for n, v in sig.items()},
        "events": _events(reader),
        "step_s": float(reader.run.get("step_s") or 0.0372),
        "body": body_of_log(reader.run, str(path)),
    }


def _wanted(keep: set[str]) -> tuple[str, ...]:
    from amosctl.robot import LEG_NAMES

    names = ["mi", "cpg.C1", "bj.output"]
    names += [f"{g}.{leg}" for g in ("S", "E") for leg in LEG_NAMES]
    if "fm" in keep:
        names += [
            f"{g}.{leg}"
            for g in ("fm.w_rec", "fm.w_in", "fm.bias", "fm.converged", "ctr", "F")
            for leg in LEG_NAMES
        ]
    return tuple(names)


def measures(
    data: Mapping[str, Any], profile: Any, keep: set[str], window: tuple[float | None, float | None]
) -> dict[str, Any]:
    """Numbers and traces of one walk's log arrays (see the module)."""
    from amosctl.analysis.gait import GaitAnalysisError, analyse_contacts, stance_from_contacts
    from amosctl.app.gait import contact_threshold
    from amosctl.body import default_body
    from amosctl.robot import LEG_NAMES, parse_joint

    t, fc, step_s = data["t"], data["fc"], data["step_s"]
    sig = data["signals"]
    n = len(t)
    out: dict[str, Any] = {"log_steps": n}
    if n < 4:
        return out
    half = n // 3  # the CPG and the delay lines settle first
    out["cpg_hz"] = cpg_frequency_hz(sig["cpg.C1"][half:], step_s)
    threshold = contact_threshold(profile.controller.preprocessing)
    try:
        gait = analyse_contacts(fc[half:], step_s, threshold)
        out["gait_label"] = gait.label
        out["gait_nearest"] = gait.nearest
        out["stride_s"] = round(gait.period_steps * step_s, 4) if math.isfinite(gait.period_steps) else None
        out["duty_factor"] = {
            leg: (None if g.duty_factor is None else round(g.duty_factor, 3)) for leg, g in gait.legs.items()
        }
    except (GaitAnalysisError, ValueError, ZeroDivisionError) as exc:
        out["gait_label"] = None
        out["gait_error"] = str(exc)[:200]
    local = profile.controller.local_leg
    out["thresholds"] = {"searching": local.searching_threshold, "elevation": local.elevation_threshold}
    out["S_max"] = {leg: _num(np.nanmax(sig[f"S.{leg}"])) for leg in LEG_NAMES}
    out["E_max"] = {leg: _num(np.nanmax(sig[f"E.{leg}"])) for leg in LEG_NAMES}
    body = data.get("body") or default_body()  # the walk's body (amosctl.body.Body), else AMOS II
    deg = body.joint_map().to_degrees(data["cmd"])  # (n, 19): the conversion is per motor
    out["bj_max_deg"] = _num(float(np.nanmax(deg[:, parse_joint("BJ")])))
    power = np.nan_to_num(data["current"]) * body.servo.supply_voltage_v
    out["mean_power_w"] = _num(float(np.mean(power)))
    out["events"] = data["events"]
    start_s = window[0] if window[0] is not None else max(0.0, float(t[-1] - t[0]) - 12.0)
    lo = t[0] + start_s
    hi = lo + window[1] if window[1] is not None else math.inf
    sel = np.flatnonzero((t >= lo) & (t <= hi))
    if not len(sel):
        return out
    k = _thin(len(sel), TRACE_POINTS // 3 if "fm" in keep else TRACE_POINTS)
    thin = sel[::k]
    traces: dict[str, Any] = {"t": _round(t[thin] - t[0]), "every_steps": k, "step_s": step_s}
    if "gait" in keep:
        stance, known = stance_from_contacts(fc, threshold)
        g = sel[-GAIT_WINDOW_STEPS:] if window[0] is None else sel[:GAIT_WINDOW_STEPS]
        traces["gait_t0"] = round(float(t[g[0]] - t[0]), 4)
        traces["swing"] = [
            "".join("1" if (kn and not st) else "0" for st, kn in zip(stance[g, i], known[g, i], strict=True))
            for i in range(6)
        ]
    if "reflex" in keep:
        traces["S"] = {leg: _round(sig[f"S.{leg}"][thin]) for leg in LEG_NAMES}
        traces["E"] = {leg: _round(sig[f"E.{leg}"][thin]) for leg in LEG_NAMES}
    if "mi" in keep:
        traces["mi"] = _round(sig["mi"][thin])
    if "bj" in keep:
        traces["bj_deg"] = _round(deg[thin, parse_joint("BJ")])
    for item in keep:
        if item.startswith("joints:"):
            leg = item.split(":", 1)[1]
            traces[f"joints.{leg}"] = {j: _round(deg[thin, parse_joint(f"{leg}.{j}")]) for j in JOINTS}
    if "fm" in keep:
        traces["fm"] = {
            leg: {g: _round(sig[f"fm.{g}.{leg}"][thin]) for g in ("w_rec", "w_in", "bias")}
            for leg in LEG_NAMES
        }
    out["traces"] = traces
    return out


def _num(v: float) -> float | None:
    return round(float(v), 6) if math.isfinite(v) else None


def walk_trace(cell: Cell, workdir: Path) -> dict[str, Any]:
    """One walk (or, with ``learn``, one forward-model calibration walk) and its measures."""
    from amosctl.experiments.run_cell import simulate
    from amosctl.jsonable import finite_or_none
    from amosctl.profile import load_profile

    params = dict(cell.param_dict)
    unknown = sorted(set(params) - set(CELL_FIELDS))
    if unknown:
        raise ValueError(f"not a cell parameter: {', '.join(unknown)} (allowed: {', '.join(CELL_FIELDS)})")
    params.pop("condition", None)  # a label of the experiment's, part of the key only
    params.pop(BODY_KEY, None)  # likewise
    keep = {k.strip() for k in str(params.pop("keep", "") or "").split(",") if k.strip()}
    window = (params.pop("trace_from_s", None), params.pop("trace_s", None))
    profile_name = str(params.pop("profile", "flat"))
    overrides = params.pop("overrides", None)
    if overrides:
        profile_name = derived_profile(profile_name, str(overrides), workdir)
    if params.pop("learn", False):
        return _learn(cell, workdir, profile_name, params, keep, window)
    params.pop("max_steps", None)
    summary = simulate(cell, workdir, {**params, "profile": profile_name})
    profile = load_profile(profile_name).profile
    out: dict[str, Any] = {
        "steps": summary.steps,
        "duration_s": summary.duration_s,
        "forward_m": finite_or_none(summary.forward_m),
        "distance_m": finite_or_none(summary.distance_m),
        "path_m": finite_or_none(summary.path_m),
        "energy_j": finite_or_none(summary.energy_j),
        "energy_per_m_j": finite_or_none(summary.energy_per_m_j),
        "fell": summary.fell,
        "gait": summary.gait,
        "mi": summary.mi,
        "searching_events": dict(summary.searching_events),
        "elevation_events": dict(summary.elevation_events),
    }
    if summary.log is not None:
        out |= measures(read_log(Path(summary.log), _wanted(keep)), profile, keep, window)
    return out


def _learn(
    cell: Cell,
    workdir: Path,
    profile_name: str,
    params: dict[str, Any],
    keep: set[str],
    window: tuple[float | None, float | None],
) -> dict[str, Any]:
    """A forward-model calibration walk (learning from the initial weights); its convergence and weights."""
    from amosctl.app import CalibrateRequest, calibrate
    from amosctl.app.calibrate import calibration_profile

    mi = params.get("mi")
    request = CalibrateRequest(
        out=workdir / "calibration.toml",
        profile=profile_name,
        body=params.get("body"),
        mi=None if mi is None else float(mi),
        max_steps=params.get("max_steps"),
        world=params.get("world"),
        seed=cell.seed,
        log=str(workdir / "calibration.mcap"),
    )
    report = calibrate(request)
    if report.interrupted:
        raise KeyboardInterrupt
    legs = report.as_dict()["legs"]
    _, profile = calibration_profile(profile_name, request.mi)
    out: dict[str, Any] = {
        "steps": report.steps,
        "max_steps": report.max_steps,
        "all_converged": report.all_converged,
        "legs": legs,
    }
    out["stop_criterion"] = {"threshold": report.stop_threshold, "steps": report.stop_steps}
    data = read_log(report.log, _wanted({"fm"}))
    out |= measures(data, profile, {"fm"}, window)
    out.pop("events", None)
    # the hysteresis loop of Figure 6C: the converged neuron F driven by a CTr input sweeping -1 -> 1 -> -1
    out["hysteresis"] = {leg: hysteresis(v["w_rec"], v["w_in"], v["bias"]) for leg, v in legs.items()}
    return out


def hysteresis(w_rec: float, w_in: float, bias: float, points: int = 41) -> dict[str, Any]:
    """The output of a single recurrent tanh neuron (paper equation 5) for an input rising from -1 to 1
    and falling back, relaxed to its fixed point at each input; the two switching inputs where its
    output changes sign on the way up and on the way down (None where it never does)."""
    up = np.linspace(-1.0, 1.0, points)
    xs = np.concatenate([up, up[::-1]])
    o, ys = -1.0, []
    for x in xs:
        for _ in range(200):
            o = math.tanh(w_rec * o + w_in * x + bias)
        ys.append(o)
    y = np.array(ys)

    def switch(seg_x: np.ndarray, seg_y: np.ndarray) -> float | None:
        idx = np.flatnonzero(np.sign(seg_y[:-1]) != np.sign(seg_y[1:]))
        return None if not len(idx) else round(float(seg_x[idx[0] + 1]), 4)

    return {
        "input": _round(xs),
        "output": _round(y),
        "switch_up": switch(up, y[:points]),
        "switch_down": switch(up[::-1], y[points:]),
    }


__all__ = [
    "CELL_FIELDS",
    "SWEEP_PRELOAD",
    "cpg_frequency_hz",
    "derived_profile",
    "hysteresis",
    "measures",
    "read_log",
    "walk_trace",
]
