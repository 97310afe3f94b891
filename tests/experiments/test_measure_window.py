"""The experiments' measures read a log's walk: the final park (the legs easing to the park pose, all in
stance) is in the log but not in the numbers, as ``amosctl gait`` leaves it out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amosctl.experiments.measure import _wanted, measures, read_log
from amosctl.profile import load_profile
from amosctl.runtime.log import open_log


@pytest.mark.slow
def test_the_measures_stop_where_the_final_park_begins(tmp_path: Path) -> None:
    from amosctl.app import RunRequest, run

    done = run(RunRequest(profile="flat", duration_s=6, log=str(tmp_path / "walk.mcap")))
    assert done.error is None and done.log is not None
    reader = open_log(done.log)
    logged = sum(1 for _ in reader.steps(snapshot=False))
    assert reader.park_step() == done.summary.steps < logged  # the park's steps follow the walk's in the log
    data = read_log(Path(done.log), _wanted({"gait"}))
    assert len(data["t"]) == done.summary.steps
    numbers = measures(data, load_profile("flat").profile, {"gait"}, (None, None))
    swing = np.array([[c == "1" for c in row] for row in numbers["traces"]["swing"]])
    # the gait diagram ends walking: some leg swings in its last second (the park is all stance)
    assert swing[:, -int(1.0 / data["step_s"]) :].any()
    assert (
        numbers["traces"]["gait_t0"] + swing.shape[1] * data["step_s"]
        <= done.summary.steps * data["step_s"] + 1e-6
    )


def test_a_log_that_never_parked_has_no_park_step(tmp_path: Path) -> None:
    from amosctl.runtime.log import LogWriter

    path = tmp_path / "no-park.mcap"
    with LogWriter(path, {"seed": "1"}, ()) as log:
        log.write_event(0.0, "drive", {"step": 0})
        log.write_event(0.5, "park", {"step": "7"})  # a park event without a step number is not a park
        log.write_event(0.6, "park", {"step": True})
    assert open_log(path).park_step() is None
    with LogWriter(path, {"seed": "1"}, (), force=True) as log:
        log.write_event(0.5, "park", {"step": 12})
        log.write_event(0.9, "park", {"step": 20})  # the first one is where the park began
    assert open_log(path).park_step() == 12
