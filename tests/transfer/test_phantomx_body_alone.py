"""``--body phantomx`` on the default flat profile builds the PhantomX's own rigid feet (its body file's
``[feet]``), not AMOS II's spring, so it walks like ``--profile phantomx``: the transfer's walk
(docs/bodies.md#the-transfer-measured), a tripod at MI 0.15 from the load contacts, no searching on flat."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amosctl.analysis.gait import analyse_contacts
from amosctl.app import RunRequest, run
from amosctl.app.gait import contact_threshold
from amosctl.runtime.controller.config import PreprocessingConfig
from amosctl.runtime.log import open_log

MEASURED_FORWARD_M = 2.40
"""``amosctl run --body phantomx --world flat --mi 0.15 --duration 30``: 2.40 m forward, no fall, tripod
(docs/bodies.md#the-transfer-measured); with AMOS II's foot spring it fell after 22-30 s."""


@pytest.mark.slow
def test_phantomx_on_the_flat_profile_walks_30_s_without_falling(tmp_path: Path) -> None:
    result = run(
        RunRequest(
            profile="flat",
            body="phantomx",
            world="flat",
            mi=0.15,
            duration_s=30.0,
            log=str(tmp_path / "w.mcap"),
        )
    )
    s = result.summary
    assert not s.fell and s.duration_s >= 29.9
    assert s.forward_m > 0.8 * MEASURED_FORWARD_M
    assert sum(s.searching_events.values()) == 0  # the shipped forward models predict every flat step
    contacts = np.array([step.sensors.foot_contact for step in open_log(result.log).steps()])
    gait = analyse_contacts(contacts[len(contacts) // 5 :], 0.0372, contact_threshold(PreprocessingConfig()))
    assert gait.label == "tripod", (gait.label, gait.group_spread)
