"""`amosctl export-model`: the MJCF it writes loads in plain MuJoCo and is the robot we simulate."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from cli_helpers import run_amosctl

from amosctl.app.export_model import ExportRequest, export_model
from amosctl.drivers.sim.config import SimConfig
from amosctl.drivers.sim.driver import DEFAULT_STEP_S, build_model
from amosctl.drivers.sim.world import load_world
from amosctl.errors import ConfigError
from amosctl.profile import load_profile


def _simulated(world: str) -> mujoco.MjModel:
    profile = load_profile("flat").profile
    sim: SimConfig = profile.sim
    return build_model(load_world(world), sim, DEFAULT_STEP_S, True, profile.run.seed)


def _names(m: mujoco.MjModel, obj: mujoco.mjtObj, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, obj, i) or "" for i in range(n)]


REL = 1e-5
"""MjSpec.to_xml prints 6 significant digits, so every real number comes back within ~5e-6 relative."""


def _assert_same_robot(exported: mujoco.MjModel, simulated: mujoco.MjModel) -> None:
    assert exported.nbody == simulated.nbody
    assert _names(exported, mujoco.mjtObj.mjOBJ_BODY, exported.nbody) == _names(
        simulated, mujoco.mjtObj.mjOBJ_BODY, simulated.nbody
    )
    assert exported.njnt == simulated.njnt
    assert _names(exported, mujoco.mjtObj.mjOBJ_JOINT, exported.njnt) == _names(
        simulated, mujoco.mjtObj.mjOBJ_JOINT, simulated.njnt
    )
    np.testing.assert_array_equal(exported.jnt_type, simulated.jnt_type)
    np.testing.assert_array_equal(exported.jnt_limited, simulated.jnt_limited)
    np.testing.assert_allclose(exported.jnt_range, simulated.jnt_range, rtol=REL, atol=1e-9)
    assert exported.nu == simulated.nu
    assert _names(exported, mujoco.mjtObj.mjOBJ_ACTUATOR, exported.nu) == _names(
        simulated, mujoco.mjtObj.mjOBJ_ACTUATOR, simulated.nu
    )
    np.testing.assert_array_equal(exported.actuator_trntype, simulated.actuator_trntype)
    np.testing.assert_array_equal(exported.actuator_dyntype, simulated.actuator_dyntype)
    np.testing.assert_array_equal(exported.actuator_gaintype, simulated.actuator_gaintype)
    np.testing.assert_array_equal(exported.actuator_biastype, simulated.actuator_biastype)
    np.testing.assert_array_equal(exported.actuator_trnid, simulated.actuator_trnid)
    np.testing.assert_allclose(exported.actuator_ctrlrange, simulated.actuator_ctrlrange, rtol=REL)
    np.testing.assert_allclose(exported.actuator_forcerange, simulated.actuator_forcerange, rtol=REL)
    np.testing.assert_allclose(exported.body_mass, simulated.body_mass, rtol=REL)
    assert exported.ngeom == simulated.ngeom and exported.nsensor == simulated.nsensor


@pytest.mark.parametrize("world", ["flat", "rough"])
def test_exported_mjcf_loads_and_is_the_simulated_robot(tmp_path: Path, world: str) -> None:
    out = tmp_path / "amos2.xml"
    result = export_model(ExportRequest(out=str(out), world=world))
    assert result.textures and all(p.exists() for p in result.textures)
    exported = mujoco.MjModel.from_xml_path(str(out))
    simulated = _simulated(world)
    _assert_same_robot(exported, simulated)
    # the world too: heightfields to the 6 digits the XML prints, textures pixel for pixel
    assert exported.nhfield == simulated.nhfield == (50 if world == "rough" else 0)  # 10 x 5 stone tiles
    np.testing.assert_allclose(exported.hfield_data, simulated.hfield_data, atol=2e-6)
    np.testing.assert_array_equal(exported.tex_data, simulated.tex_data)
    assert exported.vis.map.znear == pytest.approx(simulated.vis.map.znear, rel=REL)


def test_export_is_replaced_but_a_foreign_file_is_not(tmp_path: Path) -> None:
    out = tmp_path / "amos2.xml"
    export_model(ExportRequest(out=str(out)))
    export_model(ExportRequest(out=str(out)))  # our own file: replaced
    foreign = tmp_path / "mine.xml"
    foreign.write_text("<mujoco/>")
    with pytest.raises(ConfigError, match="not an amosctl exported MJCF model"):
        export_model(ExportRequest(out=str(foreign)))
    assert foreign.read_text() == "<mujoco/>"
    assert not list(tmp_path.glob("mine.*.png"))  # refused before any texture was written
    export_model(ExportRequest(out=str(foreign), force=True))
    mujoco.MjModel.from_xml_path(str(foreign))


@pytest.mark.slow
def test_export_model_command_json(tmp_path: Path) -> None:
    done = run_amosctl("export-model", "--world", "loose", "-o", "m.xml", "--json", cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["model"] == "m.xml" and data["actuators"] == 19
    assert "rigid" in done.stderr  # the yielding ground is not in MJCF, and the user is told
    mujoco.MjModel.from_xml_path(str(tmp_path / "m.xml"))
