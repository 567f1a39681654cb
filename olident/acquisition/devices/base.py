"""What the recorder asks of a device: its streams, a loop that emits time-stamped rows until told to stop, and close; and of the one device that drives the joints, the few things the recorder reads about the motion (DriveControl)."""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable, Protocol, runtime_checkable


@dataclass
class DeviceState:
    name: str
    status: str = "starting"
    reason: str | None = None
    rejected: int = 0
    rejected_by: dict = field(default_factory=dict)   # what was dropped, by reason
    last: str = ""
    stats: dict = field(default_factory=dict)


class Device:
    """A device thread: ``loop`` runs until ``stop`` is set, calling ``emit(row)`` per sample.

    ``expected_hz``: the rows per second the device promises (its profile's rate), or None.
    """
    stream: str
    columns: tuple[str, ...]
    expected_hz: float | None = None

    def __init__(self, name: str):
        self.state = DeviceState(name)
        self.emit_to = None    # set by the recorder: emit_to(stream, row) for a device with several streams

    def streams(self) -> list[str]:
        """Every stream this device writes (most devices: one)."""
        return [self.stream]

    def loop(self, stop: threading.Event, clock: Callable[[float], float], emit) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


@runtime_checkable
class DriveControl(Protocol):
    """What the recorder reads of the one device that drives the joints, and nothing more.

    The recorder finds that device with ``isinstance(device, DriveControl)``; it reads these members
    from its own thread while the device's ``loop`` commands the motors, so each is a plain value
    (or a cheap call) that never waits on the drive's thread.

    Attributes
    ----------
    moving : bool
        True from the first command that moves the joints until the plan's last sample went out:
        another device lost meanwhile ends the run (its measurement could not be analysed).
    interrupted : bool
        Set once the drive has stopped: the motion was stopped while the joints moved.
    abort_reason : str or None
        Why the drive ended the run itself (a motor silent or off its command, the motors not
        prepared, the arm moved before the start), or None.
    outcome : dict
        run.json's ``drive`` document (docs/formats.md). The recorder reads two of its keys:
        ``state`` (``"not started"`` until the motors are being prepared, then ``"arming"``,
        ``"driving"``, and at the end ``"completed"``, ``"aborted"`` or ``"not started"``) and
        ``stop_unconfirmed`` (the joints whose stop no motor confirmed).
    """

    moving: bool
    interrupted: bool
    abort_reason: str | None
    outcome: dict

    def needed_until(self) -> float:
        """Until when the recording must run for the driven motion to end [s, recording clock].

        Returns
        -------
        float
            The plan's end as rescheduled at run time (plus a margin) while driving; 0 before the
            motion is scheduled and once the drive has stopped. The recorder runs until the later
            of this and its duration.
        """
        ...
