"""Controller test fixtures; also makes ``ctl_helpers`` importable (tests run with importlib mode)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from ctl_helpers import DelayedContactBody, config

from amosctl.runtime.controller.config import ForwardModelParams
from amosctl.runtime.controller.controller import Controller


@pytest.fixture(scope="session")
def learned_params() -> tuple[ForwardModelParams, int]:
    """Forward models learned at MI 0.02 on the synthetic body with a 2-step contact delay."""
    ctl = Controller(config(cpg={"mi": 0.02}))
    body = DelayedContactBody(ctl, delay=2)
    for _ in range(4000):
        body.step()
        if all(s.converged for s in ctl.forward_model_status()):
            break
    assert all(s.converged for s in ctl.forward_model_status()), ctl.forward_model_status()
    return ctl.forward_model_params(), ctl.step_count
