"""Driving the joints along a plan over CAN while recording, safely (docs/driving.md).

The order of the safety checks is the point of this module:

1. the profile's ``[joints.limits]`` (range, speed, acceleration per joint) and ``[joints.drive]``
   settings are read and checked for sense (``DriveSettings.from_profile``);
2. the plan is checked against them before any device is opened (``check_plan``): the commands as
   they will be sent, at the command rate, starting and ending at rest; the first offending sample
   is named;
3. the start pose the motors report is checked and the slow ramp from it to the plan's first sample
   is planned (``Schedule``); only then does anyone get asked to confirm;
4. while moving, every command period checks each motor's reply: a motor that stops answering or
   that falls behind its command by more than ``tracking_limit_deg`` aborts the run, as do Ctrl-C,
   SIGTERM, another device lost or the recording failing; the abort sends stop to every motor at
   once, in the same thread that sends the commands, without waiting for the next period.

The protocols (``RmdJoints`` here, ``Cia402Joints`` in cia402.py) only turn "go to these angles",
"stop" and "which angle are you at" into frames; the device (``JointsDrive``) owns the clock.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from ..errors import ProfileError, RecordError
from . import can_joints
from .recorder import JointsCan, StorageError, WriterThread   # the recorder never imports this module

JOINTS = ("theta2", "theta3")
LEAD_S = 0.1   # from the drive's first command (the start pose, held) to the ramp's start
MAX_COMMANDS = 1e8   # 55 h at 500 Hz: longer plans are typos (a t_s in ms read as s), and the check's arrays


class PlanRefused(RecordError):
    """The plan (or the ramp from the start pose) breaks a limit of the profile; nothing has moved."""


@dataclass(frozen=True)
class JointLimit:
    min_deg: float
    max_deg: float
    max_speed_dps: float
    max_accel_dps2: float


@dataclass(frozen=True)
class DriveSettings:
    """``[joints.drive]`` and ``[joints.limits]`` of a rig profile, checked."""
    rate_hz: float
    limits: dict
    ramp_speed_dps: float = 5.0
    settle_s: float = 0.5
    tracking_limit_deg: float = 3.0
    comm_timeout_ms: int = 100
    comm_timeout_after_ms: int = 0
    lost_after_periods: int = 5
    end: str = "hold"
    protocol: str = "rmd"
    feedback: str = "reply"
    resolution_deg: float = 1.0      # of the measured angle the safety checks see
    protocol_version: int = 4

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @classmethod
    def from_profile(cls, joints: dict, source: str = "the rig profile") -> "DriveSettings":
        """Read and cross-check the drive settings (the schema has already checked types and ranges)."""
        if not joints:
            raise ProfileError(f"{source}: no [joints] table: nothing to drive")
        lim = joints.get("limits")
        if not lim:
            raise ProfileError(f"{source}: driving needs [joints.limits.theta2] and [joints.limits.theta3] "
                               "(min_deg, max_deg, max_speed_dps, max_accel_dps2): olident never moves a joint "
                               "without them")
        limits = {j: JointLimit(**lim[j]) for j in JOINTS}
        d = dict(joints.get("drive") or {})
        protocol = joints.get("protocol", "rmd")
        version = int(joints.get("protocol_version", 4))
        feedback = joints.get("feedback", "reply")
        if protocol == "canopen":
            res = 360.0 / int(joints.get("counts_per_rev", 4096))
        elif feedback == "reply":
            if version < 4:
                raise ProfileError(f"{source}: [joints] protocol_version = 2 replies to 0xA4 with a single-turn "
                                   "encoder count, not an angle: set feedback = \"multiturn\"")
            res = 1.0     # V4.2 §2.21.3: the reply's angle is int16 in whole degrees
        else:
            res = 0.01    # 0x92: int32 of 0.01°
        s = cls(rate_hz=float(d.get("rate_hz", 200.0)), limits=limits, protocol=protocol, feedback=feedback,
                resolution_deg=res, protocol_version=version, **{k: d[k] for k in ("ramp_speed_dps", "settle_s", "tracking_limit_deg",
                                                         "comm_timeout_ms", "comm_timeout_after_ms",
                                                         "lost_after_periods", "end") if k in d})
        ids = {j: int(joints.get("motors", {}).get(j, 0)) for j in JOINTS}
        most = 127 if protocol == "canopen" else 32   # CANopen node IDs; RMD: 0x140 + 1…32 (V4.2 §1.1)
        if ids["theta2"] == ids["theta3"]:
            raise ProfileError(f"{source}: [joints] motors gives theta2 and theta3 the same ID {ids['theta2']}")
        for j, i in ids.items():
            if not 1 <= i <= most:
                raise ProfileError(f"{source}: [joints] motors {j} = {i} is outside 1…{most} for {protocol}")
        for j, L in limits.items():
            if not L.min_deg < L.max_deg:
                raise ProfileError(f"{source}: [joints.limits.{j}] min_deg {L.min_deg:g} must be below max_deg "
                                   f"{L.max_deg:g}")
            if s.ramp_speed_dps > L.max_speed_dps:
                raise ProfileError(f"{source}: [joints.drive] ramp_speed_dps {s.ramp_speed_dps:g} is above {j}'s "
                                   f"max_speed_dps {L.max_speed_dps:g}")
            if protocol == "rmd" and L.max_speed_dps < 1:
                raise ProfileError(f"{source}: [joints.limits.{j}] max_speed_dps must be at least 1 °/s: 0xA4 "
                                   "carries whole °/s and 0 means no limit at all")
        if s.tracking_limit_deg < 2 * res:
            raise ProfileError(f"{source}: [joints.drive] tracking_limit_deg {s.tracking_limit_deg:g} is below twice "
                               f"the feedback's resolution ({res:g}°, feedback = \"{feedback}\"): every step of the "
                               "reading would look like a tracking error")
        eds = joints.get("eds")
        if eds is not None and not Path(eds).is_file():
            raise ProfileError(f"{source}: [joints] eds = {eds!r}: no such file (the drive's EDS, or leave it out "
                               "for olident's generic CiA-402 objects)")
        if protocol == "canopen":
            from .cia402 import interpolation_period
            if interpolation_period(s.period_s) is None:
                raise ProfileError(f"{source}: [joints.drive] rate_hz {s.rate_hz:g} gives a period of "
                                   f"{1e3 * s.period_s:.4g} ms that 0x60C2 (an 8-bit value × 10^index s) cannot hold "
                                   "exactly; choose e.g. 100, 125, 200, 250, 400 or 500 Hz")
        if 0 < s.comm_timeout_ms < 3000.0 * s.period_s:
            raise ProfileError(f"{source}: [joints.drive] comm_timeout_ms {s.comm_timeout_ms} is under three command "
                               f"periods ({3000 * s.period_s:.0f} ms): the motors would cut out on ordinary jitter")
        return s

    def summary(self) -> dict:
        return {"rate_hz": self.rate_hz, "ramp_speed_dps": self.ramp_speed_dps, "settle_s": self.settle_s,
                "tracking_limit_deg": self.tracking_limit_deg, "comm_timeout_ms": self.comm_timeout_ms,
                "comm_timeout_after_ms": self.comm_timeout_after_ms, "lost_after_periods": self.lost_after_periods,
                "end": self.end, "feedback": self.feedback, "feedback_resolution_deg": self.resolution_deg,
                "limits": {j: vars(L) for j, L in self.limits.items()}}


def _first_breach(t, q: np.ndarray, lo: float, hi: float):
    bad = np.flatnonzero((q < lo) | (q > hi))
    return (float(t[bad[0]]), int(bad[0]), float(q[bad[0]])) if bad.size else None


def command_profile(t, q, period_s: float):
    """The commands for one joint as they will go out: the plan interpolated at the command rate on
    the grid t = kT from its start, at rest before the first and after the last. Returns (times, angles, speeds, accelerations), the
    speeds and accelerations on the interval ends (a speed step within one period is an acceleration)."""
    # the grid the drive samples: t = 0, T, 2T … from the plan's start (before its first sample the
    # first sample is held)
    n = int(math.floor(t[-1] / period_s + 1e-9)) + 1
    tc = period_s * np.arange(n)
    qc = np.interp(tc, t, q)
    qp = np.concatenate(([qc[0]], qc, [q[-1], q[-1]]))   # at rest before; the last sample, then at rest
    v = np.diff(qp) / period_s
    a = np.diff(v) / period_s
    return tc, qc, v[1:], a


def check_plan(t, angles: dict, s: DriveSettings, what: str = "plan") -> None:
    """Refuse a plan that breaks the profile's limits, naming the first offending sample.

    Raises
    ------
    PlanRefused
    """
    t = np.asarray(t, float)
    if t.size < 2:
        raise PlanRefused(f"{what} refused: it has {t.size} sample; a plan needs at least two")
    if t[-1] / s.period_s > MAX_COMMANDS:
        raise PlanRefused(f"{what} refused: it lasts {t[-1]:.4g} s, {t[-1] / s.period_s:.3g} commands at {s.rate_hz:g} Hz; "
                          f"olident drives plans of at most {MAX_COMMANDS:.0e} commands ({MAX_COMMANDS * s.period_s / 3600:.0f} h)")
    if t[0] < 0:
        raise PlanRefused(f"{what} refused before anything moved: its t_s starts at {t[0]:g} s; t_s counts from the "
                          "plan's start, so the samples before 0 would never be sent")
    worst = None
    for j in JOINTS:
        L = s.limits[j]
        q = np.asarray(angles[j], float)
        if not np.all(np.isfinite(q)):
            i = int(np.flatnonzero(~np.isfinite(q))[0])
            raise PlanRefused(f"{what} refused before anything moved: {j} at sample {i} (t = {t[i]:.4g} s) is not "
                              "a number")
        b = _first_breach(t, q, L.min_deg, L.max_deg)
        if b is not None:
            tb, i, v = b
            cand = (tb, f"{j} at sample {i} (t = {tb:.4g} s) is {v:.4g}°, outside its limits "
                        f"[{L.min_deg:g}, {L.max_deg:g}]°")
            worst = cand if worst is None or cand[0] < worst[0] else worst
        tc, _, v, a = command_profile(t, q, s.period_s)
        # v[k] is the move to command k + 1; a[k] the change of speed at command k
        for arr, shift, lim, name, unit in ((v, 1, L.max_speed_dps, "speed", "°/s"),
                                            (a, 0, L.max_accel_dps2, "acceleration", "°/s²")):
            bad = np.flatnonzero(np.abs(arr) > lim * (1 + 1e-9))
            if bad.size:
                k = int(bad[0])
                tk = float(tc[min(k + shift, tc.size - 1)])
                i = int(np.searchsorted(t, tk, side="right") - 1)
                cand = (tk, f"{j} near sample {max(i, 0)} (t = {tk:.4g} s): {name} {abs(arr[k]):.4g} {unit} at "
                            f"{s.rate_hz:g} Hz commands exceeds max_{'speed_dps' if name == 'speed' else 'accel_dps2'}"
                            f" = {lim:g}")
                worst = cand if worst is None or cand[0] < worst[0] else worst
    if worst is not None:
        raise PlanRefused(f"{what} refused before anything moved: {worst[1]}")


@dataclass
class Schedule:
    """What is commanded when, on the recording's clock: a half-cosine ramp from the start pose to the
    plan's first sample (peak speed ``ramp_speed_dps``, within each joint's acceleration limit), a
    pause of ``settle_s``, the plan, then its last sample held until the recording ends."""
    plan_t: np.ndarray
    plan: dict
    start_pose: dict
    settings: DriveSettings
    plan_start_s: float
    ramp_start_s: float = LEAD_S
    ramp_s: float = field(init=False)

    def __post_init__(self):
        s = self.settings
        # t_s counts from the plan's start (docs/formats.md): a first sample at t > 0 is held until then
        self.plan_t = np.asarray(self.plan_t, float)
        first = {j: float(self.plan[j][0]) for j in JOINTS}
        for j in JOINTS:
            L, p = s.limits[j], self.start_pose[j]
            if not (isinstance(p, float) and math.isfinite(p)):
                raise PlanRefused(f"the start pose is unknown: {j} reported {p!r}")
            if not L.min_deg <= p <= L.max_deg:
                raise PlanRefused(f"refused before anything moved: {j} reports {p:.4g}°, outside its limits "
                                  f"[{L.min_deg:g}, {L.max_deg:g}]°; bring it inside by hand (or fix the limits)")
        self.first = first
        self.ramp_s = self._ramp_s(self.start_pose)
        from ..recording import plan_motion_end
        self.motion_s = plan_motion_end(self.plan_t, self.plan["theta2"], self.plan["theta3"])
        self.requested_start_s = float(self.plan_start_s)
        self.reschedule(self.ramp_start_s - LEAD_S)

    def _ramp_s(self, pose: dict) -> float:
        s, ramp = self.settings, 0.0
        for j in JOINTS:
            d = abs(self.first[j] - pose[j])
            ramp = max(ramp, math.pi * d / (2 * s.ramp_speed_dps), math.pi * math.sqrt(d / (2 * s.limits[j].max_accel_dps2)))
        return ramp

    def reschedule(self, now_s: float) -> None:
        """The drive's first command goes out at ``now_s``: the ramp starts ``LEAD_S`` later, the plan
        when asked or as soon as the ramp and the pause after it allow, on the command grid (so that
        the commands are the very samples ``check_plan`` checked)."""
        T = self.settings.period_s
        self.ramp_start_s = max(self.ramp_start_s, now_s + LEAD_S)
        start = max(self.requested_start_s, self.ramp_start_s + self.ramp_s + self.settings.settle_s)
        self.plan_start_s = now_s + math.ceil((start - now_s) / T - 1e-9) * T

    def restart(self, pose: dict, now_s: float) -> None:
        """From the pose read again just before the first command (it may have moved since the summary)."""
        for j in JOINTS:
            L, p = self.settings.limits[j], pose[j]
            if not L.min_deg <= p <= L.max_deg:
                raise PlanRefused(f"{j} now reports {p:.4g}°, outside its limits [{L.min_deg:g}, {L.max_deg:g}]°")
        self.start_pose = dict(pose)
        self.ramp_s = self._ramp_s(pose)
        self.ramp_start_s = 0.0
        self.reschedule(now_s)

    @property
    def plan_end_s(self) -> float:
        """When the planned motion ends on the recording's clock."""
        return self.plan_start_s + self.motion_s

    def at(self, t: float) -> tuple[str, dict]:
        """The phase (ramp, settle, plan, hold) and the commanded angles at ``t`` on the recording's clock."""
        if t < self.ramp_start_s:
            return "ramp", dict(self.start_pose)
        if t < self.ramp_start_s + self.ramp_s:
            w = 0.5 * (1 - math.cos(math.pi * (t - self.ramp_start_s) / self.ramp_s))
            return "ramp", {j: self.start_pose[j] + w * (self.first[j] - self.start_pose[j]) for j in JOINTS}
        if t < self.plan_start_s:
            return "settle", dict(self.first)
        tau = t - self.plan_start_s
        if tau <= self.motion_s:
            return "plan", {j: float(np.interp(tau, self.plan_t, self.plan[j])) for j in JOINTS}
        return "hold", {j: float(self.plan[j][-1]) for j in JOINTS}

    def describe(self) -> str:
        s = self.settings
        lines = [f"  start pose     θ2 {self.start_pose['theta2']:8.3f}°   θ3 {self.start_pose['theta3']:8.3f}°  "
                 "(as the motors report it)",
                 f"  plan's first   θ2 {self.first['theta2']:8.3f}°   θ3 {self.first['theta3']:8.3f}°",
                 f"  ramp           {self.ramp_s:.2f} s at most {s.ramp_speed_dps:g} °/s, from "
                 f"t = {self.ramp_start_s:.2f} s; the plan starts at t = {self.plan_start_s:.2f} s and lasts "
                 f"{self.plan_t[-1]:.2f} s",
                 f"  commands       {s.rate_hz:g} Hz; stop on a tracking error over {s.tracking_limit_deg:g}°, "
                 f"a motor silent for {s.lost_after_periods} periods, Ctrl-C or any failure",
                 ("  motors' own    communication-loss stop: none (not in the RMD V2 protocol)"
                  if s.protocol == "rmd" and s.protocol_version < 4 else
                  f"  motors' own    communication-loss stop after {s.comm_timeout_ms} ms" if s.comm_timeout_ms else
                  "  motors' own    communication-loss stop: off (comm_timeout_ms = 0)"),
                 f"  at the end     {'hold the last pose' if s.end == 'hold' else 'motor output off'}"]
        for j in JOINTS:
            L = s.limits[j]
            q = np.asarray(self.plan[j], float)
            _, _, v, a = command_profile(self.plan_t, q, s.period_s)
            lines.append(f"  {j:<14} range {q.min():.2f}…{q.max():.2f}° in [{L.min_deg:g}, {L.max_deg:g}]°, peak "
                         f"{np.abs(v).max():.3g} of {L.max_speed_dps:g} °/s, {np.abs(a).max():.3g} of "
                         f"{L.max_accel_dps2:g} °/s²")
        return "\n".join(lines)


class MotorsLost(RecordError):
    """A motor did not answer (no reply within the wait)."""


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


def jitter_stats(scheduled: np.ndarray, sent: np.ndarray) -> dict:
    """How late the commands went out against their schedule, and how even their intervals were [ms]."""
    if sent.size < 2:
        return {"commands": int(sent.size)}
    late = 1e3 * (sent - scheduled)
    iv = 1e3 * np.diff(sent)
    return {"commands": int(sent.size), "late_ms_median": round(float(np.median(late)), 3),
            "late_ms_p99": round(float(np.percentile(late, 99)), 3), "late_ms_max": round(float(late.max()), 3),
            "interval_ms_mean": round(float(iv.mean()), 4), "interval_ms_sd": round(float(iv.std()), 4),
            "interval_ms_max": round(float(iv.max()), 3)}


def make_joints(bus, jc: dict, settings: DriveSettings):
    """The protocol object for a profile's ``[joints]``: RMD frames or CiA-402 through canopen."""
    if settings.protocol == "canopen":
        from .cia402 import Cia402Joints
        return Cia402Joints(bus, jc["motors"], settings, int(jc.get("counts_per_rev", 4096)), jc.get("eds"))
    return RmdJoints(bus, jc["motors"], settings, int(jc.get("protocol_version", 4)))


class JointsDrive(JointsCan):
    """The joints device when olident drives them: it streams the schedule's commands at the command
    rate on the recording's clock and records, per command, the instant it went out, the commanded
    angles and the angles the motors answered with. See the module's docstring for the checks."""

    drives = True

    def __init__(self, name, interface, channel, jc: dict, settings: DriveSettings, folder):
        from ..recording import JOINT_DRIVE_COLUMNS
        self.columns = JOINT_DRIVE_COLUMNS
        self.s = settings
        self.jc = jc
        self.schedule: Schedule | None = None
        self.abort_reason: str | None = None
        self.moving = False          # from the first command until the plan's last sample went out
        self.interrupted = False     # stopped while moving
        self.outcome: dict = {"state": "not started"}
        self._stopped = False
        super().__init__(name, interface, channel, dict(jc["motors"]), settings.rate_hz, folder,
                         int(jc.get("protocol_version", 4)), protocol=settings.protocol,
                         counts_per_rev=int(jc.get("counts_per_rev", 4096)))

    def _listeners(self) -> list:
        self.joints = make_joints(self.bus, self.jc, self.s)
        return self.joints.listeners()

    def read_pose(self) -> dict:
        return self.joints.read_pose()

    def needed_until(self) -> float:
        """Until when the recording must run for the motion to end (0 before it is scheduled, and once
        the drive has stopped): the plan's end as rescheduled at run time, and a quarter second more."""
        if self.schedule is None or self._stopped or self.outcome.get("state") != "driving":
            return 0.0
        return self.schedule.plan_end_s + 0.25

    def _stop_all(self, clock) -> None:
        if self._stopped:
            return
        self._stopped = True
        try:
            unsent = self.joints.stop()
            self.outcome["stop_sent_s"] = round(clock(time.monotonic()), 6)
            if unsent:
                self.outcome["stop_failed"] = {j: getattr(self.joints, "stop_errors", {}).get(j, "?") for j in unsent}
        except Exception as exc:  # noqa: BLE001 - say so; the motors' own timeout is the next line of defence
            self.outcome["stop_failed"] = f"{type(exc).__name__}: {exc}"

    def abort(self, reason: str, stop: threading.Event, clock) -> None:
        """Stop every motor now (this thread sends the commands, so nothing races the stop) and end the run."""
        if self.abort_reason is None:
            self.abort_reason = reason
            self.outcome["abort_detected_s"] = round(clock(time.monotonic()), 6)
        self._stop_all(clock)
        stop.set()

    def _check(self, pending, fb: dict, missed: dict, worst: dict) -> str | None:
        _, targets = pending
        s = self.s
        for j in JOINTS:
            rec = fb.get(j)
            if rec is None or not rec[2]:
                missed[j] += 1
            else:
                missed[j] = 0
            if missed[j] >= s.lost_after_periods:
                return (f"{self.joints.describe(j)} did not answer the last {missed[j]} commands "
                        f"({1e3 * missed[j] * s.period_s:.0f} ms)")
            if rec is not None and rec[2] and math.isfinite(rec[1]):   # only an answer to this command
                err = targets[j] - rec[1]
                worst[j] = max(worst[j], abs(err))
                if abs(err) > s.tracking_limit_deg:
                    return (f"{j} tracking error {err:+.3g}° exceeds tracking_limit_deg = {s.tracking_limit_deg:g} "
                            f"(commanded {targets[j]:.3f}°, measured {rec[1]:.3f}°)")
        return None

    def _step_breach(self, last: dict, targets: dict) -> str | None:
        """A command that would move a joint faster than its max speed within one period: after a host
        stall the path has run ahead. RMD motors obey the 0xA4 speed limit anyway; a CSP drive would
        jump, so for it this ends the run."""
        if self.s.protocol != "canopen":
            return None
        T = self.s.period_s
        for j in JOINTS:
            step = abs(targets[j] - last[j])
            lim = self.s.limits[j].max_speed_dps * T
            if step > lim * 1.01 + 1e-9:
                return (f"{j}: the next command would move {step:.3g}° in one period ({step / T:.4g} °/s, "
                        f"max_speed_dps = {self.s.limits[j].max_speed_dps:g}) after the host stalled")
        return None

    def loop(self, stop, clock, emit):
        from array import array
        sch, s = self.schedule, self.s
        if sch is None:
            raise RecordError("the drive has no schedule: read the pose and check the plan first")
        T = s.period_s
        t0 = -clock(0.0)               # the recording clock's origin on time.monotonic()
        self.outcome = {"state": "arming", "protocol": s.protocol}
        cancel = threading.Thread(target=lambda: (stop.wait(), self.joints.cancel.set()), daemon=True)
        cancel.start()                  # a stop while arming ends its waits at once
        spool = WriterThread(emit, "joints.csv", stop.set)   # a slow disk never holds up a command
        self.on_log_error = stop.set     # can.csv failing ends the run at once, as joints.csv failing does
        speeds = {j: s.limits[j].max_speed_dps for j in JOINTS}
        missed = {j: 0 for j in JOINTS}
        worst = {j: 0.0 for j in JOINTS}
        scheduled, sent = array("d"), array("d")
        pending = None
        skipped = 0
        k = 0
        try:
            try:
                self.outcome.update(self.joints.arm())
                if stop.is_set():
                    raise MotorsLost("the run ended while the motors were being prepared")
                # the pose again, now: the arm may have been moved by hand while the operator read the summary
                pose = self.joints.read_pose()
            except Exception as exc:  # noqa: BLE001 - nothing has moved; the run ends with the reason
                if not stop.is_set():     # (a Ctrl-C while arming is the recorder's reason, not this)
                    self.abort(f"the motors could not be prepared: {exc}", stop, clock)
                return
            drift = max(abs(pose[j] - sch.start_pose[j]) for j in JOINTS)
            if drift > s.tracking_limit_deg:
                self.abort(f"the arm moved {drift:.3g}° after its pose was read (before the confirmation); "
                           "nothing was moved", stop, clock)
                return
            t_first = clock(time.monotonic())
            sch.restart(pose, t_first)   # the ramp from where the arm is now, on the command grid
            self.outcome.update({"state": "driving", "ramp_start_s": round(sch.ramp_start_s, 6),
                                 "ramp_s": round(sch.ramp_s, 4), "start_pose_deg": sch.start_pose})
            last = dict(sch.start_pose)
            while not stop.is_set():
                t_k = t_first + k * T
                delay = t0 + t_k - time.monotonic()
                if delay > 0 and stop.wait(delay):
                    break
                if spool.error is not None or self.log_error is not None:
                    break
                if pending is not None:
                    fb = self.joints.take()
                    why = self._check(pending, fb, missed, worst)
                    spool.put(self._row(pending, fb))
                    pending = None
                    if why:
                        self.abort(why, stop, clock)
                        break
                late = time.monotonic() - (t0 + t_k)
                if late > T:           # the host stalled: keep the path's timing, skip the missed slots
                    if s.protocol == "canopen" and self.moving and late >= 2 * T:
                        # a CSP target carries no speed limit: after two periods or more the path has run
                        # ahead by a step the plan check never saw (its speed, its acceleration)
                        self.abort(f"the host stalled for {1e3 * late:.0f} ms ({late / T:.1f} command periods) "
                                   "while the joints moved", stop, clock)
                        break
                    n = int(late // T)
                    skipped += n
                    k += n
                    t_k = t_first + k * T
                phase, targets = sch.at(t_k)
                why = self._step_breach(last, targets) if self.moving or phase != "hold" else None
                if why:
                    self.abort(why, stop, clock)
                    break
                if phase == "plan" and "plan_start_s" not in self.outcome:
                    self.outcome["plan_start_s"] = round(sch.plan_start_s, 6)   # the plan's t = 0
                self.moving = phase != "hold"
                if phase == "hold" and "plan_end_s" not in self.outcome:
                    self.outcome["plan_end_s"] = round(t_k, 6)
                self.joints.command(targets, speeds)
                last = targets
                t_sent = clock(time.monotonic())
                scheduled.append(t_k)
                sent.append(t_sent)
                pending = (t_sent, targets)
                self.state.last = f"{phase} θ2 {targets['theta2']:.2f}° θ3 {targets['theta3']:.2f}°"
                k += 1
        except MotorsLost as exc:
            self.abort(str(exc), stop, clock)
        except Exception as exc:  # noqa: BLE001 - a bus error while moving: stop, then say why
            self.abort(f"CAN: {type(exc).__name__}: {exc}", stop, clock)
        finally:
            self.interrupted = self.interrupted or self.moving
            self._stop_all(clock)                         # first the motors, whatever happened
            unconfirmed = []
            try:   # always: even a run that ended while arming may have enabled a drive
                unconfirmed = self.joints.stop_unconfirmed()
            except Exception as exc:  # noqa: BLE001
                unconfirmed = list(JOINTS)
                self.outcome["stop_check_failed"] = f"{type(exc).__name__}: {exc}"
            if unconfirmed:
                self.outcome["stop_unconfirmed"] = unconfirmed
            if pending is not None:                        # the last command's row, whatever answered it
                try:
                    fb = self.joints.take()
                except Exception:  # noqa: BLE001 - a drive fault: the row without its answer
                    fb = {}
                spool.put(self._row(pending, fb))
            try:
                self.outcome["finish"] = self.joints.finish(keep_protection=unconfirmed)
            except Exception as exc:  # noqa: BLE001
                self.outcome["finish"] = {"failed": f"{type(exc).__name__}: {exc}"}
            state = ("aborted" if self.interrupted else "completed" if sent else "not started")
            self.outcome.update({"state": state,
                                 "reason": self.abort_reason, "skipped_periods": skipped,
                                 "max_tracking_error_deg": {j: round(v, 4) for j, v in worst.items()},
                                 "jitter": jitter_stats(np.frombuffer(scheduled), np.frombuffer(sent)),
                                 "frames_sent": self.joints.sent})
            spool.close()
            stop.set()   # the cancel watcher's wait ends too
        log_error = self.log_error
        if spool.error is not None:
            raise spool.error
        if log_error is not None:
            raise StorageError(log_error.errno or 5, f"{self.logger_name}: {log_error.strerror or log_error}")

    def _row(self, pending, fb) -> tuple:
        t_sent, targets = pending
        meas = [fb[j][1] if j in fb and fb[j][2] and math.isfinite(fb[j][1]) else None for j in JOINTS]
        return tuple([t_sent] + meas + [targets[j] for j in JOINTS])
