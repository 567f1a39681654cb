"""What the recorder asks of a device: its streams, a loop that emits time-stamped rows until told to stop, and close; and of the one device that drives the joints, the few things the recorder reads about the motion (DriveControl)."""
from __future__ import annotations
import threading
from dataclasses import dataclass, field
from typing import Callable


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
