"""Every command that writes a file, run as a user runs it: an output path never destroys what is already
there, is checked before the robot moves or the work starts, and an output that fails late loses nothing.

The "full disk" and "read-only disk" cases use a real small tmpfs (conftest.small_fs), filled until the
kernel answers ENOSPC, or mounted read-only.
"""

from __future__ import annotations

import functools
import json
import os
import stat
import time
from pathlib import Path

import pytest
from cli_helpers import run_amosctl, start_amosctl

from amosctl.runtime.calibration import load_calibration
from amosctl.runtime.log import open_log

pytestmark = pytest.mark.slow  # every case starts the console script, some walk the robot

_amosctl = functools.partial(run_amosctl, flat_stderr=True, timeout=120)


def _refused(proc, *words: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr


# ------------------------------------------------------------------------------------------------- run


def test_run_log_to_a_fifo_is_refused_and_the_fifo_stays(tmp_path: Path) -> None:
    """Stands for ``--log /dev/full``: a device or fifo was replaced by a regular file, exit 0."""
    fifo = tmp_path / "full"
    os.mkfifo(fifo)
    _refused(_amosctl("run", "--duration", "1", "--log", str(fifo), cwd=tmp_path), "fifo", "--log")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]


def test_run_log_to_a_symlink_is_refused_and_the_link_stays(tmp_path: Path) -> None:
    victim = tmp_path / "victim.mcap"
    victim.write_bytes(b"not mine")
    (tmp_path / "link.mcap").symlink_to(victim)
    _refused(_amosctl("run", "--duration", "1", "--log", "link.mcap", cwd=tmp_path), "symbolic link")
    assert (tmp_path / "link.mcap").is_symlink() and victim.read_bytes() == b"not mine"


def test_run_never_turns_a_profile_or_a_foreign_json_into_its_output(tmp_path: Path) -> None:
    profile = tmp_path / "myprofile.toml"
    profile.write_text('extends = "flat"\n')
    precious = tmp_path / "precious.json"
    precious.write_text('{"mine": true}\n')
    proc = _amosctl("run", "--duration", "1", "--log", str(profile), cwd=tmp_path)
    _refused(proc, "not an amosctl MCAP log")
    _refused(_amosctl("run", "--duration", "1", "--summary-json", str(precious), cwd=tmp_path), "--force")
    assert profile.read_text() == 'extends = "flat"\n' and precious.read_text() == '{"mine": true}\n'
    assert not (tmp_path / "logs").exists()  # refused before a log was opened


def test_run_log_and_summary_json_may_not_be_one_file(tmp_path: Path, finished_log) -> None:
    log = finished_log(tmp_path / "sj.mcap")
    before = log.read_bytes()
    proc = _amosctl("run", "--duration", "1", "--log", "sj.mcap", "--summary-json", "sj.mcap", cwd=tmp_path)
    _refused(proc, "same file")
    assert log.read_bytes() == before


def test_run_reading_a_log_may_not_write_it(tmp_path: Path, finished_log) -> None:
    log = finished_log(tmp_path / "r.mcap")
    before = log.read_bytes()
    proc = _amosctl("run", "--driver", "replay", "--replay-log", "r.mcap", "--log", "r.mcap", cwd=tmp_path)
    _refused(proc, "reads")
    assert log.read_bytes() == before


def test_run_log_that_is_a_directory_is_refused_before_the_walk(tmp_path: Path) -> None:
    (tmp_path / "isdir.mcap").mkdir()
    t0 = time.monotonic()
    _refused(_amosctl("run", "--duration", "20", "--log", "isdir.mcap", cwd=tmp_path), "is a directory")
    assert time.monotonic() - t0 < 20  # no 20 s walk first
    assert not (tmp_path / "isdir.mcap.active").exists()


def test_run_over_its_own_log_and_summary_replaces_them(tmp_path: Path) -> None:
    for _ in range(2):
        args = ("--duration", "0.5", "--log", "a.mcap", "--summary-json", "a.json")
        proc = _amosctl("run", *args, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "a.json").read_text())["log"] == "a.mcap"
    assert open_log(tmp_path / "a.mcap").summary().steps > 0


def test_a_zero_byte_active_left_by_a_full_disk_does_not_block_the_next_run(small_fs) -> None:
    fs = small_fs("4m", full=True)
    proc = _amosctl("run", "--duration", "1", "--log", str(fs / "run.mcap"), cwd=fs.parent)
    assert proc.returncode != 0 and "cannot write log" in proc.stderr and "Traceback" not in proc.stderr
    assert sorted(p.name for p in fs.iterdir()) == ["filler"]  # the run did not start and left no stub
    (fs / "filler").unlink()
    (fs / "run.mcap.active").write_bytes(b"")  # as an older amosctl left it: reused, with a note
    proc = _amosctl("run", "--duration", "1", "--log", str(fs / "run.mcap"), cwd=fs.parent)
    assert proc.returncode == 0, proc.stderr
    assert "reused" in proc.stderr
    assert open_log(fs / "run.mcap").summary().steps > 0


@pytest.mark.slow
def test_a_second_writer_is_refused_and_deleting_the_active_never_mixes_two_runs(tmp_path: Path) -> None:
    log = tmp_path / "two.mcap"
    args = ("run", "--realtime", "--duration", "6", "--log", str(log), "--json")
    first = start_amosctl(*args, cwd=tmp_path, columns=1000)  # one line: the message names a path
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "two.mcap.active").exists():
            assert first.poll() is None and time.monotonic() < deadline, first.communicate()
            time.sleep(0.05)
        time.sleep(1.0)
        second = _amosctl("run", "--duration", "1", "--log", str(log), cwd=tmp_path)
        assert second.returncode != 0 and "holds the lock" in second.stderr, second.stderr
        (tmp_path / "two.mcap.active").unlink()  # what the old "or delete it" advice led to
        third = _amosctl("run", "--duration", "1", "--log", str(log), "--json", cwd=tmp_path)
        assert third.returncode == 0, third.stderr
        stdout, stderr = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 1 and "Traceback" not in stderr
    assert "deleted or replaced" in stderr
    orphan = tmp_path / Path(" ".join(stderr.split()).split("saved to ")[1].strip()).name
    # each file holds one run, walk plus park: the final log the third run's, the copy the first run's
    park = open_log(log).summary().steps - json.loads(third.stdout)["steps"]
    assert park > 0
    assert open_log(orphan).summary().steps == json.loads(stdout)["steps"] + park


# --------------------------------------------------------------------------------------------- recover


def _broken(tmp_path: Path, finished_log, steps: int = 400) -> Path:
    raw = finished_log(tmp_path / "whole.mcap", steps).read_bytes()
    broken = tmp_path / "x.mcap.active"
    broken.write_bytes(raw[: int(len(raw) * 0.8)])
    return broken


def test_recover_does_not_overwrite_a_file_that_is_not_a_log(tmp_path: Path, finished_log) -> None:
    broken = _broken(tmp_path, finished_log)
    precious = tmp_path / "precious.txt"
    precious.write_text("my notes\n")
    _refused(_amosctl("recover", str(broken), "-o", str(precious)), "not an amosctl MCAP log", "--force")
    assert precious.read_text() == "my notes\n"
    proc = _amosctl("recover", str(broken), "-o", str(precious), "--force")
    assert proc.returncode == 0, proc.stderr
    assert open_log(precious).summary().steps > 0


def test_recover_never_writes_through_a_planted_temporary_link(tmp_path: Path, finished_log) -> None:
    broken = _broken(tmp_path, finished_log)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "out.mcap.recovering").symlink_to(victim)
    proc = _amosctl("recover", str(broken), "-o", str(tmp_path / "out.mcap"))
    assert proc.returncode == 0, proc.stderr
    assert victim.read_text() == "precious\n"
    assert open_log(tmp_path / "out.mcap").summary().steps > 0


def test_recover_on_a_full_disk_says_what_was_salvaged_and_leaves_nothing(
    tmp_path: Path, finished_log, small_fs
) -> None:
    broken = _broken(tmp_path, finished_log, 2000)
    fs = small_fs("32k")
    proc = _amosctl("recover", str(broken), "-o", str(fs / "fixed.mcap"))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "No space left" in proc.stderr and "salvaged" in proc.stderr
    assert list(fs.iterdir()) == []


# ------------------------------------------------------------------------------------------- calibrate


def _calibrate(cwd: Path, *args: str):
    return _amosctl("calibrate-forward-models", "--max-steps", "20", "--json", *args, cwd=cwd)


@pytest.mark.slow
def test_calibrate_never_writes_through_a_planted_temporary_link(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "cal.toml.tmp").symlink_to(victim)
    proc = _calibrate(tmp_path, "--out", "cal.toml", "--log", "cal.mcap")
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr  # 1: not converged
    assert victim.read_text() == "precious\n"
    load_calibration(tmp_path / "cal.toml")


def test_calibrate_refuses_a_foreign_out_and_a_read_only_folder_before_walking(
    tmp_path: Path, small_fs
) -> None:
    profile = tmp_path / "mine.toml"
    profile.write_text('extends = "flat"\n')
    _refused(_calibrate(tmp_path, "--out", str(profile)), "not a calibration written by amosctl")
    assert profile.read_text() == 'extends = "flat"\n'
    ro = small_fs("64k", read_only=True)
    proc = _calibrate(tmp_path, "--out", str(ro / "cal.toml"), "--log", "walk.mcap")
    _refused(proc, "Read-only file system")
    assert not (tmp_path / "walk.mcap").exists()  # nothing walked


@pytest.mark.slow
def test_calibrate_on_a_full_disk_keeps_the_learned_calibration_beside_the_log(
    tmp_path: Path, small_fs
) -> None:
    fs = small_fs("64k", full=True)  # the folder takes an empty file (the check) but no data
    proc = _calibrate(tmp_path, "--out", str(fs / "cal.toml"), "--log", "walk.mcap")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "No space left" in proc.stderr and "walk.calibration.toml" in proc.stderr
    kept, _ = load_calibration(tmp_path / "walk.calibration.toml")
    assert kept.meta.steps > 0
    assert sorted(p.name for p in fs.iterdir()) == ["filler"]  # no stub, no temporary file


# ---------------------------------------------------------------------------------------------- terrain


@pytest.mark.slow
def test_train_terrain_checks_its_outputs_before_reading_any_data(tmp_path: Path) -> None:
    mine = tmp_path / "m.skops"
    mine.write_bytes(b"my own model")
    _refused(_amosctl("train-terrain", str(tmp_path / "no-data"), "--out", str(mine)), "--out", "--force")
    (tmp_path / "n.manifest.json").write_text("my notes")
    proc = _amosctl("train-terrain", str(tmp_path / "no-data"), "--out", str(tmp_path / "n.skops"))
    _refused(proc, "n.manifest")
    assert mine.read_bytes() == b"my own model"


def test_terrain_capture_refuses_a_file_as_folder_and_a_foreign_summary(tmp_path: Path) -> None:
    afile = tmp_path / "data"
    afile.write_text("not a folder")
    proc = _amosctl("terrain-capture", "--world", "flat", "--per-class", "1", "--out", str(afile))
    _refused(proc, "folder")
    folder = tmp_path / "set"
    folder.mkdir()
    (folder / "capture.json").write_text('{"mine": 1}')
    proc = _amosctl("terrain-capture", "--world", "flat", "--per-class", "1", "--out", str(folder))
    _refused(proc, "capture.json")
    assert (folder / "capture.json").read_text() == '{"mine": 1}'


# ----------------------------------------------------------------------------------------------- mboard


def test_mboard_sim_refuses_a_foreign_record_and_one_file_for_two_outputs(tmp_path: Path) -> None:
    precious = tmp_path / "precious.txt"
    precious.write_text("my notes\n")
    _refused(_amosctl("mboard-sim", "--record", str(precious), timeout=30), "--record", "--force")
    assert precious.read_text() == "my notes\n"
    args = ("--record", "x.jsonl", "--summary-json", "x.jsonl")
    proc = _amosctl("mboard-sim", *args, cwd=tmp_path, timeout=30)
    _refused(proc, "same file")
    assert not (tmp_path / "x.jsonl").exists()
