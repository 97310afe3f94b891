"""Hostile worlds: huge rough patches and non-finite numbers are ConfigErrors (exit 2) naming the key,
before MuJoCo allocates or integrates anything (docs/limits.md#worlds)."""

from __future__ import annotations

import resource
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import run_amosctl
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.drivers.sim.world import World, heightfield_cells, load_world
from amosctl.errors import ConfigError
from amosctl.limits import MAX_HEIGHTFIELD_CELLS, MAX_WORLD_EXTENT_M
from amosctl.tomlconfig import validate

HUGE_ROUGH = '[[patches]]\nterrain = "rough"\nx = [-150.0, 150.0]\ny = [-150.0, 150.0]\n'


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "hostile-world.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_300_m_rough_patch_is_refused_without_allocating(tmp_path: Path) -> None:
    path = _write(tmp_path, HUGE_ROUGH)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    proc = run_amosctl("sim-check", "--world", str(path), "--seconds", "0.1", flat_stderr=True, timeout=60,
                       preexec_fn=limit)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "heightfield cells" in proc.stderr and str(MAX_HEIGHTFIELD_CELLS) in proc.stderr
    assert "hostile-world.toml" in proc.stderr and "Traceback" not in proc.stderr


def test_cell_count_refusal_names_the_patch(tmp_path: Path) -> None:
    flat = '[[patches]]\nterrain = "hard"\nx = [-1.0, 1.0]\n'
    with pytest.raises(ConfigError, match=r"patches\.1") as info:
        load_world(_write(tmp_path, flat + HUGE_ROUGH))
    assert info.value.file is not None and info.value.file.endswith("hostile-world.toml")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('[[patches]]\nterrain = "hard"\nx = [-1.0, inf]\n', "patches.0.x.1"),
        ('[[patches]]\nterrain = "hard"\nx = [nan, 3.0]\n', "patches.0.x.0"),
        (
            '[[patches]]\nterrain = "hard"\nx = [-1.0, 3.0]\n[[objects]]\ncenter = [1.0, nan, 0.0]\n'
            "size = [0.1, 0.1, 0.1]\n",
            "objects.0.center.1",
        ),
        (
            '[[patches]]\nterrain = "hard"\nx = [-1.0, 3.0]\n[[lights]]\nposition = [inf, 0.0, 1.0]\n',
            "lights.0.position.0",
        ),
        ('[[patches]]\nterrain = "hard"\nx = [-1.0, 1e9]\n', "patches.0.x.1"),
    ],
    ids=["inf", "nan", "object-nan", "light-inf", "far"],
)
def test_non_finite_or_far_numbers_name_the_key(tmp_path: Path, text: str, key: str) -> None:
    path = _write(tmp_path, text)
    proc = run_amosctl("sim-check", "--world", str(path), "--seconds", "0.1", flat_stderr=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert key in proc.stderr and "diverged" not in proc.stderr


_numbers = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(10**12), 10**12)


@settings(max_examples=200, deadline=None)
@given(x0=_numbers, x1=_numbers, y0=_numbers, y1=_numbers, rough=st.booleans())
def test_any_patch_numbers_are_valid_or_a_config_error(x0: float, x1: float, y0: float, y1: float,
                                                       rough: bool) -> None:  # fmt: skip
    data = {"patches": [{"terrain": "rough" if rough else "hard", "x": [x0, x1], "y": [y0, y1]}]}
    try:
        world = validate(World, data, file="w.toml")
    except ConfigError as exc:
        assert exc.file == "w.toml"
        return
    for lo, hi in (world.patches[0].x, world.patches[0].y):
        assert -MAX_WORLD_EXTENT_M <= lo < hi <= MAX_WORLD_EXTENT_M
    assert heightfield_cells(world) <= MAX_HEIGHTFIELD_CELLS


def test_shipped_worlds_are_well_inside_the_bounds() -> None:
    from amosctl.drivers.sim.world import list_worlds

    for name in list_worlds():
        assert heightfield_cells(load_world(name)) < MAX_HEIGHTFIELD_CELLS / 20, name


@pytest.mark.slow
def test_largest_allowed_rough_world_builds_in_bounded_memory(tmp_path: Path) -> None:
    """Just under the cap still builds: the bound is not only a refusal."""
    side = 20.0  # 20 m x 20 m at the shipped rough grain: about 1.4 million cells
    path = _write(tmp_path, f'[[patches]]\nterrain = "rough"\nx = [-{side / 2}, {side / 2}]\n'
                            f"y = [-{side / 2}, {side / 2}]\n")  # fmt: skip
    cells = heightfield_cells(load_world(path))
    assert cells <= MAX_HEIGHTFIELD_CELLS
    script = (
        "import sys\nfrom amosctl.drivers.sim import SimDriver\n"
        "d = SimDriver(world=sys.argv[1]); d.open(); d.close()\n"
        # VmHWM, this program's own peak (ru_maxrss carries a large parent's peak across exec)
        "print(next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:')))\n"
    )
    argv = [sys.executable, "-c", script, str(path)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.split()[-1]) < 1_500_000
