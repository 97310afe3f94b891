"""The driver contract: the one interface every body implements.

A driver turns a body (a simulated robot, the MBoard serial board, a recorded log) into
:class:`~amosctl.robot.SensorReading` values and accepts :class:`~amosctl.robot.MotorCommand` values.
The control loop owns time; a driver never sleeps to pace itself, except where its body's protocol
needs a wait (the MBoard's inter-frame gap).

Lifecycle, in this order::

    open() -> start() -> [read() -> write()]* -> stop() -> close()

``close()`` may be called at any point (also after a failed ``open()``), more than once, and must leave
the body safe: a driver whose body can move must park it (or cut its torque after parking) before
releasing it. A driver is also a context manager that calls ``close()`` on exit.

Errors: every method raises only :class:`DriverError` subclasses, except that ``read()`` of a recording
raises :class:`EndOfStream` when it has no more steps (the normal end of a replay, not a failure).
:class:`DriverFault` is a failed step the loop may tolerate a configured number of times in a row;
:class:`Unsupported` is a request this body cannot do (a usage error, exit code 2); any other DriverError
ends the run as a failure.

Optional capabilities have defaults here, so the loop calls them on every body: :meth:`Driver.ground_truth`
(None), :meth:`Driver.body_state` (None), :meth:`Driver.set_joint_fault` (raises Unsupported) and
:meth:`Driver.diagnostics` (no flags).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np

from amosctl.errors import AmosError
from amosctl.robot import JointFault, MotorCommand, SensorReading


class DriverError(AmosError):
    """A driver failed; the message says which body, what happened, and what to check."""


class DriverFault(DriverError):
    """One step failed (timeout, garbled reply) but the body may recover on the next step."""


class EndOfStream(AmosError):
    """A replay has no more recorded steps. Not a failure (so not a DriverError): the loop ends the run
    normally, without a park (a recording has no legs)."""

    exit_code = 0


class PhysicsDiverged(DriverError):
    """The simulation produced non-finite state; the run cannot continue."""


class Unsupported(DriverError):
    """The body cannot do what was asked (e.g. joint damage on a real robot).

    The request was wrong for this body, not the body broken: exit code 2, as for a usage error.
    """

    exit_code = 2


@dataclass(frozen=True, slots=True)
class DriverInfo:
    """What the loop needs to know about a body."""

    name: str
    """Short name: ``sim``, ``mboard``, ``replay``."""
    step_s: float
    """Control step in seconds of body time (0.0372 s on AMOS II)."""
    realtime: bool
    """True when the body runs in wall time (hardware): the loop must pace steps to ``step_s``."""
    description: str = ""
    """One line for logs and summaries, e.g. the port or the world."""


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """What only a simulator knows: where the body is and whether it fell."""

    position_m: np.ndarray
    """(3,) trunk centre in world coordinates, metres (x forward at start, z up)."""
    yaw_deg: float
    roll_deg: float
    pitch_deg: float
    fell: bool
    """True once the trunk touched the ground or the body flipped."""
    power_w: float
    """Electrical power of all servos right now, watts."""


@dataclass(frozen=True, slots=True)
class BodyShape:
    """One piece of the body's or the world's geometry, fixed to one frame (a link, or ``world``).

    Sizes are full extents, as Foxglove's scene primitives take them: a box's edges, a sphere's diameter
    (x = y = z), a cylinder's or a capsule's diameter (x, y) and the length of its straight part (z, along
    the shape's own z axis). ``mesh`` is a triangle list (``points`` (n, 3) and ``indices``), e.g. a
    heightfield."""

    frame: str
    kind: str
    """``box``, ``sphere``, ``cylinder``, ``capsule`` or ``mesh``."""
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    """In the frame, metres."""
    orientation: tuple[float, float, float, float]
    """In the frame, quaternion x, y, z, w."""
    rgba: tuple[float, float, float, float]
    points: np.ndarray | None = None
    indices: np.ndarray | None = None


@dataclass(frozen=True, slots=True)
class BodyState:
    """What a simulator knows about the whole body at one step: every link's pose, the feet and the
    joints. An MBoard body knows none of it (its joint angles and inclinometer are in the reading)."""

    frames: tuple[str, ...]
    """Link frame names, parents before children; the first is the trunk (its parent is ``world``)."""
    parents: tuple[str, ...]
    translation: np.ndarray
    """(n, 3) each frame's origin in its parent frame, metres."""
    rotation: np.ndarray
    """(n, 4) each frame's orientation in its parent frame, quaternion x, y, z, w."""
    trunk_position: np.ndarray
    """(3,) trunk frame origin in world coordinates."""
    trunk_orientation: np.ndarray
    """(4,) trunk orientation in world coordinates, x, y, z, w."""
    foot_position: np.ndarray
    """(6, 3) foot centres in world coordinates, legs R1..L3."""
    foot_force_n: np.ndarray
    """(6,) normal force on each foot, newtons (rigid contact plus a yielding ground's)."""
    joint_angles_rad: np.ndarray
    """(19,) joint angles in motor order, radians."""
    geometry: tuple[BodyShape, ...] = ()
    """The body's and the world's shapes; static, the same tuple every step."""


class Driver(abc.ABC):
    """A body behind the one contract. See the module docstring for the lifecycle and the errors."""

    @property
    @abc.abstractmethod
    def info(self) -> DriverInfo:
        """Static facts about the body; available before :meth:`open`."""

    @abc.abstractmethod
    def open(self) -> None:
        """Acquire resources (port, model, file). Raises DriverError if the body cannot be reached."""

    @abc.abstractmethod
    def start(self) -> None:
        """Bring the body to its initial pose and make it ready for :meth:`read`."""

    @abc.abstractmethod
    def read(self) -> SensorReading:
        """Return this step's sensors. Missing values are NaN, never invented.

        Raises DriverFault for a failed step, EndOfStream when a replay is exhausted.
        """

    @abc.abstractmethod
    def write(self, command: MotorCommand) -> None:
        """Send the 19 motor values for this step. A simulator advances its physics by one step here.

        Values are already finite and inside [-1, 1]; a driver clips again at its own edge anyway.
        """

    @abc.abstractmethod
    def stop(self) -> None:
        """End motion: the loop has parked the legs; the driver holds them (or cuts torque safely)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release everything. Idempotent, never raises for an already closed body, parks if needed."""

    def ground_truth(self) -> GroundTruth | None:
        """The body's true pose and power, where the body knows it (simulator); else None."""
        return None

    def body_state(self) -> BodyState | None:
        """Every link's pose, the feet and the joints, where the body knows them (simulator); else None."""
        return None

    def set_joint_fault(self, motor: int, fault: JointFault) -> None:
        """Damage (or repair) one joint at run time. Raises Unsupported where the body cannot."""
        raise Unsupported(f"the {self.info.name} driver cannot simulate joint damage")

    def diagnostics(self) -> dict[str, Any]:
        """Counters and health flags of the body, for the log and ``amosctl mboard``; available after
        :meth:`open`.

        Always has ``flags``: a channel name (``foot_contact.R1``) mapped to why it is suspect
        (``out_of_range``, ``stuck``); empty while every channel is healthy, and on bodies that cannot tell.
        The loop logs a ``driver_flags`` event whenever the flags change. Other keys are the body's own.
        """
        return {"flags": {}}

    def __enter__(self) -> Driver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
