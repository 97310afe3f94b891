"""``experiment NAME --body B``: every cell walks body B, and the cell cache keys cells by body."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from amosctl.experiments.cache import cell_key
from amosctl.experiments.definitions import REGISTRY, cells_of
from amosctl.experiments.run_cell import BODY_KEY, body_params
from amosctl.experiments.sweep import Cell
from amosctl.paths import shipped_dir
from tests.cli_helpers import run_amosctl


def _experiment(tmp_path: Path, *args: str) -> dict:
    proc = run_amosctl(
        "experiment", "cpg-frequency", "--quick", "--workers", "1", "--json", "--cache", "cache",
        "--out", "out", *args, cwd=tmp_path, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _entries(tmp_path: Path) -> dict[tuple[str | None, float], dict]:
    """The cached cells by (body, MI)."""
    out = {}
    for path in (tmp_path / "cache").glob("*/cpg-frequency/*.json"):
        entry = json.loads(path.read_text())
        params = entry["identity"]["params"]
        out[(params.get("body"), params["mi"])] = entry["result"]
    return out


@pytest.mark.slow
def test_a_second_bodys_cells_are_not_served_from_amos2s_cache(tmp_path: Path) -> None:
    amos2 = _experiment(tmp_path)
    assert (amos2["ran"], amos2["cached"]) == (4, 0)
    phantomx = _experiment(tmp_path, "--body", "phantomx")
    assert (phantomx["ran"], phantomx["cached"]) == (4, 0)  # nothing of amos2's served
    assert "--body phantomx" in phantomx["command"]
    again = _experiment(tmp_path, "--body", "phantomx")
    assert (again["ran"], again["cached"]) == (0, 4)
    entries = _entries(tmp_path)
    mis = sorted(mi for body, mi in entries if body is None)
    assert len(mis) == 4 and sorted(mi for body, mi in entries if body == "phantomx") == mis
    for mi in mis:  # each body walked its own legs: the same CPG, another walk (distance or energy)
        a, p = entries[(None, mi)], entries[("phantomx", mi)]
        assert a["cpg_hz"] == pytest.approx(p["cpg_hz"], rel=0.05)
        walk = ("forward_m", "energy_j")  # one alone can coincide (MI 0.19: 0.532 vs 0.540 m)
        assert [a[k] for k in walk] != pytest.approx([p[k] for k in walk], rel=0.02), mi


def test_a_body_files_text_keys_its_cells(tmp_path: Path) -> None:
    mine = tmp_path / "mine.toml"
    text = (shipped_dir("bodies") / "amos2.toml").read_text()
    mine.write_text(text)
    cell = cells_of(REGISTRY["cpg-frequency"], quick=True)[0]
    assert body_params(None) == {}  # without --body a cell keeps the key it always had

    def key(body: str) -> str:
        on_body = Cell.of(cell.experiment, {**cell.param_dict, **body_params(body)}, cell.seed)
        return cell_key({"experiment": on_body.experiment, "params": dict(on_body.params), "seed": 0})

    first = body_params(str(mine))
    assert first["body"] == str(mine) and len(first[BODY_KEY]) == 64
    before = key(str(mine))
    mine.write_text(text.replace("[servo]", "[servo]\n# an edit", 1))
    assert key(str(mine)) != before  # an edited body file is walked again, not served from the cache
