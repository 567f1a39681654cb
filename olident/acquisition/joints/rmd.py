"""MyActuator RMD motors driven over CAN (Servo Motor Control Protocol V4.2; 0x88 only to V2/V3 motors): arm, command, read, stop and restore, each checked against the motor's echo."""
from __future__ import annotations

import math
import threading
import time

import can

from olident.acquisition.joints.plan import JOINTS, DriveSettings, MotorsLost
from olident.protocols import rmd as can_joints


class RmdJoints:
    """MyActuator RMD motors (protocol V4.2; V2 with ``protocol_version = 2``) on one CAN bus."""

    def __init__(self, bus, motors: dict, settings: DriveSettings, version: int = 4):
        self.bus = bus
        self.ids = {j: int(motors[j]) for j in JOINTS}
        self.s = settings
        self.version = version
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        # joint -> (time, angle °, 0xA4 answered since the last take, 0x92 answered since the last take)
        self.latest: dict = {}
        self.echoes: list = []
        self.sent = 0
        self.cancel = threading.Event()   # set when the run ends: waits for echoes give up at once
        self._resume_pending = version < 4

    def listeners(self) -> list:
        return [self.on_frame]

    def on_frame(self, msg) -> None:
        r = can_joints.decode_reply(msg.arbitration_id, bytes(msg.data), self.version)
        if r is None:
            return
        mid = r[0] if isinstance(r, tuple) else r.motor_id
        joint = next((j for j, i in self.ids.items() if i == mid), None)
        if joint is None:
            return
        now = time.monotonic()
        with self._cond:
            old = self.latest.get(joint, (now, math.nan, False, False))
            if isinstance(r, can_joints.RmdEcho):
                self.echoes.append((joint, r.command, r.value))
            elif isinstance(r, tuple):          # 0x92: 0.01°
                self.latest[joint] = (now, r[1], old[2], True)
            elif r.command == can_joints.CMD_POSITION:
                if self.s.feedback == "reply":
                    self.latest[joint] = (now, r.angle_deg, True, True)
                else:
                    self.latest[joint] = (old[0], old[1], True, old[3])
            self._cond.notify_all()

    def _send(self, arb: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        self.sent += 1

    def read_pose(self, timeout_s: float = 0.3, tries: int = 3) -> dict:
        """Each joint's multi-turn angle (0x92, 0.01°): read requests only, nothing moves."""
        with self._cond:
            self.latest.clear()
        for _ in range(tries):
            for j in JOINTS:
                if j not in self.latest:
                    self._send(*can_joints.request(self.ids[j], can_joints.CMD_MULTITURN))
            deadline = time.monotonic() + timeout_s
            with self._cond:
                while len(self.latest) < len(JOINTS) and time.monotonic() < deadline and not self.cancel.is_set():
                    self._cond.wait(min(0.01, max(deadline - time.monotonic(), 0.0)))
                if len(self.latest) == len(JOINTS):
                    pose = {j: float(self.latest[j][1]) for j in JOINTS}
                    self.latest.clear()
                    return pose
            if self.cancel.is_set():
                break
        silent = [f"{j} (RMD id {self.ids[j]})" for j in JOINTS if j not in self.latest]
        raise MotorsLost(f"no answer to the angle request (0x92) from {', '.join(silent)} in {tries} tries: is the "
                         "motor powered, its ID right and the bus terminated?")

    def _missing(self, cmd: int, joints, value: int | None = None, timeout_s: float = 0.3,
                 cancellable: bool = True) -> list:
        """Those of ``joints`` whose motors did not echo ``cmd`` (with ``value``) within the wait (cut
        short when the run ends, unless ``cancellable`` is false: the checks after the stop)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                got = {j for j, c, v in self.echoes if c == cmd and (value is None or v == value)}
                left = [j for j in joints if j not in got]
                if not left or time.monotonic() >= deadline or (cancellable and self.cancel.is_set()):
                    return left
                self._cond.wait(min(0.01, max(deadline - time.monotonic(), 0.0)))

    def arm(self) -> dict:
        """Before the first command: the motors' own communication-loss stop (0xB3, kept in their ROM).
        Returns what was set, for run.json."""
        out = {}
        if self.version >= 4:
            with self._cond:
                self.echoes.clear()
            for j in JOINTS:
                self._send(*can_joints.command(self.ids[j], can_joints.CMD_COMM_TIMEOUT, self.s.comm_timeout_ms))
            missing = self._missing(can_joints.CMD_COMM_TIMEOUT, JOINTS, self.s.comm_timeout_ms)
            if missing:
                raise MotorsLost(f"{', '.join(missing)} did not confirm the communication-loss time (0xB3)"
                                 + (" before the run ended" if self.cancel.is_set() else "") + "; nothing was moved")
            out["comm_timeout_ms"] = self.s.comm_timeout_ms
        else:
            out["comm_timeout_ms"] = None   # not in the V2 protocol: the motors keep their last command
        return out

    def command(self, targets: dict, speeds: dict) -> None:
        for j in JOINTS:
            self._send(*can_joints.position_command(self.ids[j], targets[j], speeds[j]))
            if self.s.feedback == "multiturn":
                self._send(*can_joints.request(self.ids[j], can_joints.CMD_MULTITURN))
        if self._resume_pending:
            # V2 motors after a 0x81 wait for 0x88; it goes after the first command, which holds the start
            # pose, so that a motor resuming cannot head for an older target
            self._resume_pending = False
            for j in JOINTS:
                self._send(*can_joints.command(self.ids[j], can_joints.CMD_RUN))

    def take(self) -> dict:
        """Each joint's newest (time, angle, answered the last command) and clear the 'answered' marks.
        With ``feedback = "multiturn"`` a command is answered when both its 0xA4 and its 0x92 were."""
        with self._lock:
            out = {}
            for j, (t, a, a4, m92) in list(self.latest.items()):
                out[j] = (t, a, a4 and (m92 or self.s.feedback == "reply"))
                self.latest[j] = (t, a, False, False)
        return out

    def stop(self) -> list:
        """0x81 to every motor, back to back: each holds where it is (V4.2 §2.18). A failure to send to
        one never keeps the stop from the other; each failed send is tried twice more. Returns the
        joints it could not be sent to."""
        with self._cond:
            self.echoes = [e for e in self.echoes if e[1] != can_joints.CMD_STOP]
        left = list(JOINTS)
        self.stop_errors = {}
        for attempt in range(3):
            for j in list(left):
                try:
                    self._send(*can_joints.command(self.ids[j], can_joints.CMD_STOP))
                    left.remove(j)
                except Exception as exc:  # noqa: BLE001 - any failure: try the next motor, then again
                    self.stop_errors[j] = f"{type(exc).__name__}: {exc}"
            if not left:
                break
            time.sleep(0.001)
        return left

    def stop_unconfirmed(self) -> list:
        """The joints whose motors did not echo the stop within 50 ms, after sending it twice more."""
        left = self._missing(can_joints.CMD_STOP, JOINTS, timeout_s=0.05, cancellable=False)
        for _ in range(2):
            if not left:
                break
            for j in left:
                try:
                    self._send(*can_joints.command(self.ids[j], can_joints.CMD_STOP))
                except Exception:  # noqa: BLE001
                    pass
            left = self._missing(can_joints.CMD_STOP, left, timeout_s=0.05, cancellable=False)
        return left

    def finish(self, keep_protection=()) -> dict:
        """After the stop: output off if the profile says so (0x80), and the communication-loss time the
        profile wants left in the motors (0xB3), except on those whose stop was not confirmed: they keep
        the protection they were driven with."""
        out = {"end": self.s.end}
        if self.s.end == "off":
            for j in JOINTS:
                self._send(*can_joints.command(self.ids[j], can_joints.CMD_OFF))
        if self.version >= 4:
            joints = [j for j in JOINTS if j not in keep_protection]
            with self._cond:
                self.echoes = [e for e in self.echoes if e[1] != can_joints.CMD_COMM_TIMEOUT]
            for j in joints:
                self._send(*can_joints.command(self.ids[j], can_joints.CMD_COMM_TIMEOUT, self.s.comm_timeout_after_ms))
            missing = self._missing(can_joints.CMD_COMM_TIMEOUT, joints, self.s.comm_timeout_after_ms, 0.2,
                                    cancellable=False)
            out["comm_timeout_after_ms"] = self.s.comm_timeout_after_ms
            if missing:
                out["not_confirmed"] = missing
            if keep_protection:
                out["protection_kept"] = list(keep_protection)
        return out

    def describe(self, joint: str) -> str:
        return f"{joint} (RMD id {self.ids[joint]})"
