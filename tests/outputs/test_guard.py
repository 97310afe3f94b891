"""amosctl.outputs (the one output-path guard) and the log writer's lock on its ``.active`` file."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from amosctl.errors import AmosError
from amosctl.outputs import (
    BOARD_RECORD,
    CALIBRATION,
    CAPTURE_FOLDER,
    MCAP_LOG,
    RUN_SUMMARY,
    TERRAIN_MODEL,
    OutputRefused,
    check_output,
    check_outputs,
    exclusive_temp,
    inode_of,
    mcap_header_state,
    replace_atomically,
    write_output,
)
from amosctl.robot import MotorCommand, SensorReading
from amosctl.runtime.log import LogError, LogWriter, open_log


def test_a_new_path_is_fine_and_nothing_is_created(tmp_path: Path) -> None:
    assert check_output(tmp_path / "new.mcap", MCAP_LOG) == tmp_path / "new.mcap"
    assert list(tmp_path.iterdir()) == []


def test_a_directory_a_fifo_and_a_device_are_never_outputs_even_with_force(tmp_path: Path) -> None:
    (tmp_path / "d.mcap").mkdir()
    os.mkfifo(tmp_path / "fifo")
    for path, why in ((tmp_path / "d.mcap", "directory"), (tmp_path / "fifo", "fifo")):
        for force in (False, True):
            with pytest.raises(OutputRefused, match=why) as info:
                check_output(path, MCAP_LOG, force=force, option="--log")
            assert info.value.exit_code == 2 and "--log" in str(info.value) and str(path) in str(info.value)
    with pytest.raises(OutputRefused, match="device"):
        check_output("/dev/null", RUN_SUMMARY, force=True)


def test_a_symlink_is_refused_unless_forced(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "link.json").symlink_to(victim)
    with pytest.raises(OutputRefused, match="symbolic link"):
        check_output(tmp_path / "link.json", RUN_SUMMARY)
    write_output(tmp_path / "link.json", b"{}", RUN_SUMMARY, force=True)  # the link itself is replaced
    assert victim.read_text() == "precious" and not (tmp_path / "link.json").is_symlink()


def test_a_foreign_file_is_replaced_only_with_force(tmp_path: Path) -> None:
    precious = tmp_path / "precious.json"
    precious.write_text('{"mine": 1}')
    with pytest.raises(OutputRefused, match="not an amosctl run summary.*--force"):
        write_output(precious, b"{}", RUN_SUMMARY)
    assert precious.read_text() == '{"mine": 1}'
    write_output(precious, b"{}", RUN_SUMMARY, force=True)
    assert precious.read_text() == "{}"


def test_our_own_files_are_recognised_and_replaced(tmp_path: Path, finished_log) -> None:
    log = finished_log(tmp_path / "run.mcap")
    assert check_output(log, MCAP_LOG) == log
    summary = tmp_path / "s.json"
    fields = {"driver": "sim", "profile": "flat", "steps": 1, "ended": "duration", "parked": "completed"}
    summary.write_text(json.dumps(fields))
    assert check_output(summary, RUN_SUMMARY) == summary
    cal = tmp_path / "cal.toml"
    cal.write_text(Path("calibrations/amos2-sim.toml").read_text())
    assert check_output(cal, CALIBRATION) == cal
    record = tmp_path / "r.jsonl"
    record.write_text('{"request": 0, "sent": false, "t": 0.0}\n')
    assert check_output(record, BOARD_RECORD) == record
    assert check_output(Path("models/terrain.skops"), TERRAIN_MODEL) == Path("models/terrain.skops")
    for kind in (CALIBRATION, RUN_SUMMARY, BOARD_RECORD, TERRAIN_MODEL):
        with pytest.raises(OutputRefused):
            check_output(log, kind)  # an MCAP log is none of the other kinds


def test_a_terrain_model_checks_its_manifest_too(tmp_path: Path) -> None:
    (tmp_path / "m.manifest.json").write_text("my notes")
    with pytest.raises(OutputRefused, match="m.manifest.json"):
        check_output(tmp_path / "m.skops", TERRAIN_MODEL)


def test_mcap_header_states() -> None:
    head = b"\x89MCAP0\r\n" + b"\x01" + (20).to_bytes(8, "little") + b"\0\0\0\0" + b"\x0c\0\0\0amosctl/0.1"
    assert mcap_header_state(head) == "amosctl"
    assert mcap_header_state(b"") == "truncated"
    assert mcap_header_state(head[:5]) == "truncated"
    assert mcap_header_state(head[:15]) == "truncated"
    assert mcap_header_state(head.replace(b"amosctl/", b"someone/")) == "other"
    assert mcap_header_state(b"PK\x03\x04 not mcap") == "other"


def test_two_outputs_or_an_output_and_an_input_may_not_be_one_file(tmp_path: Path) -> None:
    a = tmp_path / "a.mcap"
    same = tmp_path / "x" / ".." / "a.mcap"
    with pytest.raises(OutputRefused, match="same file as --summary-json"):
        check_outputs([(a, MCAP_LOG, "--log"), (same, RUN_SUMMARY, "--summary-json")])
    with pytest.raises(OutputRefused, match="same file"):  # the log's .active is one of its files
        check_outputs([(a, MCAP_LOG, "--log"), (tmp_path / "a.mcap.active", RUN_SUMMARY, "--summary-json")])
    data = tmp_path / "in.json"
    data.write_text("{}")
    os.link(data, tmp_path / "hard.json")  # another name of the same inode
    with pytest.raises(OutputRefused, match="reads"):
        check_outputs([(tmp_path / "hard.json", RUN_SUMMARY, "--summary-json")], inputs=[data], force=True)
    assert check_outputs([(a, MCAP_LOG, "--log"), (None, RUN_SUMMARY, "--summary-json")]) == [a, None]


def test_a_folder_output_takes_a_directory_not_a_file(tmp_path: Path) -> None:
    assert check_output(tmp_path, CAPTURE_FOLDER) == tmp_path
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputRefused, match="is a file"):
        check_output(tmp_path / "f", CAPTURE_FOLDER)


def test_exclusive_temp_never_opens_what_is_there(tmp_path: Path) -> None:
    target = tmp_path / "out.toml"
    fd, tmp = exclusive_temp(target)
    os.close(fd)
    assert tmp.parent == tmp_path and tmp.name.startswith("out.toml.") and tmp.stat().st_size == 0
    tmp2 = exclusive_temp(target)
    os.close(tmp2[0])
    assert tmp2[1] != tmp


def test_replace_atomically_renames_only_its_own_file(tmp_path: Path) -> None:
    target = tmp_path / "t"
    fd, tmp = exclusive_temp(target)
    identity = inode_of(fd)
    os.close(fd)
    tmp.unlink()
    (tmp_path / "other").write_text("someone else's")
    os.symlink(tmp_path / "other", tmp)  # swapped for a link while "being written"
    with pytest.raises(AmosError, match="replaced while being written"):
        replace_atomically(tmp, target, expected_inode=identity)
    assert not target.exists()


def test_write_output_on_a_full_disk_leaves_nothing(small_fs) -> None:
    fs = small_fs("64k", full=True)
    before = sorted(p.name for p in fs.iterdir())
    with pytest.raises(AmosError, match="No space left") as info:
        write_output(fs / "s.json", b"x" * 20_000, RUN_SUMMARY)
    assert not isinstance(info.value, OutputRefused)
    assert sorted(p.name for p in fs.iterdir()) == before


# ----------------------------------------------------------------------------------- the .active lock


def _writer(path: Path) -> LogWriter:
    return LogWriter(path, {"profile": "test"}, ["x"])


def _step(w: LogWriter, k: int) -> None:
    w.write_step(k, k * 0.0372, SensorReading(), MotorCommand.neutral(), np.zeros(1))


def test_a_second_writer_of_the_same_log_is_refused_at_once(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    first = _writer(path)
    with pytest.raises(LogError, match="another amosctl process.*holds the lock"):
        _writer(path)
    _step(first, 0)
    first.close()
    assert open_log(path).summary().steps == 1


def test_a_killed_runs_active_is_refused_with_the_recover_hint(tmp_path: Path, finished_log) -> None:
    path = tmp_path / "run.mcap"
    raw = finished_log(tmp_path / "full.mcap", 40).read_bytes()
    (tmp_path / "run.mcap.active").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(LogError, match="did not finish.*amosctl recover"):
        _writer(path)
    assert (tmp_path / "run.mcap.active").read_bytes() == raw[: len(raw) // 2]


@pytest.mark.parametrize("content", [b"", b"\x89MC", b"\x89MCAP0\r\n\x01\0\0"])
def test_an_active_that_holds_nothing_is_reused_with_a_note(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "run.mcap"
    (tmp_path / "run.mcap.active").write_bytes(content)
    w = _writer(path)
    assert w.notes and "reused" in w.notes[0]
    _step(w, 0)
    w.close()
    assert open_log(path).summary().steps == 1 and not (tmp_path / "run.mcap.active").exists()


def test_a_foreign_active_is_refused(tmp_path: Path) -> None:
    (tmp_path / "run.mcap.active").write_bytes(b"my notes, not a log")
    with pytest.raises(LogError, match="not an amosctl log"):
        _writer(tmp_path / "run.mcap")
    assert (tmp_path / "run.mcap.active").read_bytes() == b"my notes, not a log"


def test_a_symlinked_active_is_never_written_through(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "run.mcap.active").symlink_to(victim)
    with pytest.raises((LogError, OutputRefused), match="symbolic link"):
        _writer(tmp_path / "run.mcap")
    assert victim.read_text() == "precious"


def test_a_writer_whose_active_was_taken_away_keeps_its_data_apart(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    first = _writer(path)
    for k in range(3):
        _step(first, k)
    (tmp_path / "run.mcap.active").unlink()  # as the old "or delete it" advice did
    second = _writer(path)
    _step(second, 0)
    with pytest.raises(LogError, match="deleted or replaced.*saved to") as info:
        first.close()
    second.close()
    assert open_log(path).summary().steps == 1  # the second writer's log, renamed by itself
    orphan = Path(str(info.value).split("saved to ")[1])
    assert orphan.parent == tmp_path and open_log(orphan).summary().steps == 3


def test_a_writer_that_cannot_write_its_header_leaves_no_stub(small_fs) -> None:
    fs = small_fs("64k", full=True)
    with pytest.raises(LogError, match="cannot write log"):
        LogWriter(fs / "run.mcap", {"profile": "test", "pad": "x" * 20_000}, ["x"])
    assert sorted(p.name for p in fs.iterdir()) == ["filler"]
