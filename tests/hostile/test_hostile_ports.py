"""Hostile MBoard ports: a profile's (or --port's) pyserial URL must not write files or reach the network
unless the command line says --allow-port-url (docs/limits.md#serial-ports)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
from cli_helpers import run_amosctl

from amosctl.drivers.mboard import MBoardDriver, load_mboard_config
from amosctl.errors import ConfigError

pytestmark = pytest.mark.slow

VICTIM_TEXT = "precious\n"


def _victim(tmp_path: Path) -> Path:
    victim = tmp_path / "victim.txt"
    victim.write_text(VICTIM_TEXT)
    return victim


def _profile_with_port(tmp_path: Path, port: str) -> Path:
    path = tmp_path / "shared.toml"
    path.write_text(f'extends = "flat"\n[mboard]\nport = "{port}"\n')
    return path


@pytest.mark.parametrize(
    "command",
    [
        ("run", "--driver", "mboard", "--duration", "0.1", "--calibration", ""),
        ("mboard-check",),
        ("calibrate-forward-models", "--driver", "mboard", "--out", "{tmp}/c.toml"),
    ],
    ids=["run", "mboard-check", "calibrate"],
)
def test_spy_url_in_a_shared_profile_writes_nothing(tmp_path: Path, command: tuple[str, ...]) -> None:
    victim = _victim(tmp_path)
    profile = _profile_with_port(tmp_path, f"spy://loop://?file={victim}")
    args = [a.format(tmp=tmp_path) for a in command]
    proc = run_amosctl(*args, "--profile", str(profile), cwd=tmp_path, flat_stderr=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "--allow-port-url" in proc.stderr and "Traceback" not in proc.stderr
    assert victim.read_text() == VICTIM_TEXT


def test_socket_url_does_not_connect_without_the_flag(tmp_path: Path) -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        server.settimeout(0.5)
        url = f"socket://127.0.0.1:{server.getsockname()[1]}"
        proc = run_amosctl("mboard-check", "--port", url, cwd=tmp_path, flat_stderr=True, timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert "--port" in proc.stderr and "socket://" in proc.stderr
        with pytest.raises(TimeoutError):
            server.accept()[0].close()


def test_socket_url_connects_with_the_flag(tmp_path: Path) -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        url = f"socket://127.0.0.1:{server.getsockname()[1]}"
        args = ("mboard-check", "--port", url, "--allow-port-url", "--timeout", "0.05")
        proc = run_amosctl(*args, cwd=tmp_path, flat_stderr=True, timeout=60)
        server.settimeout(1.0)
        conn, _ = server.accept()  # it did connect (and got no answer: a silent "board")
        conn.close()
    assert proc.returncode == 1, proc.stderr
    assert "did not answer" in proc.stderr


def test_device_paths_and_loop_are_accepted_by_default() -> None:
    config = load_mboard_config(wiring="amos2-v2")
    MBoardDriver(config, port="loop://")
    MBoardDriver(config, port="/dev/ttyUSB0")
    with pytest.raises(ConfigError, match="allow-port-url"):
        MBoardDriver(config, port="rfc2217://example.org:2217")
    MBoardDriver(config, port="rfc2217://example.org:2217", allow_port_url=True)
