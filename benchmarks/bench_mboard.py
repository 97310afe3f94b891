"""Benchmark: one MBoard sensor request/reply (and a whole serial step) over a real pty, against the
virtual board running the MuJoCo body in its own process (``amosctl mboard-sim``).

Run: ``python benchmarks/bench_mboard.py [--steps N] [--json]``. Reports, for the plain pty and with the
virtual board's ``--wire-time`` pacing (a pty has no baud rate: bytes arrive at once unless paced):

* request/reply round trip (``driver.read()``): median, p95 and p99, in ms and as a share of the 37.2 ms step;
* a serial step (read + motor frame): without the original's 2 x 10 ms pauses on the plain pty, with
  them under ``--wire-time``;
* the physical floor: 2 + 33 + 34 bytes at 57.6 kb/s, 8N1 (10 bits a byte) = 11.98 ms a step, of which
  the request/reply is 35 bytes = 6.08 ms; with the original pauses a step needs 31.98 ms of its 37.2 ms.

The board answers a request only after it has simulated the previous motor frame (one MuJoCo control
step, ~0.4 ms), so the round trip includes that step, as it would include the real board's latency.
Also times the pure codec (encode a motor frame, decode a reply) in microseconds, and (``--run-seconds``)
runs ``amosctl run --driver mboard`` against the wire-paced virtual board to report the real-time loop's
period: whether the original protocol timing (wire time + 2 x 10 ms pauses) fits the 37.2 ms step.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import time
import timeit

import _report
import numpy as np

from amosctl.drivers.base import DriverFault
from amosctl.drivers.mboard import MBoardCodec, MBoardDriver, load_mboard_config
from amosctl.drivers.mboard.protocol import MOTOR_FRAME_LEN, REPLY_LEN
from amosctl.drivers.mboard.protocol import REQUEST as REQUEST_BYTES
from amosctl.drivers.mboard.virtual import BITS_PER_BYTE
from amosctl.robot import DEFAULT_STEP_S, TC, MotorCommand

BAUD = load_mboard_config().baud  # 57600, the wiring's line speed
REQUEST, REPLY, MOTOR = len(REQUEST_BYTES), REPLY_LEN, MOTOR_FRAME_LEN  # 2, 33, 34 bytes


def wire_ms(n_bytes: int) -> float:
    return n_bytes * BITS_PER_BYTE / BAUD * 1000.0


def measure(steps: int, wire_time: bool) -> dict[str, float]:
    """Time ``steps`` serial steps. With ``wire_time`` the original 2 x 10 ms pauses around the motor
    frame are kept (as on the real line, where they let the 34 bytes drain before the next request);
    without it they are off, so only the pty and the two processes are timed."""
    args = [sys.executable, "-m", "amosctl", "mboard-sim", "--json"] + (["--wire-time"] if wire_time else [])
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        match = re.search(r"/dev/pts/\d+", proc.stdout.readline())
        if not match:
            raise SystemExit(f"mboard-sim did not start: {proc.stderr.read() if proc.stderr else ''}")
        pauses = {} if wire_time else {"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0}
        config = load_mboard_config(pauses)
        rtt, step = [], []
        faults = 0
        with MBoardDriver(config, port=match.group(0)) as driver:
            driver.open()
            driver.start()
            for k in range(steps + 50):
                t0 = time.perf_counter()
                try:
                    driver.read()
                except DriverFault:
                    faults += 1
                t1 = time.perf_counter()
                values = np.zeros(19)
                values[TC] = 0.3 * np.sin(2 * np.pi * k / 27)
                driver.write(MotorCommand(values))
                t2 = time.perf_counter()
                if k >= 50:  # warm-up skipped
                    rtt.append((t1 - t0) * 1000.0)
                    step.append((t2 - t0) * 1000.0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    step_ms = DEFAULT_STEP_S * 1000.0
    p_rtt, p_step = _report.percentiles(rtt), _report.percentiles(step)
    return {
        **{f"rtt_{key}_ms": value for key, value in p_rtt.items()},
        "rtt_share_of_step": p_rtt["median"] / step_ms,
        **{f"step_{key}_ms": value for key, value in p_step.items()},
        "faults": faults,
    }


def run_loop(seconds: float) -> dict[str, float]:
    """The runtime's own loop statistics for a real-time run over the wire-paced virtual board."""
    import tempfile
    from pathlib import Path

    board = subprocess.Popen(
        [sys.executable, "-m", "amosctl", "mboard-sim", "--json", "--wire-time"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert board.stdout is not None
        match = re.search(r"/dev/pts/\d+", board.stdout.readline())
        if not match:
            raise SystemExit("mboard-sim did not start")
        with tempfile.TemporaryDirectory() as tmp:
            summary = Path(tmp) / "summary.json"
            cmd = [sys.executable, "-m", "amosctl", "run", "--driver", "mboard", "--port", match.group(0)]
            cmd += ["--calibration", "", "--duration", str(seconds), "--log", str(Path(tmp) / "run.mcap")]
            cmd += ["--summary-json", str(summary)]
            subprocess.run(cmd, check=True, capture_output=True, timeout=seconds * 3 + 60)
            data = json.loads(summary.read_text())
    finally:
        board.send_signal(signal.SIGINT)
        board.wait(timeout=20)
    loop = data["loop"]
    return {
        "seconds": seconds,
        "steps": data["steps"],
        "faults": data["faults"],
        "period_median_ms": loop["period_median_ms"],
        "period_p99_ms": loop["period_p99_ms"],
        "period_max_ms": loop["period_max_ms"],
        "overruns": loop["overruns"],
    }


def codec_us() -> dict[str, float]:
    codec = MBoardCodec(load_mboard_config())
    values = np.linspace(-1, 1, 19)
    reply = bytes(range(1, 33)) + b"\x00"
    n = 5000
    enc = min(timeit.repeat(lambda: codec.encode_motors(values), number=n, repeat=5)) / n * 1e6
    dec = min(timeit.repeat(lambda: codec.decode_reply(reply), number=n, repeat=5)) / n * 1e6
    return {"encode_motor_frame_us": enc, "decode_reply_us": dec}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--run-seconds", type=float, default=10.0, help="0 skips the amosctl run part")
    a = parser.parse_args()
    floor = {
        "wire_request_reply_ms": wire_ms(REQUEST + REPLY),
        "wire_step_ms": wire_ms(REQUEST + REPLY + MOTOR),
        "wire_step_share": wire_ms(REQUEST + REPLY + MOTOR) / (DEFAULT_STEP_S * 1000.0),
        "wire_step_with_original_pauses_ms": wire_ms(REQUEST + REPLY + MOTOR) + 20.0,
    }
    load_before = _report.load_average()
    result = {
        "load_avg_at_start": load_before,
        "steps": a.steps,
        "floor": floor,
        "pty": measure(a.steps, wire_time=False),
        "pty_wire_time": measure(a.steps, wire_time=True),
        "codec": codec_us(),
    }
    if a.run_seconds > 0:
        result["run_wire_time"] = run_loop(a.run_seconds)
    result["load_avg"] = _report.load_average()
    if a.json:
        print(json.dumps(result, indent=2))
        return
    print(_report.load_line(load_before))
    print(f"step budget {DEFAULT_STEP_S * 1000:.1f} ms; {a.steps} steps each")
    print(
        f"physical floor at {BAUD} b/s 8N1: request+reply {floor['wire_request_reply_ms']:.2f} ms, "
        f"whole step {floor['wire_step_ms']:.2f} ms ({floor['wire_step_share']:.0%} of the step), "
        f"{floor['wire_step_with_original_pauses_ms']:.2f} ms with the original 2 x 10 ms pauses"
    )
    for name in ("pty", "pty_wire_time"):
        r = result[name]
        rtt = {key: r[f"rtt_{key}_ms"] for key in _report.PERCENTILES}
        step = {key: r[f"step_{key}_ms"] for key in _report.PERCENTILES}
        print(
            f"{name:14s} round trip {_report.percentiles_text(rtt, 'ms', 3)} "
            f"({r['rtt_share_of_step']:.1%} of the step); "
            f"read+write {_report.percentiles_text(step, 'ms', 3)}; faults {r['faults']}"
        )
    c = result["codec"]
    enc, dec = c["encode_motor_frame_us"], c["decode_reply_us"]
    print(f"codec: encode motor frame {enc:.1f} us, decode reply {dec:.1f} us")
    if "run_wire_time" in result:
        r = result["run_wire_time"]
        print(
            f"amosctl run over the wire-paced board ({r['seconds']:.0f} s, {r['steps']} steps): loop period "
            f"median {r['period_median_ms']:.2f} ms, p99 {r['period_p99_ms']:.2f} ms, max "
            f"{r['period_max_ms']:.2f} ms, overruns {r['overruns']}, faults {r['faults']}"
        )


if __name__ == "__main__":
    main()
