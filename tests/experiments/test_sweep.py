"""The sweep executor: cells in, results in cell order, the same numbers serially, on the pool and on Ray;
a cache that resumes and survives damage; failures named by their cell; Ctrl-C that shuts down cleanly."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from amosctl.experiments.cache import FORMAT, Cache, code_version
from amosctl.experiments.sweep import (
    Cell,
    SweepFailed,
    SweepInterrupted,
    SweepProgress,
    run_sweep,
)

HERE = Path(__file__).parent
SQUARE = "sweep_cells:square"
WALK = "amosctl.experiments.run_cell:walk"


def _cells(n: int = 5, experiment: str = "sq") -> list[Cell]:
    return [Cell.of(experiment, {"x": x}, seed=x % 2) for x in range(n)]


# ------------------------------------------------------------------------------------------------ cells


def test_a_cell_is_plain_sorted_picklable_data() -> None:
    a = Cell.of("walk", {"mi": 0.19, "duration_s": 5.0}, seed=3)
    b = Cell.of("walk", {"duration_s": 5.0, "mi": 0.19}, seed=3)
    assert a == b and hash(a) == hash(b)
    assert a.params == (("duration_s", 5.0), ("mi", 0.19))
    assert pickle.loads(pickle.dumps(a)) == a
    assert a.label() == "walk duration_s=5.0 mi=0.19 seed=3"
    assert a.get("mi") == 0.19 and a.get("missing", 1) == 1


@pytest.mark.parametrize(
    ("experiment", "params", "seed", "word"),
    [
        ("has space", {}, 0, "experiment name"),
        ("../up", {}, 0, "experiment name"),
        ("ok", {"x": float("nan")}, 0, "finite"),
        ("ok", {"x": [1, 2]}, 0, "a str, int"),
        ("ok", {"1x": 1}, 0, "parameter name"),
        ("ok", {}, -1, "seed"),
        ("ok", {}, True, "seed"),
    ],
)
def test_a_bad_cell_is_refused(experiment: str, params: dict, seed: int, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        Cell.of(experiment, params, seed=seed)


def test_unsorted_params_are_refused() -> None:
    with pytest.raises(ValueError, match="sorted"):
        Cell("x", (("b", 1), ("a", 2)))


def test_a_lambda_is_not_a_cell_function() -> None:
    with pytest.raises(ValueError, match="module level"):
        run_sweep(lambda cell, wd: {}, _cells(1))


# -------------------------------------------------------------------------------------- serial + cache


def test_serial_results_are_in_cell_order_and_json_shaped(tmp_path: Path) -> None:
    cells = list(reversed(_cells(4)))
    out = run_sweep(SQUARE, cells)
    assert [r["y"] for r in out.results] == [9.0, 4.0, 1.0, 0.0]
    assert out.results[0]["pair"] == [1, 2]  # as JSON gives it back, so a cached result is equal
    assert (out.ran, out.cached, out.executor) == (4, 0, "serial")


def test_a_duplicate_cell_runs_once() -> None:
    cell = Cell.of("sq", {"x": 2})
    progress: list[SweepProgress] = []
    out = run_sweep(SQUARE, [cell, cell], on_progress=progress.append)
    assert out.results == [out.results[0]] * 2 and out.ran == 2
    assert len(progress) == 1 and progress[0].done == 2


def test_the_cache_resumes_and_fresh_reruns(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first = run_sweep(SQUARE, _cells(4), cache=cache)
    assert (first.ran, first.cached) == (4, 0)
    again = run_sweep(SQUARE, _cells(5), cache=cache)
    assert (again.ran, again.cached) == (1, 4)
    assert again.results[:4] == first.results
    assert again.cell_s[:4] == [None] * 4 and again.cell_s[4] is not None and again.cell_s[4] >= 0
    fresh = run_sweep(SQUARE, _cells(5), cache=cache, fresh=True)
    assert (fresh.ran, fresh.cached) == (5, 0) and fresh.results == again.results
    entries = sorted((cache / first.code / "sq").glob("*.json"))
    assert len(entries) == 5
    entry = json.loads(entries[0].read_text())
    assert entry["format"] == FORMAT and entry["identity"]["fn"] == SQUARE
    assert entry["identity"]["code"] == first.code == code_version("sweep_cells")
    assert not list((cache / first.code / "sq").glob("*.tmp"))


def test_another_code_version_misses(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    out = run_sweep(SQUARE, _cells(2), cache=cache)
    other = Cache(cache, code="0" * 16)
    assert other.entries() == 0
    assert Cache(cache, code=out.code).entries() == 2


@pytest.mark.parametrize(
    "damage",
    [b"", b"{", b"\xff\xfe", b"[]", b'{"format": "other"}', b"x" * 300_000, "identity", "directory", "link"],
)
def test_a_damaged_entry_is_run_again_and_replaced(tmp_path: Path, damage: bytes | str) -> None:
    cache = tmp_path / "cache"
    cells = _cells(2)
    first = run_sweep(SQUARE, cells, cache=cache)
    entry = sorted((cache / first.code / "sq").glob("*.json"))[0]
    if damage == "identity":  # a well-formed entry of another cell copied over this one
        data = json.loads(entry.read_text())
        data["identity"]["seed"] = 99
        entry.write_text(json.dumps(data))
    elif damage == "link":
        target = tmp_path / "elsewhere.json"
        target.write_text(entry.read_text())
        entry.unlink()
        entry.symlink_to(target)
    elif damage == "directory":
        entry.unlink()
        entry.mkdir()
    else:
        assert isinstance(damage, bytes)
        entry.write_bytes(damage)
    with pytest.warns(UserWarning, match="not stored") if damage == "directory" else contextlib.nullcontext():
        again = run_sweep(SQUARE, cells, cache=cache)
    assert (again.ran, again.cached) == (1, 1)
    assert again.results == first.results
    if damage != "directory":
        assert run_sweep(SQUARE, cells, cache=cache).cached == 2
        assert not entry.is_symlink()


def test_old_code_versions_are_pruned(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    for i in range(6):
        c = Cache(cache, code=f"{i:016x}", keep_versions=3)
        c.put("sq", "a" * 64, {"k": i}, {"y": i}, 0.1)
        os.utime(c.folder, (1000 + i, 1000 + i))
    (cache / "mine.txt").write_text("not the cache's")
    Cache(cache, code=f"{5:016x}", keep_versions=3)
    left = sorted(p.name for p in cache.iterdir())
    assert left == [f"{3:016x}", f"{4:016x}", f"{5:016x}", "mine.txt"]


def test_the_working_folder_is_temporary_unless_given(tmp_path: Path) -> None:
    cells = _cells(2)
    run_sweep(SQUARE, cells)
    out = run_sweep(SQUARE, cells, workdir=tmp_path / "work")
    notes = sorted((tmp_path / "work" / "sq").glob("*/note.txt"))
    assert [n.read_text() for n in notes] == ["sq x=0 seed=0\n", "sq x=1 seed=1\n"]
    assert notes[0].parent.name.startswith("x=0-seed0-")
    # the folder is not part of the key: the same cells elsewhere hit the same cache entries
    cache = tmp_path / "cache"
    run_sweep(SQUARE, cells, cache=cache, workdir=tmp_path / "a")
    assert run_sweep(SQUARE, cells, cache=cache, workdir=tmp_path / "b").cached == 2
    assert out.ran == 2


def test_progress_counts_and_estimates(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    run_sweep(SQUARE, _cells(2), cache=cache)
    seen: list[SweepProgress] = []
    run_sweep(SQUARE, _cells(4), cache=cache, on_progress=seen.append)
    assert [(p.done, p.total, p.source) for p in seen] == [
        (1, 4, "cache"), (2, 4, "cache"), (3, 4, "ran"), (4, 4, "ran"),
    ]  # fmt: skip
    assert seen[0].eta_s is None and seen[2].eta_s is not None and seen[-1].eta_s == 0.0
    assert all(p.elapsed_s >= 0 for p in seen)


# ------------------------------------------------------------------------------------------- failures


@pytest.mark.parametrize("executor", ["serial", pytest.param("pool", marks=pytest.mark.slow)])
def test_a_failing_cell_is_named_with_its_message(tmp_path: Path, executor: str) -> None:
    cells = [Cell.of("sq", {"x": x}) for x in (1, 2, 3, 4)]
    with pytest.raises(SweepFailed) as info:
        run_sweep("sweep_cells:fail_on_three", cells, executor=executor, workers=2,
                  cache=tmp_path / "c", stop_on_error=False)  # fmt: skip
    err = info.value
    assert len(err.failures) == 1
    failure = err.failures[0]
    assert failure.cell == cells[2] and failure.error_type == "ValueError"
    assert failure.message == "x may not be 3" and failure.where.startswith("sweep_cells.py:")
    assert "sq x=3 seed=0: ValueError: x may not be 3 (at sweep_cells.py:" in str(err)
    assert "Traceback" not in str(err)
    assert [r is not None for r in err.results] == [True, True, False, True]
    assert err.exit_code == 1
    # the cells that finished are cached: only the failing one runs again
    with pytest.raises(SweepFailed):
        run_sweep("sweep_cells:fail_on_three", cells, cache=tmp_path / "c")
    assert Cache(tmp_path / "c", code=code_version("sweep_cells")).entries() == 3


def test_stop_on_error_starts_no_more_cells() -> None:
    cells = [Cell.of("sq", {"x": x}) for x in (3, 1, 2)]
    with pytest.raises(SweepFailed) as info:
        run_sweep("sweep_cells:fail_on_three", cells)
    assert info.value.results == [None, None, None]


def test_a_result_that_is_not_json_is_a_failure() -> None:
    with pytest.raises(SweepFailed, match="not JSON"):
        run_sweep("sweep_cells:not_json", _cells(1))


def test_a_missing_cell_function_fails_before_anything_runs() -> None:
    with pytest.raises(AttributeError):
        run_sweep("sweep_cells:nope", _cells(1))
    with pytest.raises(ModuleNotFoundError):
        run_sweep("no_such_module_here:f", _cells(1))


def test_a_bad_run_parameter_is_a_failing_cell() -> None:
    cells = [Cell.of("walk", {"profile": "no-such-profile", "duration_s": 1.0})]
    with pytest.raises(SweepFailed, match="ConfigError: no profile named 'no-such-profile'"):
        run_sweep(WALK, cells)
    with pytest.raises(SweepFailed, match="not a run parameter: speed"):
        run_sweep(WALK, [Cell.of("walk", {"speed": 1})])


def test_an_interrupted_serial_sweep_keeps_what_finished(tmp_path: Path) -> None:
    """A cell that ends by Ctrl-C (a walk whose loop parked on SIGINT raises KeyboardInterrupt) is no
    result: the sweep stops, raises SweepInterrupted with what finished, and caches only that."""
    cells = [Cell.of("sq", {"x": x}) for x in (1, 2, 3)]
    with pytest.raises(SweepInterrupted) as info:
        run_sweep("sweep_cells:interrupt_on_two", cells, cache=tmp_path / "c")
    assert isinstance(info.value, KeyboardInterrupt)
    assert info.value.done == 1 and info.value.results[0] == {"y": 1.0, "seed": 0, "pair": [1, 2]}
    assert info.value.results[1:] == [None, None]
    assert Cache(tmp_path / "c", code=code_version("sweep_cells")).entries() == 1


# --------------------------------------------------------------------------------------------- the pool


@pytest.mark.slow
def test_the_pool_returns_cell_order_from_several_workers(tmp_path: Path) -> None:
    cells = [Cell.of("slow", {"x": x, "s": 0.05}) for x in range(8)]
    out = run_sweep("sweep_cells:slow", cells, executor="pool", workers=2)
    assert [r["x"] for r in out.results] == list(range(8))
    assert len({r["pid"] for r in out.results}) == 2 and os.getpid() not in {r["pid"] for r in out.results}
    assert out.workers == 2


@pytest.mark.slow
def test_a_worker_that_dies_is_a_failure_of_its_cells_not_a_pool_traceback(tmp_path: Path) -> None:
    cells = [Cell.of("slow", {"x": x, "s": 0.05}) for x in range(6)]
    with pytest.raises(SweepFailed, match="BrokenProcessPool: a worker process died") as info:
        run_sweep("sweep_cells:die_on_two", cells, executor="pool", workers=2, cache=tmp_path / "c")
    assert cells[2] in [f.cell for f in info.value.failures]
    assert info.value.results[2] is None
    assert "Traceback" not in str(info.value)


_INTERRUPTED_SWEEP = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {here!r})
    from amosctl.experiments.sweep import Cell, SweepInterrupted, run_sweep

    def progress(p):
        assert p.done <= p.total, p
        print("done", p.done, flush=True)

    if __name__ == "__main__":
        cells = [Cell.of("slow", {{"x": x, "s": 0.4}}) for x in range(12)]
        try:
            out = run_sweep("sweep_cells:slow", cells, executor="pool", workers=2, cache={cache!r},
                            on_progress=progress)
            print("finished", out.ran, out.cached, flush=True)
        except SweepInterrupted as exc:
            print("interrupted", exc.done, flush=True)
            sys.exit(130)
    """
)


@pytest.mark.slow
def test_ctrl_c_cancels_pending_cells_and_a_rerun_resumes(tmp_path: Path) -> None:
    """SIGINT to the whole process group (what a terminal's Ctrl-C does): the workers ignore it, the
    parent cancels what has not started, keeps what finished, and exits without a pool traceback."""
    script = tmp_path / "sweep.py"
    script.write_text(_INTERRUPTED_SWEEP.format(here=str(HERE), cache=str(tmp_path / "cache")))
    proc = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("done"), line
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err, err
    interrupted = int(out.split("interrupted")[1].split()[0])
    assert 1 <= interrupted < 12
    reported = [int(x.split()[1]) for x in (line + out).splitlines() if x.startswith("done")]
    assert reported == list(range(1, interrupted + 1))  # each finished cell reported once
    rerun = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=60, check=True
    )
    ran, cached = map(int, rerun.stdout.split("finished")[1].split())
    assert cached >= interrupted and ran + cached == 12


# --------------------------------------------------------------------------- real cells: where they ran


def _walk_cells() -> list[Cell]:
    """Four 2 s walks on loose ground (its patch and the yielding soil depend on the seed)."""
    return [
        Cell.of("loose-walk", {"profile": "flat", "world": "loose", "mi": mi, "duration_s": 2.0}, seed=seed)
        for mi in (0.06, 0.19)
        for seed in (0, 1)
    ]


@pytest.fixture(scope="module")
def serial_walks() -> list[dict]:
    out = run_sweep(WALK, _walk_cells())
    assert all(r["ended"] == "duration" and r["steps"] > 0 for r in out.results)
    assert len({r["energy_j"] for r in out.results}) == 4  # four different walks
    return out.results


@pytest.mark.slow
def test_real_walks_give_the_same_numbers_on_the_pool(serial_walks: list[dict]) -> None:
    pooled = run_sweep(WALK, _walk_cells(), executor="pool", workers=2)
    assert pooled.workers == 2
    assert pooled.results == serial_walks


@pytest.mark.slow
def test_real_walks_give_the_same_numbers_from_a_spawned_pool(serial_walks: list[dict]) -> None:
    spawned = run_sweep(WALK, _walk_cells(), executor="pool", workers=2, start_method="spawn")
    assert spawned.results == serial_walks


@pytest.mark.slow
def test_real_walks_give_the_same_numbers_on_ray(serial_walks: list[dict], tmp_path: Path) -> None:
    """A local Ray instance of 2 CPUs (started here, shut down after): Ray is in the [test] extra, so
    this runs wherever the tests run."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        t0 = time.perf_counter()
        on_ray = run_sweep(WALK, _walk_cells(), executor="ray", workdir=tmp_path / "work")
        assert time.perf_counter() - t0 < 120
        assert ray.is_initialized()  # a Ray the caller started is left running
    finally:
        ray.shutdown()
    assert on_ray.results == serial_walks
    assert on_ray.workers == 2
    logs = sorted((tmp_path / "work" / "loose-walk").glob("*/run.mcap"))
    assert len(logs) == 4


@pytest.mark.slow
def test_ray_started_by_the_sweep_is_shut_down(serial_walks: list[dict]) -> None:
    import ray

    out = run_sweep(WALK, _walk_cells()[:2], executor="ray", ray_address="local", workers=2)
    assert out.results == serial_walks[:2]
    assert not ray.is_initialized()
