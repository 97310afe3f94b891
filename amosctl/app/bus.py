"""The servo-bus use cases: the bus driver of a body, the virtual bus, bus-scan and calibrate-joints.

* :func:`make_bus_driver` - ``run --driver dynamixel|feetech``: the body file's ``[bus]`` section, its
  joint map and (``sensors.foot_contact = "load"``) the load-contact estimator.
* :func:`serve_virtual_bus` - ``bus-sim``: :class:`~amosctl.drivers.bus.VirtualServoBus` answering the real
  byte protocol from the simulated body until told to stop.
* :func:`scan_bus` - ``bus-scan``: ping every ID, read model, firmware and voltage of each servo found.
* :func:`calibrate_joints` - ``calibrate-joints``: each joint is moved slowly to its two servo limits on
  the user's command and the ticks there give its ``zero_tick`` and ``direction``
  (docs/buses.md#calibrating-the-joints); the body file's ``[bus]`` section is rewritten through the
  output guard. The questions are a callback (the command prompts; a test scripts the answers): nothing
  here prompts or prints.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from amosctl.errors import AmosError, ConfigError
from amosctl.robot import DEFAULT_STEP_S

if TYPE_CHECKING:
    from amosctl.app.callbacks import ProgressFn
    from amosctl.body import Body, BusSpec
    from amosctl.drivers.bus.driver import BusDriver
    from amosctl.drivers.bus.links import BusLink
    from amosctl.drivers.mboard import FaultPlan
    from amosctl.profile import Profile

PROTOCOL_MODELS = {"dynamixel1": "AX-12A", "dynamixel2": "XL430-W250", "feetech": "STS3215"}
"""The servo model a virtual bus of a protocol emulates when the body's own model speaks another."""

JOG_STALL_DEG = 10.0
"""calibrate-joints stops a jog when the joint lags its goal by more than this (deg): it met its stop."""

SCAN_TIMEOUT_MS = 5.0
"""bus-scan's wait for each ID's answer (ms): an absent ID costs this, so 253 IDs take ~1.3 s."""


def bus_body(body: Body | str | None, profile: Profile | None = None) -> tuple[Body, BusSpec]:
    """The body (given, else the profile's ``[run] body``, else the default) and its ``[bus]``."""
    from amosctl.body import DEFAULT_BODY, load_body

    if body is None or isinstance(body, str):
        run_body = getattr(profile.run, "body", None) if profile is not None else None
        body = load_body(body or run_body or DEFAULT_BODY)
    if body.bus is None:
        raise ConfigError(
            f"body {body.name!r} has no [bus] section: a servo-bus driver needs one (docs/buses.md)",
            field="--body",
            allowed="a body file with a [bus] section, e.g. phantomx",
        )
    return body, body.bus


def respec(spec: BusSpec, protocol: str) -> BusSpec:
    """``spec`` on ``protocol``: the same IDs and directions on that protocol's model, each zero tick moved
    to the same angle in the new model's ticks (the spec itself when it already speaks ``protocol``)."""
    from amosctl.body import BusSpec
    from amosctl.drivers.bus.models import servo_model

    if spec.protocol == protocol:
        return spec
    old, new = servo_model(spec.servo_model), servo_model(PROTOCOL_MODELS[protocol])
    servos = {}
    for name, entry in spec.servos.items():
        deg = (entry.zero_tick - old.ticks // 2) / old.ticks_per_deg
        zero = int(round(new.ticks // 2 + deg * new.ticks_per_deg))
        servos[name] = {"id": entry.id, "direction": entry.direction, "zero_tick": zero}
    return BusSpec.model_validate(
        {"protocol": protocol, "baud": spec.baud, "servo_model": new.name, "timeout_ms": spec.timeout_ms,
         "servos": servos}
    )  # fmt: skip


def make_bus_driver(
    kind: str,
    profile: Profile,
    *,
    body: Body | str | None = None,
    port: str | None = None,
    allow_port_url: bool = False,
) -> BusDriver:
    """``--driver dynamixel`` / ``--driver feetech`` for the body's ``[bus]`` (see the module docstring)."""
    from amosctl.drivers.bus import BusDriver

    the_body, spec = bus_body(body, profile)
    if not port:
        raise ConfigError(
            f"the {kind} driver needs a serial port", field="--port", allowed="/dev/ttyUSB0, ..."
        )
    from amosctl.drivers.load_contact import contact_estimator

    contact = contact_estimator(the_body, profile.loop.step_s)
    joints = the_body.joint_map()
    return BusDriver(
        spec, port, deg_per_unit=joints.deg_per_unit, offset_deg=joints.offset_deg, driver=kind,
        step_s=profile.loop.step_s, contact=contact, allow_port_url=allow_port_url,
    )  # fmt: skip


# ----------------------------------------------------------------------------------------- virtual bus


@dataclass(frozen=True, slots=True)
class BusSimRequest:
    """The simulated body behind the virtual bus, the protocol it speaks and the faults to inject."""

    body: str | None = None
    """A body name or file with a ``[bus]`` section; None: the default body (needs one)."""
    protocol: str | None = None
    """dynamixel1, dynamixel2 or feetech; None: the body's own."""
    world: str = "flat"
    faults: FaultPlan | None = None
    truth: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Motor name -> (zero_tick, direction) the emulated hardware really has (default: the body file's)."""
    summary_json: Path | None = None
    force: bool = False


def serve_virtual_bus(
    request: BusSimRequest,
    *,
    should_stop: Callable[[], bool],
    on_ready: Callable[[str, BusSpec], None] | None = None,
) -> dict[str, Any]:
    """Run a virtual servo bus on a pty until ``should_stop()`` or a fault closes it; its summary.

    ``on_ready(pty_path, spec)`` is called once the pty exists. A failed simulated body ends the bus and is
    reported in the summary's ``error``, not raised."""
    from amosctl.app.virtual_device import serve_on_pty
    from amosctl.drivers.bus import VirtualServoBus
    from amosctl.drivers.mboard import FaultPlan
    from amosctl.drivers.sim import SimDriver
    from amosctl.outputs import BOARD_SUMMARY, check_output

    body, spec = bus_body(request.body)
    spec = respec(spec, request.protocol or spec.protocol)
    if request.summary_json is not None:
        check_output(request.summary_json, BOARD_SUMMARY, force=request.force, option="--summary-json")
    faults = request.faults or FaultPlan()
    joints = body.joint_map()
    sim = SimDriver(world=request.world, seed=faults.seed, body=body)
    bus = VirtualServoBus(
        sim, spec, deg_per_unit=joints.deg_per_unit, offset_deg=joints.offset_deg, faults=faults,
        truth=request.truth, supply_voltage_v=body.servo.supply_voltage_v,
    )  # fmt: skip
    served = serve_on_pty(bus, sim, should_stop, on_ready and (lambda path: on_ready(path, spec)))
    summary = {**served, "world": request.world, "body": body.name}
    if request.summary_json is not None:
        from amosctl.outputs import write_output

        text = json.dumps(summary, indent=2) + "\n"
        write_output(request.summary_json, text.encode(), BOARD_SUMMARY, force=request.force,
                     option="--summary-json", make_parents=False)  # fmt: skip
    return summary


# ----------------------------------------------------------------------------------------- bus scan


@dataclass(frozen=True, slots=True)
class ScanRequest:
    """What ``bus-scan`` pings."""

    port: str
    """Serial device of the bus adapter."""
    protocol: Literal["dynamixel1", "dynamixel2", "feetech"] = "dynamixel1"
    """The bus's protocol (docs/buses.md#protocols)."""
    baud: int = 1_000_000
    """Line speed (bit/s)."""
    first_id: int = 0
    """Lowest ID pinged."""
    last_id: int = 252
    """Highest ID pinged."""
    timeout_ms: float = SCAN_TIMEOUT_MS
    """How long each ID's answer is waited for (ms)."""
    allow_port_url: bool = False
    """The port may be any pyserial URL, not only a device or loop:// (docs/limits.md#serial-ports)."""


@dataclass(frozen=True, slots=True)
class FoundServo:
    id: int
    model_number: int
    model: str | None
    """The model's name when the table knows its number (then firmware and voltage are read too)."""
    firmware: int | None
    voltage_v: float | None
    compliance_slope: tuple[int, ...] | None = None
    """CW and CCW compliance slope as the servo holds them now (AX series; None: the model has none),
    so a scan shows whether a run's ``[bus] compliance_slope`` has been written (docs/buses.md#compliance)."""


def _open(protocol: str, port: str, baud: int, timeout_ms: float, allow_url: bool) -> BusLink:
    from amosctl.drivers.base import DriverError
    from amosctl.drivers.bus.links import BusError, open_link
    from amosctl.drivers.mboard.wiring import check_port

    check_port(port, allow_url, "--port")
    try:
        return open_link(protocol, port, baud, timeout_ms)  # type: ignore[arg-type]
    except BusError as exc:
        raise DriverError(f"cannot open the servo bus on {port}: {exc.detail}") from None


def scan_bus(request: ScanRequest, on_progress: ProgressFn | None = None) -> list[FoundServo]:
    """Ping every ID of the range; for each servo that answers, its model, firmware and voltage.

    ``on_progress("scanning ids", done, total)`` after each ID. An ID that answers garbage is absent."""
    from amosctl.drivers.bus.links import BusError
    from amosctl.drivers.bus.models import model_by_number

    if not 0 <= request.first_id <= request.last_id <= 252:
        raise ConfigError("bad ID range", field="--ids", allowed="0 <= first <= last <= 252")
    link = _open(request.protocol, request.port, request.baud, request.timeout_ms, request.allow_port_url)
    found: list[FoundServo] = []
    ids = range(request.first_id, request.last_id + 1)
    try:
        for k, sid in enumerate(ids):
            try:
                number = link.ping(sid)
            except BusError:
                number = None
            if number is not None:
                model = model_by_number(request.protocol, number)
                firmware = voltage = slope = None
                if model is not None:
                    try:
                        firmware = link.read(sid, model.firmware_addr, 1)[0]
                        raw = link.read(sid, model.present_voltage_addr, model.voltage_bytes)
                        voltage = model.unword(raw) / 10.0
                        if model.compliance_slope_addrs:
                            slope = tuple(link.read(sid, a, 1)[0] for a in model.compliance_slope_addrs)
                    except BusError:
                        pass
                name = model.name if model else None
                found.append(FoundServo(sid, number, name, firmware, voltage, slope))
            if on_progress is not None:
                on_progress("scanning ids", k + 1, len(ids))
    finally:
        link.close()
    return found


def scan_json(found: list[FoundServo]) -> list[dict[str, Any]]:
    return [asdict(f) for f in found]


# ----------------------------------------------------------------------------------- calibrate joints

Target = Literal["minus", "plus"]


@dataclass(frozen=True, slots=True)
class JointPrompt:
    """What the user is asked: move ``motor`` to its ``target`` servo limit (m = -1 or +1, ``deg``)."""

    motor: str
    label: str
    """The paper's name: ``R1.TC``."""
    target: Target
    deg: float
    present_tick: int
    expected_tick: int
    """Where the body file's current calibration puts that limit (ticks)."""


@dataclass(frozen=True, slots=True)
class Jog:
    """Move the joint by ``ticks`` (slowly), then ask again."""

    ticks: int


@dataclass(frozen=True, slots=True)
class Record:
    """The joint is at the limit: record its present tick."""


@dataclass(frozen=True, slots=True)
class Skip:
    """Keep this joint's entry as it is."""


Reply = Jog | Record | Skip
AskFn = Callable[[JointPrompt], Reply]


@dataclass(frozen=True, slots=True)
class CalibrateJointsRequest:
    port: str
    body: str
    """The body file (a name or a path) whose ``[bus]`` section is calibrated."""
    out: Path | None = None
    """Where to write the calibrated body file; None: over the body file itself (needs ``force`` the first
    time: amosctl did not write it)."""
    motors: tuple[str, ...] = ()
    """Motor names to calibrate (TR0, R1.TC ...); empty: every motor on the bus."""
    speed_deg_s: float = 30.0
    """How fast a jog moves the joint (deg/s)."""
    pace: bool = True
    """Wait a control step between a jog's goal updates (a real robot; a virtual bus need not wait)."""
    step_s: float = DEFAULT_STEP_S
    force: bool = False
    allow_port_url: bool = False


@dataclass(frozen=True, slots=True)
class JointCalibration:
    """One joint's calibration, from the ticks at its two servo-range ends."""

    motor: str
    """Motor name in the 19-motor order (TR0 ...)."""
    id: int
    """Its servo's bus ID."""
    minus_tick: int
    """Raw position at the joint's m = -1 end (ticks)."""
    plus_tick: int
    """Raw position at the joint's m = +1 end (ticks)."""
    direction: int
    """+1 when ticks grow with the controller's + sense, else -1."""
    zero_tick: int
    """Raw position at joint angle 0 deg (ticks)."""
    mismatch_deg: float
    """How far apart the zero ticks from the two limits are (deg): large = a limit was not reached."""


@dataclass(frozen=True, slots=True)
class CalibrateJointsResult:
    path: Path
    joints: tuple[JointCalibration, ...]
    spec: BusSpec

    def as_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "joints": [asdict(j) for j in self.joints]}


def _jog_to(
    link: BusLink, spec: BusSpec, goals: dict[int, bytes], sid: int, target: int, request: Any
) -> None:
    """Move servo ``sid`` to tick ``target`` in steps of ``speed_deg_s`` x ``step_s``: one sync write of every
    goal per step (the others holding theirs), then a read of the servo's present position. The jog stops
    early when the joint lags its goal by more than :data:`JOG_STALL_DEG` (a mechanical stop, an obstacle)."""
    from amosctl.drivers.bus.models import servo_model

    model = servo_model(spec.servo_model)
    n = model.position_bytes
    now = model.unword(goals[sid])
    per_step = max(1, int(request.speed_deg_s * request.step_s * model.ticks_per_deg))
    target = max(0, min(model.max_tick, target))
    while now != target:
        now += max(-per_step, min(per_step, target - now))
        goals[sid] = model.word(now, n)
        link.sync_write(model.goal_position_addr, n, goals)
        if request.pace:
            time.sleep(request.step_s)
        present = model.unword(link.read(sid, model.present_position_addr, n), signed=n == 4)
        if abs(present - now) > JOG_STALL_DEG * model.ticks_per_deg:
            goals[sid] = model.word(present, n)  # hold where it stopped
            link.sync_write(model.goal_position_addr, n, goals)
            return


def calibrate_joints(request: CalibrateJointsRequest, ask: AskFn) -> CalibrateJointsResult:
    """Calibrate the joints (see the module docstring) and write the body file; the result."""
    from amosctl.body import resolve_body
    from amosctl.drivers.bus.links import BusError
    from amosctl.drivers.bus.models import servo_model
    from amosctl.robot import JOINT_TYPES, LEG_NAMES, MOTOR_NAMES, N_LEGS, parse_joint

    path = resolve_body(request.body)
    body, spec = bus_body(str(path))
    out = request.out or path
    _check_body_output(out, request.force)
    model = servo_model(spec.servo_model, spec.protocol)
    joints = body.joint_map()
    wanted = [MOTOR_NAMES[parse_joint(m)] for m in request.motors] or [
        MOTOR_NAMES[i] for i in spec.motor_indices()
    ]
    missing = [m for m in wanted if m not in spec.servos]
    if missing:
        raise ConfigError(
            f"not on the bus: {', '.join(missing)}", field="--motor", allowed=", ".join(spec.servos)
        )
    link = _open(spec.protocol, request.port, spec.baud, spec.timeout_ms, request.allow_port_url)
    n = model.position_bytes
    results: list[JointCalibration] = []
    try:
        ids = spec.ids()
        start, length = model.block
        present = link.read_block(ids, start, length)
        goals = {sid: present[sid][model.present_position_addr - start :][:n] for sid in ids}
        for sid in ids:
            link.write(sid, model.torque_enable_addr, b"\x01")
        for name in wanted:
            entry, motor = spec.servos[name], MOTOR_NAMES.index(name)
            leg, joint = motor % N_LEGS, JOINT_TYPES[motor // N_LEGS] if motor < 18 else "BJ"
            label = f"{LEG_NAMES[leg]}.{joint}" if motor < 18 else "BJ"
            ticks: dict[str, int] = {}
            for target, m in (("minus", -1.0), ("plus", 1.0)):
                deg = float(joints.offset_deg[motor] + m * joints.deg_per_unit[motor])
                expected = int(round(entry.zero_tick + entry.direction * deg * model.ticks_per_deg))
                while True:
                    tick = model.unword(link.read(entry.id, model.present_position_addr, n), signed=n == 4)
                    reply = ask(JointPrompt(name, label, target, deg, tick, expected))  # type: ignore[arg-type]
                    if isinstance(reply, Jog):
                        _jog_to(
                            link, spec, goals, entry.id, model.unword(goals[entry.id]) + reply.ticks, request
                        )
                        continue
                    break
                if isinstance(reply, Skip):
                    break
                ticks[target] = tick
            zero, direction = entry.zero_tick, int(entry.direction)
            if len(ticks) == 2:
                results.append(_solve(name, entry.id, ticks, joints, motor, model))
                zero, direction = results[-1].zero_tick, results[-1].direction
            middle = zero + direction * float(joints.offset_deg[motor]) * model.ticks_per_deg
            _jog_to(link, spec, goals, entry.id, int(round(middle)), request)  # back to m = 0
    except BusError as exc:
        raise AmosError(
            f"calibrate-joints on {request.port}: servo id {exc.servo_id}: {exc.detail}"
        ) from None
    finally:
        link.close()
    new_spec = _updated(spec, results)
    _write_body(path, out, new_spec, request.force)
    return CalibrateJointsResult(out, tuple(results), new_spec)


def _solve(
    name: str, sid: int, ticks: dict[str, int], joints: Any, motor: int, model: Any
) -> JointCalibration:
    """Direction from the order of the two limits, zero tick from each limit's angle, averaged."""
    lo = float(joints.offset_deg[motor] - joints.deg_per_unit[motor])
    hi = float(joints.offset_deg[motor] + joints.deg_per_unit[motor])
    direction = 1 if ticks["plus"] >= ticks["minus"] else -1
    tpd = model.ticks_per_deg
    z_minus = ticks["minus"] - direction * lo * tpd
    z_plus = ticks["plus"] - direction * hi * tpd
    zero = int(round((z_minus + z_plus) / 2))
    zero = max(0, min(model.max_tick, zero))
    return JointCalibration(
        name, sid, ticks["minus"], ticks["plus"], direction, zero, abs(z_plus - z_minus) / tpd
    )


def _updated(spec: BusSpec, results: list[JointCalibration]) -> BusSpec:
    servos = {name: e.model_dump() for name, e in spec.servos.items()}
    for r in results:
        servos[r.motor].update(direction=r.direction, zero_tick=r.zero_tick)
    return spec.model_copy(update={"servos": {n: type(spec.servos[n])(**v) for n, v in servos.items()}})


def _check_body_output(out: Path, force: bool) -> None:
    from amosctl.outputs import CALIBRATED_BODY, check_output

    check_output(out, CALIBRATED_BODY, force=force, option="--out")


def bus_section(spec: BusSpec) -> str:
    """The ``[bus]`` section of ``spec`` as TOML, servos one inline table per line in motor order."""
    from amosctl.robot import MOTOR_NAMES

    lines = [
        "[bus]",
        f'protocol = "{spec.protocol}"',
        f"baud = {spec.baud}",
        f'servo_model = "{spec.servo_model}"',
        f"timeout_ms = {spec.timeout_ms:g}",
    ]
    if spec.compliance_slope is not None:
        lines.append(f"compliance_slope = {spec.compliance_slope}")
    lines += ["", "[bus.servos]"]
    for name in MOTOR_NAMES:
        if name in spec.servos:
            e = spec.servos[name]
            lines.append(f"{name} = {{ id = {e.id}, direction = {e.direction}, zero_tick = {e.zero_tick} }}")
    return "\n".join(lines) + "\n"


_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-\"]+)\s*\]?\]\s*(#.*)?$")


def replace_bus_section(text: str, spec: BusSpec) -> str:
    """``text`` with its ``[bus]`` and ``[bus.*]`` tables replaced by :func:`bus_section` at the same
    place (appended when it has none); the rest of the file, comments included, is unchanged."""
    out: list[str] = []
    inside = placed = False
    for line in text.splitlines(keepends=True):
        match = _HEADER.match(line)
        if match:
            table = match.group(1)
            inside = table == "bus" or table.startswith("bus.")
            if inside and not placed:
                out.append(bus_section(spec))
                placed = True
        if not inside:
            out.append(line)
    body = "".join(out)
    if not placed:
        body = body.rstrip("\n") + "\n\n" + bus_section(spec)
    from amosctl.outputs import BODY_HEAD

    if not body.startswith(BODY_HEAD):
        body = f"{BODY_HEAD} ({time.strftime('%Y-%m-%d')})\n" + body
    return body


def _write_body(source: Path, out: Path, spec: BusSpec, force: bool) -> None:
    from amosctl.body import load_body_text
    from amosctl.limits import MAX_CONFIG_BYTES
    from amosctl.outputs import CALIBRATED_BODY, write_output

    with source.open("rb") as fh:
        text = fh.read(MAX_CONFIG_BYTES + 1).decode("utf-8")
    new = replace_bus_section(text, spec)
    load_body_text(new, str(out))  # the file written must load as a body, else nothing is written
    write_output(out, new.encode("utf-8"), CALIBRATED_BODY, force=force, option="--out")
