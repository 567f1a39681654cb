"""Driving the joints over CAN (olident/acquisition/joints/drive.py, docs/driving.md).

Every test runs the real driver (JointsDrive inside the Recorder) on python-can's virtual bus
against fakes that answer with the real bytes and move towards their command at a limited speed:
RMD V4 motors (sim/devices.py) and CiA-402 drives built on canopen's LocalNode (sim/cia402.py).
A spy on the same bus keeps every frame with its time stamp; the assertions on the stop frames
and their timing are made on that log.
"""
from __future__ import annotations

import json
import os
import signal
import threading
import time
import uuid

import can
import numpy as np
import pytest

from olident.protocols import rmd as can_joints
from olident.acquisition import joints as drv
from olident.acquisition.devices.base import Device, DriveControl
from olident.acquisition.devices.can_joints import CanBus
from olident.acquisition.recorder import Recorder
from olident.acquisition.storage import StreamWriter
from olident.sim.cia402 import FakeDrives
from olident.sim.devices import RmdMotors
from olident.errors import ProfileError

RATE = 100.0            # commands per second in these tests: T = 10 ms
T = 1.0 / RATE
FAKE_SPEED = 120.0      # °/s the fakes can move
BANDWIDTH = 20.0        # Hz: the fakes' position loop, lag = v / (2π·20 Hz)
LIMIT = {"min_deg": -90.0, "max_deg": 180.0, "max_speed_dps": 60.0, "max_accel_dps2": 5000.0}


def profile(channel, protocol="rmd", feedback="multiturn", **drive):
    return {"interface": "virtual", "channel": channel, "motors": {"theta2": 1, "theta3": 2}, "protocol": protocol,
            "feedback": feedback, "counts_per_rev": 4096,
            "drive": {"rate_hz": RATE, "ramp_speed_dps": 20.0, "settle_s": 0.1, "tracking_limit_deg": 3.0,
                      "comm_timeout_ms": 100, "lost_after_periods": 3, **drive},
            "limits": {"theta2": dict(LIMIT), "theta3": dict(LIMIT)}}


def smooth_plan(duration=1.5, a2=15.0, a3=-10.0, start=(0.0, 80.0)):
    """A rest-to-rest plan (sin² ramps): peak speed π·a/(2·duration)·2 ≈ 31 °/s for a = 15°."""
    t = np.linspace(0.0, duration, int(duration * 400) + 1)
    w = np.sin(np.pi * t / (2 * duration)) ** 2
    return t, {"theta2": start[0] + a2 * w, "theta3": start[1] + a3 * w}


class Spy:
    """Every frame on the bus, (time.time() stamp, id, data), in order."""

    def __init__(self, channel):
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.frames = []
        self.notifier = can.Notifier(self.bus, [self._on])

    def _on(self, msg):
        self.frames.append((msg.timestamp, msg.arbitration_id, bytes(msg.data)))

    def first(self, pred, after=0.0):
        return next((f for f in self.frames if f[0] >= after and pred(f)), None)

    def close(self):
        self.notifier.stop()
        self.bus.shutdown()


@pytest.fixture
def bench(tmp_path):
    """Fakes on a fresh virtual channel, a spy, and a runner for one driven recording."""
    made = []

    class Bench:
        def __init__(self):
            self.channel = f"drive-{uuid.uuid4().hex[:8]}"
            self.spy = Spy(self.channel)
            made.append(self.spy)

        def fakes(self, protocol="rmd", start=(0.0, 80.0)):
            if protocol == "rmd":
                self.fake = RmdMotors(self.channel, {1: start[0], 2: start[1]}, max_speed_dps=FAKE_SPEED,
                                      bandwidth_hz=BANDWIDTH)
            else:
                self.fake = FakeDrives(self.channel, {1: start[0], 2: start[1]}, max_speed_dps=FAKE_SPEED,
                                       bandwidth_hz=BANDWIDTH)
            made.append(self.fake)
            return self.fake

        def device(self, jc):
            self.settings = drv.DriveSettings.from_profile(jc)
            self.dev = drv.JointsDrive("joints", CanBus("virtual", self.channel), jc, self.settings, tmp_path)
            return self.dev

        def run(self, jc, plan, duration, during=None, plan_start=0.3):
            dev = self.device(jc)
            pose = dev.read_pose()
            dev.schedule = drv.Schedule(plan[0], plan[1], pose, self.settings, plan_start)
            if during is not None:
                threading.Thread(target=during, args=(self,), daemon=True).start()
            status = Recorder(tmp_path, [dev], {}).run(duration, status_line=False)
            self.run_json = json.loads((tmp_path / "run.json").read_text())
            rows = np.genfromtxt(tmp_path / "joints.csv", delimiter=",", names=True)
            return status, rows

    yield Bench()
    for m in made:
        try:
            (m.close if isinstance(m, Spy) else m.stop)()
        except Exception:  # noqa: BLE001
            pass



def test_the_drive_is_the_recorders_drive_control(bench):
    """The recorder finds the driving device by the DriveControl protocol: the drive is one, a plain device not."""
    bench.fakes()
    dev = bench.device(profile(bench.channel))
    try:
        assert isinstance(dev, DriveControl) and not isinstance(Device("laser_x"), DriveControl)
        assert dev.needed_until() == 0.0 and not dev.moving and not dev.interrupted and dev.abort_reason is None
        assert dev.outcome == {"state": "not started"}
    finally:
        dev.close()

def is_rmd(cmd, mid=None):
    return lambda f: (f[1] == can_joints.REQUEST_BASE + mid if mid else can_joints.REQUEST_BASE < f[1] <= 0x160) \
        and f[2][0] == cmd


def stops_rmd(bench, after=0.0):
    return {mid: bench.spy.first(is_rmd(can_joints.CMD_STOP, mid), after) for mid in (1, 2)}


def assert_stopped_within_one_period(bench, trigger, stops):
    """Every motor's stop on the bus log (one clock: the bus's own time stamps) after ``trigger`` and
    within one command period of it, plus a quarter period for the drive's thread to be woken on a
    busy machine; 1 ms before it for the time stamp taken just before the trigger was fired."""
    for mid, f in stops.items():
        assert f is not None, f"no stop frame to motor {mid}"
        assert trigger - 1e-3 <= f[0] <= trigger + 1.25 * T, f"motor {mid}: stop {1e3 * (f[0] - trigger):.1f} ms after"
    last_stop = max(f[0] for f in stops.values())
    # and no position command after the stop
    assert bench.spy.first(is_rmd(can_joints.CMD_POSITION), after=last_stop + 1e-6) is None


# -- the plan check: refused before anything opens ----------------------------------------------------

def test_settings_need_limits_and_sane_values():
    jc = profile("x")
    jc.pop("limits")
    with pytest.raises(ProfileError, match="limits"):
        drv.DriveSettings.from_profile(jc)
    with pytest.raises(ProfileError, match="twice the feedback's resolution"):   # 1° replies, 1.5° limit
        drv.DriveSettings.from_profile(profile("x", feedback="reply", tracking_limit_deg=1.5))
    with pytest.raises(ProfileError, match="three command periods"):
        drv.DriveSettings.from_profile(profile("x", comm_timeout_ms=20))
    with pytest.raises(ProfileError, match="ramp_speed_dps"):
        drv.DriveSettings.from_profile(profile("x", ramp_speed_dps=90.0))
    assert drv.DriveSettings.from_profile(profile("x", feedback="reply")).resolution_deg == 1.0
    # 0x60C2 holds the CSP period as an 8-bit value × 10^index s: 300 Hz (3.333… ms) cannot be said
    with pytest.raises(ProfileError, match="0x60C2"):
        drv.DriveSettings.from_profile(profile("x", "canopen", rate_hz=300.0))
    from olident.protocols.cia402 import interpolation_period
    assert interpolation_period(1 / 400) == (25, -4) and interpolation_period(1 / 200) == (5, -3)


@pytest.mark.parametrize("breach, match", [
    ("range", r"theta3 at sample 301 \(t = 0\.7525 s\) is 85\.0\d+°, outside its limits \[-90, 85\]°"),
    ("speed", r"theta2 near sample \d+ \(t = 0\.\d+ s\): speed \d+(\.\d+)? °/s at 100 Hz commands exceeds "
              r"max_speed_dps = 60"),
    ("accel", r"theta2 near sample 0 \(t = 0 s\): acceleration .* exceeds max_accel_dps2 = 5000"),
])
def test_a_plan_beyond_a_limit_is_refused_with_its_first_offending_sample(breach, match):
    jc = profile("x")
    jc["limits"]["theta3"]["max_deg"] = 85.0
    s = drv.DriveSettings.from_profile(jc)
    t, plan = smooth_plan()
    if breach == "range":
        plan["theta3"] = 80.0 + 10.0 * np.sin(np.pi * t / 3.0) ** 2   # crosses 85° half-way: sample 301 first
        assert np.argmax(plan["theta3"] > 85.0) == 301
    elif breach == "speed":
        plan["theta2"] = plan["theta2"] * 4   # peak ≈ 126 °/s
    else:
        plan["theta2"] = plan["theta2"] + 60 * t   # starts at 60 °/s: from rest in one period = 6000 °/s²
    with pytest.raises(drv.PlanRefused, match=match):
        drv.check_plan(t, plan, s)
    drv.check_plan(*smooth_plan(), s)   # the unmodified plan passes


def test_refused_plan_sends_no_frame_at_all(bench, tmp_path):
    """Through the library entry point: the plan is checked before the bus is even opened."""
    from olident.acquisition.record import record
    from olident.errors import RecordError
    bench.fakes()
    prof = tmp_path / "rig.toml"
    jc = profile(bench.channel)
    lim = "\n".join(f"[joints.limits.{j}]\n" + "\n".join(f"{k} = {v}" for k, v in LIMIT.items()) for j in ("theta2", "theta3"))
    prof.write_text(f'[rig]\nname = "test"\nsimulated = false\n\n[joints]\ninterface = "virtual"\nchannel = "{bench.channel}"\n'
                    f'motors = {{ theta2 = 1, theta3 = 2 }}\nfeedback = "multiturn"\n\n[joints.drive]\nrate_hz = {RATE}\n'
                    f"tracking_limit_deg = 3\n\n{lim}\n")
    t, plan = smooth_plan()
    plan_csv = tmp_path / "plan.csv"
    np.savetxt(plan_csv, np.column_stack([t, plan["theta2"] * 4, plan["theta3"]]), delimiter=",",
               header="t_s,theta2_deg,theta3_deg", comments="")
    with pytest.raises(RecordError, match="refused before anything moved: theta2 near sample"):
        record(tmp_path / "out", rig=prof, experiment="trajectory", plan=plan_csv, drive=True, confirm=True)
    time.sleep(0.05)
    assert bench.spy.frames == [] and jc   # not even a read request
    assert not (tmp_path / "out" / "can.csv").exists()
    # a confirmation is needed on a real rig: refused before the first command, after the pose was read
    np.savetxt(plan_csv, np.column_stack([t, plan["theta2"], plan["theta3"]]), delimiter=",",
               header="t_s,theta2_deg,theta3_deg", comments="")
    with pytest.raises(RecordError, match="needs a confirmation"):
        record(tmp_path / "out2", rig=prof, experiment="trajectory", plan=plan_csv, drive=True)
    with pytest.raises(RecordError, match="not confirmed"):
        record(tmp_path / "out3", rig=prof, experiment="trajectory", plan=plan_csv, drive=True, confirm=lambda s: False)
    # a refusal leaves nothing behind: the same folder can be used again without --force
    assert not (tmp_path / "out").exists() and not (tmp_path / "out3").exists()
    time.sleep(0.05)
    cmds = {f[2][0] for f in bench.spy.frames if can_joints.REQUEST_BASE < f[1] <= 0x160}
    # the start pose was read (0x92, after the 0x9A that wakes a motor whose protection had tripped);
    # nothing was commanded
    assert cmds == {can_joints.CMD_MULTITURN, can_joints.CMD_ERRORS}


def test_start_pose_outside_the_limits_is_refused(bench):
    bench.fakes(start=(0.0, 170.0))
    jc = profile(bench.channel)
    jc["limits"]["theta3"]["max_deg"] = 150.0
    dev = bench.device(jc)
    pose = dev.read_pose()
    with pytest.raises(drv.PlanRefused, match=r"theta3 reports 170°, outside its limits \[-90, 150\]°"):
        drv.Schedule(*smooth_plan(), pose, bench.settings, 0.3)
    dev.close()


# -- following the plan -----------------------------------------------------------------------------

@pytest.mark.parametrize("protocol, feedback", [("rmd", "multiturn"), pytest.param("rmd", "reply", marks=pytest.mark.slow),
                                                ("canopen", "reply")])
def test_the_plan_is_followed_after_a_slow_ramp(bench, protocol, feedback):
    bench.fakes(protocol, start=(5.0, 70.0))        # 5° and 10° away from the plan's first sample
    jc = profile(bench.channel, protocol, feedback)
    plan = smooth_plan(duration=1.2)
    status, rows = bench.run(jc, plan, 2.4)
    d = bench.run_json["drive"]
    assert status == "complete" and d["state"] == "completed", bench.run_json.get("reason")
    res = bench.settings.resolution_deg
    # the ramp: a half cosine from the pose the motors reported, never faster than ramp_speed_dps
    assert d["start_pose_deg"]["theta2"] == pytest.approx(5.0, abs=res)
    ramp = (rows["t_s"] >= d["ramp_start_s"]) & (rows["t_s"] <= d["ramp_start_s"] + d["ramp_s"])
    assert ramp.sum() > 10
    peaks = {}
    for j in ("theta2", "theta3"):
        cmd = rows[f"{j}_cmd_deg"]
        assert cmd[0] == pytest.approx(d["start_pose_deg"][j], abs=1e-6)   # no jump at the first command
        # per period of the schedule: on a busy machine a row may be missing (an unanswered command,
        # counted by the rule for enough) or slots skipped, and the step then spans that many periods
        periods = np.maximum(np.round(np.diff(rows["t_s"][ramp]) / T), 1.0)
        peaks[j] = np.max(np.abs(np.diff(cmd[ramp])) / periods) / T
    # both joints arrive together: the farther one (θ3, 10°) at the profile's 20 °/s, θ2 at half that
    assert peaks["theta3"] <= 20.0 * 1.001 and peaks["theta3"] > 0.95 * 20.0
    assert peaks["theta2"] == pytest.approx(peaks["theta3"] / 2, rel=0.05)
    # the commands are the plan on the recording's clock (t = 0 at plan_start_s), sampled when sent:
    # off by at most the peak speed × how late a command went out
    start = d["plan_start_s"]
    inplan = (rows["t_s"] > start) & (rows["t_s"] < d["plan_end_s"])
    late = d["jitter"]["late_ms_max"] / 1e3 + 1e-4
    for j in ("theta2", "theta3"):
        want = np.interp(rows["t_s"][inplan] - start, plan[0], plan[1][j])
        assert np.max(np.abs(rows[f"{j}_cmd_deg"][inplan] - want)) <= 32.0 * late
        # tracking: the fake lags by v/(2π·20 Hz) plus one period's step, read to the feedback's resolution
        err = rows[f"{j}_cmd_deg"][inplan] - rows[f"{j}_deg"][inplan]
        bound = 32.0 / (2 * np.pi * BANDWIDTH) + 32.0 * T + res / 2 + 32.0 * late
        assert np.nanmax(np.abs(err)) <= bound, (j, np.nanmax(np.abs(err)), bound)
    # jitter measured and stored: every command counted
    assert d["jitter"]["commands"] == rows.size + d["unanswered_commands"]
    assert abs(d["jitter"]["interval_ms_mean"] - 1e3 * T) < 0.5
    if protocol == "rmd":
        # the motors' own communication-loss stop was set (0xB3, 100 ms) before the first 0xA4
        b3 = bench.spy.first(is_rmd(can_joints.CMD_COMM_TIMEOUT))
        a4 = bench.spy.first(is_rmd(can_joints.CMD_POSITION))
        assert b3 is not None and b3[0] < a4[0] and b3[2][4:] == (100).to_bytes(4, "little")
        # 0xB3 is stored in ROM (V4.2 §2.30.4): once per motor per run, the value then stays
        assert len([f for f in bench.spy.frames if f[1] < 0x160 and f[2][:1] == b"\xb3"]) == 2
        assert bench.fake.servo(1).timeout_s == pytest.approx(0.1) and d["finish"]["rom_writes"] == 2
        # the error state read before anything moved, and after the stop (V4.2 §2.14)
        a9 = bench.spy.first(is_rmd(can_joints.CMD_ERRORS))
        assert a9 is not None and a9[0] < a4[0] and d["motor_errors_before"]["theta2"]["flags"] == "0x0000"
        assert set(d["finish"]["motor_errors_after"]) == {"theta2", "theta3"}
        # every 0xA4 carries the joint's speed limit (60 °/s → 0x3C 0x00)
        assert all(f[2][2:4] == b"\x3c\x00" for f in bench.spy.frames if f[2][:1] == b"\xa4" and f[1] < 0x160)
    else:
        node = bench.fake.nodes[1]
        assert node.data_store[0x6060][0] == bytes([8])                     # CSP
        # RPDO1's deadline (0x1400:05) set over SDO to comm_timeout_ms before the first RPDO (an
        # expedited download 2B 00 14 05 <u16>), and left so after the run (comm_timeout_after_ms unset)
        sdo = [f for f in bench.spy.frames if f[1] == 0x601 and f[2][:4] == b"\x2b\x00\x14\x05"]
        first_rpdo = bench.spy.first(lambda f: f[1] == 0x201)
        assert [int.from_bytes(f[2][4:6], "little") for f in sdo] == [100]
        assert sdo[0][0] < first_rpdo[0]
        assert node.data_store[0x1400][5] == (100).to_bytes(2, "little")
        assert d["comm_timeout_by"].startswith("RPDO1 event timer")


# -- every abort path stops every motor within one command period ---------------------------------

def test_sigterm_stops_every_motor_within_one_period(bench):
    bench.fakes()
    when = {}

    def kill(b):
        time.sleep(0.8)                 # in the middle of the plan
        when["t"] = time.time()
        os.kill(os.getpid(), signal.SIGTERM)

    status, rows = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=kill)
    assert status == "aborted" and bench.run_json["reason"] == "SIGTERM"
    assert bench.run_json["drive"]["state"] == "aborted"
    assert_stopped_within_one_period(bench, when["t"], stops_rmd(bench))


def test_a_silent_motor_stops_every_motor(bench):
    bench.fakes()
    bench.fake_silenced = None

    def silence(b):
        time.sleep(0.8)
        b.fake.silence(2)

    status, _ = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=silence)
    assert status == "aborted"
    assert "theta3 (RMD id 2) did not answer the last 3 commands (30 ms)" in bench.run_json["reason"]
    replies = [f for f in bench.spy.frames if f[1] == can_joints.REPLY_BASE + 2]
    cmds = [f for f in bench.spy.frames if is_rmd(can_joints.CMD_POSITION, 2)(f) and f[0] > replies[-1][0]]
    # the third unanswered command is found missing at the next period: the stop goes out then
    trigger = cmds[2][0] + T
    assert_stopped_within_one_period(bench, trigger, stops_rmd(bench))


def test_a_tracking_error_beyond_the_limit_stops_every_motor(bench):
    bench.fakes()

    def jam(b):
        time.sleep(0.7)
        b.fake.jam(1)

    status, rows = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=jam)
    assert status == "aborted" and "theta2 tracking error" in bench.run_json["reason"]
    assert "exceeds tracking_limit_deg = 3" in bench.run_json["reason"]
    # the first reply showing the shaft more than 3° behind the command it answers is the trigger
    last_cmd, trigger = None, None
    for f in bench.spy.frames:
        if is_rmd(can_joints.CMD_POSITION, 1)(f):
            last_cmd = int.from_bytes(f[2][4:], "little", signed=True) / 100
        elif f[1] == can_joints.REPLY_BASE + 1 and f[2][0] == can_joints.CMD_MULTITURN and last_cmd is not None:
            if abs(last_cmd - int.from_bytes(f[2][4:], "little", signed=True) / 100) > 3.0:
                trigger = f[0]
                break
    assert trigger is not None
    # the reply is read at the start of the next period, at most one period after it came in: the
    # stop follows the reply (causality on the bus's clock) within that period
    stops = stops_rmd(bench)
    assert all(f is not None and f[0] >= trigger for f in stops.values()), "a stop before the reply that caused it"
    assert_stopped_within_one_period(bench, trigger, stops)
    assert bench.run_json["drive"]["max_tracking_error_deg"]["theta2"] > 3.0


def test_the_recording_failing_stops_every_motor(bench, monkeypatch):
    bench.fakes()
    when = {}
    real = StreamWriter.os_write

    def failing(fd, data):
        if when.get("armed") and "t" not in when:
            when["t"] = time.time()
        if "t" in when:
            raise OSError(28, "No space left on device")
        return real(fd, data)

    monkeypatch.setattr(StreamWriter, "os_write", staticmethod(failing))

    def disk_full(b):
        time.sleep(0.8)
        when["armed"] = True

    status, _ = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=disk_full)
    assert status == "aborted"
    assert bench.run_json["reason"].startswith("the recording failed: joints.csv: No space left")
    assert_stopped_within_one_period(bench, when["t"], stops_rmd(bench))


def test_cia402_tracking_abort_sends_quick_stop_to_every_drive(bench):
    bench.fakes("canopen")

    def jam(b):
        time.sleep(0.7)
        b.fake.jam(2)

    status, _ = bench.run(profile(bench.channel, "canopen", "reply"), smooth_plan(), 3.0, during=jam)
    assert status == "aborted" and "theta3 tracking error" in bench.run_json["reason"]
    # quick stop (controlword 0x0002) in RPDO1 to both nodes, then SYNC to apply it
    stops = {n: bench.spy.first(lambda f, n=n: f[1] == 0x200 + n and f[2][:2] == b"\x02\x00") for n in (1, 2)}
    assert all(stops.values())
    sync = bench.spy.first(lambda f: f[1] == 0x80, after=max(s[0] for s in stops.values()))
    detected = bench.run_json["drive"]["abort_detected_s"]
    assert sync is not None and sync[0] - max(s[0] for s in stops.values()) < T
    assert bench.run_json["drive"]["stop_sent_s"] - detected < T
    with bench.fake.bank.lock:
        assert {n: bench.fake.bank.servos[n].mode for n in (1, 2)} == {1: "stopped", 2: "stopped"}


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_sigint_is_ctrl_c_and_stops_every_motor(bench):
    bench.fakes()
    when = {}

    def interrupt(b):
        time.sleep(0.8)
        when["t"] = time.time()
        os.kill(os.getpid(), signal.SIGINT)

    status, _ = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=interrupt)
    assert status == "aborted" and bench.run_json["reason"] == "Ctrl-C"
    assert_stopped_within_one_period(bench, when["t"], stops_rmd(bench))


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_another_device_lost_while_moving_stops_every_motor(bench, tmp_path):
    """A laser or the IMU lost in the middle of the motion: the trial could not be analysed, so it stops."""
    from olident.acquisition.devices.base import Device
    bench.fakes()
    when = {}

    class Flaky(Device):
        stream, columns = "laser_y.csv", ("t_s", "distance_mm")

        def loop(self, stop, clock, emit):
            time.sleep(0.8)
            when["t"] = time.time()
            raise OSError(5, "Input/output error: the adapter was unplugged")

    dev = bench.device(profile(bench.channel))
    dev.schedule = drv.Schedule(*smooth_plan(), dev.read_pose(), bench.settings, 0.3)
    status = Recorder(tmp_path, [dev, Flaky("laser_y")], {}).run(3.0, status_line=False)
    run = json.loads((tmp_path / "run.json").read_text())
    assert status == "aborted"
    assert run["reason"].startswith("laser_y lost while the joints moved (OSError")
    assert_stopped_within_one_period(bench, when["t"], stops_rmd(bench))


def test_the_motors_own_timeout_stops_them_when_the_host_goes_quiet(bench):
    """What 0xB3 is for: a host that dies without a word. The fake keeps the time it was given and
    cuts its output when nothing arrives for that long (V4.2 §2.30)."""
    fake = bench.fakes()
    bus = can.Bus(interface="virtual", channel=bench.channel)
    try:
        bus.send(can.Message(arbitration_id=0x141, data=can_joints.command(1, can_joints.CMD_COMM_TIMEOUT, 100)[1],
                             is_extended_id=False))
        for _ in range(20):      # 0.2 s of commands towards 10°, then silence
            bus.send(can.Message(arbitration_id=0x141, data=can_joints.position_command(1, 10.0, 60)[1],
                                 is_extended_id=False))
            time.sleep(0.01)
        moving = fake.angle(1)
        time.sleep(0.3)
        assert fake.servo(1).mode == "off" and fake.servo(1).protection_trips == 1
        assert fake.angle(1) == pytest.approx(moving, abs=60 * 0.12)   # stopped within the 100 ms (+ a step)
    finally:
        bus.shutdown()


@pytest.mark.slow   # two recordings and an analysis; CI runs it with -m slow
def test_dry_run_from_the_cli_then_analyze_shows_tracking(run_cli, tmp_path):
    """--dry-run: the real profile's limits, the simulated rig's fake motors, the same JointsDrive; the
    plan reaches the fakes only as 0xA4 frames (can.csv), and analyze reads commanded beside measured."""
    sim = tmp_path / "sim"
    code, _, err = run_cli("simulate", "--duration", 2, "--forcing", "newton", "--strategy", "adjust2", "--out", sim)
    assert code == 0, err
    # the bundled bench's deliberately low limits refuse the paper's plan (a speed step at its start)
    code, _, err = run_cli("record", "--rig", "bench-2m", "--experiment", "trajectory", "--plan", sim / "adjust2.csv",
                           "--dry-run", "--duration", 3.5, "--out", tmp_path / "refused")
    assert code != 0 and "refused before anything moved: theta3 near sample 0 (t = 0 s): acceleration" in err
    code, _, _ = run_cli("rigs", "--copy", "bench-2m", tmp_path / "mine.toml")
    text = (tmp_path / "mine.toml").read_text()
    (tmp_path / "mine.toml").write_text(text.replace("max_accel_dps2 = 6000", "max_accel_dps2 = 20000")
                                        .replace("max_speed_dps = 30", "max_speed_dps = 60"))
    # A shared CI machine (a VM) can stop both lasers' pollers for 130 ms at once, past what analyze
    # bridges: the run is then honestly degraded. Such a first attempt is recorded again once (as
    # `olident demo` does); two in a row fail the test.
    for attempt in (1, 2):
        out = tmp_path / f"dry{attempt}"
        code, _, err = run_cli("record", "--rig", tmp_path / "mine.toml", "--experiment", "trajectory", "--plan",
                               sim / "adjust2.csv", "--dry-run", "--duration", 3.5, "--out", out)
        stalled = code == 1 and "gap of" in err and json.loads((out / "run.json").read_text())["status"] == "degraded"
        if not (stalled and attempt == 1):
            break
    assert code == 0, err
    run = json.loads((out / "run.json").read_text())
    assert run["experiment"]["dry_run"] and run["rig"]["profile"].endswith("(dry run on the simulated rig)")
    assert run["drive_settings"]["limits"]["theta3"]["max_accel_dps2"] == 20000   # the real profile's
    assert run["drive"]["state"] == "completed" and run["status"] == "complete"
    # every commanded angle in joints.csv went out as a 0xA4 frame to that motor (python-can's CSV log)
    rows = np.genfromtxt(out / "joints.csv", delimiter=",", names=True)
    frames = [line.split(",") for line in (out / "can.csv").read_text().splitlines()[1:]]
    import base64
    a4 = {1: [], 2: []}
    for f in frames:
        data = base64.b64decode(f[-1]) if f[-1] else b""
        if int(f[1], 16) in (0x141, 0x142) and data[:1] == b"\xa4":
            a4[int(f[1], 16) - 0x140].append(int.from_bytes(data[4:8], "little", signed=True) / 100)
    assert len(a4[1]) == rows.size and np.allclose(a4[1], rows["theta2_cmd_deg"], atol=0.005)
    assert np.allclose(a4[2], rows["theta3_cmd_deg"], atol=0.005)
    code, js, err = run_cli("analyze", out, "--json")
    assert code == 0, err
    tr = json.loads(js)["trials"][0]["tracking"]
    # the fake's lag at the plan's peak speed (≈ 40 °/s) is v/(2π·20 Hz) ≈ 0.32°, read to 0.01°
    for j in ("theta2", "theta3"):
        assert 0 < tr[j]["max_abs_deg"] < 0.5 and tr[j]["rms_deg"] <= tr[j]["max_abs_deg"]
    assert 0 < tr["end_mm"]["mean_abs"] < 2.0
    code, text, _ = run_cli("analyze", out)
    assert "Joint tracking (measured − commanded" in text


def test_analyze_says_nothing_of_tracking_without_commanded_angles(run_cli, tmp_path):
    from pathlib import Path
    trial = Path(__file__).resolve().parents[1] / "data" / "trajectory" / "adjust1-1"
    code, js, err = run_cli("analyze", trial, "--json")
    assert code == 0, err
    assert json.loads(js)["trials"][0]["tracking"] is None


@pytest.mark.slow   # a few seconds of recording; CI runs it with -m slow
def test_a_stop_after_the_planned_motion_leaves_the_trial_complete_but_degraded(bench):
    """A motor silent while the last pose is held: every motor is stopped, but the motion it was
    asked for was finished, so the trial is not 'aborted' (analyze would refuse it)."""
    bench.fakes()

    def silence_late(b):
        time.sleep(2.4)                 # the plan ends at about 0.3 + 0.5 + 1.5 s
        b.fake.silence(1)

    status, rows = bench.run(profile(bench.channel), smooth_plan(), 3.5, during=silence_late)
    d = bench.run_json["drive"]
    assert d["state"] == "completed" and status == "degraded"
    assert bench.run_json["reason"].startswith("after the planned motion: theta2 (RMD id 1) did not answer")
    assert all(stops_rmd(bench).values())


@pytest.mark.slow   # a few seconds of recording; CI runs it with -m slow
def test_dry_run_of_a_cia402_profile_plays_on_the_simulated_rmd_motors(tmp_path):
    from olident import rigs
    from olident.acquisition.record import record
    text = rigs.text("bench-2m")[0].replace('interface = "socketcan"', 'interface = "socketcan"\nprotocol = "canopen"')
    text = text.replace("max_accel_dps2 = 6000", "max_accel_dps2 = 20000").replace("max_speed_dps = 30", "max_speed_dps = 60")
    (tmp_path / "cia.toml").write_text(text)
    t, plan = smooth_plan(start=(0.0, 60.0))
    np.savetxt(tmp_path / "plan.csv", np.column_stack([t, plan["theta2"], plan["theta3"]]), delimiter=",",
               header="t_s,theta2_deg,theta3_deg", comments="")
    run = record(tmp_path / "dry", rig=tmp_path / "cia.toml", experiment="trajectory", plan=tmp_path / "plan.csv",
                 dry_run=True, duration_s=3.0)
    assert run.status == "complete", run.run.get("reason")
    assert run.run["drive"]["protocol"] == "rmd" and run.run["drive"]["state"] == "completed"


# -- found by a hostile review ----------------------------------------------------------------------

def _real_profile(tmp_path, channel, **extra):
    """A real (not simulated) rig whose only device is the joints on a virtual channel."""
    lim = "\n".join(f"[joints.limits.{j}]\n" + "\n".join(f"{k} = {v}" for k, v in LIMIT.items())
                    for j in ("theta2", "theta3"))
    more = "".join(f"{k} = {v}\n" for k, v in extra.items())
    prof = tmp_path / "rig.toml"
    prof.write_text(f'[rig]\nname = "test"\nsimulated = false\n\n[joints]\ninterface = "virtual"\n'
                    f'channel = "{channel}"\nmotors = {{ theta2 = 1, theta3 = 2 }}\nfeedback = "multiturn"\n{more}\n'
                    f"[joints.drive]\nrate_hz = {RATE}\ntracking_limit_deg = 3\nsettle_s = 0.1\nramp_speed_dps = 20\n\n{lim}\n")
    return prof


def _plan_csv(path, t, plan):
    np.savetxt(path, np.column_stack([t, plan["theta2"], plan["theta3"]]), delimiter=",",
               header="t_s,theta2_deg,theta3_deg", comments="")
    return path


def test_a_simulated_profile_pointing_at_another_bus_is_refused(bench, tmp_path):
    from olident import rigs
    from olident.acquisition.record import record
    from olident.errors import RecordError
    bench.fakes()
    text = rigs.text("sim")[0].replace('channel = "sim"', f'channel = "{bench.channel}"')
    (tmp_path / "sim-copy.toml").write_text(text)
    plan = _plan_csv(tmp_path / "p.csv", *smooth_plan(start=(0.5, 89.0)))
    with pytest.raises(RecordError, match="a simulated rig drives only its own fake motors"):
        record(tmp_path / "out", rig=tmp_path / "sim-copy.toml", experiment="trajectory", plan=plan, duration_s=3)
    time.sleep(0.05)
    assert bench.spy.frames == []


def test_confirmation_plan_cells_ids_and_threads(bench, tmp_path):
    from olident.acquisition.record import record
    from olident.errors import RecordError
    bench.fakes()
    prof = _real_profile(tmp_path, bench.channel)
    t, plan = smooth_plan()
    good = _plan_csv(tmp_path / "good.csv", t, plan)
    # only True confirms: a callable returning "no" (truthy) moves nothing
    with pytest.raises(RecordError, match="not confirmed"):
        record(tmp_path / "o1", rig=prof, experiment="trajectory", plan=good, drive=True, confirm=lambda s: "no")
    # a plan with an empty cell is refused with its line, never dropped (the columns would slip apart)
    text = good.read_text().splitlines()
    text[50] = text[50].split(",")[0] + ",," + text[50].split(",")[2]
    (tmp_path / "hole.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(RecordError, match=r"line 51.*a plan must have every cell"):
        record(tmp_path / "o2", rig=prof, experiment="trajectory", plan=tmp_path / "hole.csv", drive=True, confirm=True)
    with pytest.raises(RecordError, match="is a folder"):
        record(tmp_path / "o3", rig=prof, experiment="trajectory", plan=tmp_path, drive=True, confirm=True)
    # the same ID for both joints
    from olident.errors import ProfileError
    with pytest.raises(ProfileError, match="the same ID 1"):
        drv.DriveSettings.from_profile({**profile("x"), "motors": {"theta2": 1, "theta3": 1}})
    # real motors only from the main thread, where Ctrl-C and SIGTERM reach the recorder
    got = {}

    def in_thread():
        try:
            record(tmp_path / "o4", rig=prof, experiment="trajectory", plan=good, drive=True, confirm=True)
        except RecordError as exc:
            got["error"] = str(exc)
    th = threading.Thread(target=in_thread)
    th.start()
    th.join(20)
    assert "must run in the main thread" in got.get("error", "")
    time.sleep(0.05)
    assert not any(f[2][:1] == b"\xa4" for f in bench.spy.frames)


def test_a_can_log_that_cannot_be_written_stops_both_motors(bench, monkeypatch):
    from can.io.csv import CSVWriter
    bench.fakes()
    real = CSVWriter.on_message_received
    when = {}

    def full(self, msg):
        if when.get("armed"):
            when.setdefault("t", time.time())   # the first write that fails
            raise OSError(28, "No space left on device")
        return real(self, msg)
    monkeypatch.setattr(CSVWriter, "on_message_received", full)

    def disk_full(b):
        time.sleep(0.8)
        when["armed"] = True

    status, _ = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=disk_full)
    assert status == "aborted" and bench.run_json["reason"].startswith("the recording failed: can.csv: No space left")
    stops = stops_rmd(bench, after=when["t"])
    assert all(stops.values())          # both motors, although every send's log line failed
    assert max(f[0] for f in stops.values()) - when["t"] <= T + 1e-3


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_a_slow_disk_never_holds_up_the_commands(bench, monkeypatch):
    """The rows reach the disk from another thread: an fsync of 0.3 s (a slow SD card) costs no command."""
    real = os.fsync

    def slow(fd):
        time.sleep(0.3)
        return real(fd)
    monkeypatch.setattr(os, "fsync", slow)
    bench.fakes()
    status, rows = bench.run(profile(bench.channel), smooth_plan(), 3.0)
    j = bench.run_json["drive"]["jitter"]
    assert status == "complete"
    assert bench.run_json["drive"]["skipped_periods"] <= 2 and j["interval_ms_max"] < 100   # not 300 ms stalls
    assert rows.size == j["commands"]      # and every row reached the disk, however slowly


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_the_pose_is_read_again_before_the_first_command(bench, tmp_path):
    fake = bench.fakes()
    jc = profile(bench.channel)

    def moved_by_hand(angle):
        with fake.bank.lock:        # while the operator read the summary
            fake.bank.servos[1].angle = fake.bank.servos[1].target = angle

    dev = bench.device(jc)
    dev.schedule = drv.Schedule(*smooth_plan(), dev.read_pose(), bench.settings, 0.3)
    moved_by_hand(1.5)              # within the tracking limit: the ramp starts from where it is now
    status = Recorder(tmp_path, [dev], {}).run(3.0, status_line=False)
    rows = np.genfromtxt(tmp_path / "joints.csv", delimiter=",", names=True)
    assert status == "complete"
    assert rows["theta2_cmd_deg"][0] == pytest.approx(1.5, abs=0.011)
    dev2 = bench.device(jc)
    dev2.schedule = drv.Schedule(*smooth_plan(), dev2.read_pose(), bench.settings, 0.3)
    moved_by_hand(8.0)              # further than the tracking limit: refused, nothing commanded
    n_a4 = sum(1 for f in bench.spy.frames if f[2][:1] == b"\xa4")
    status = Recorder(tmp_path, [dev2], {}).run(2.0, status_line=False)
    run = json.loads((tmp_path / "run.json").read_text())
    assert status == "aborted" and run["drive"]["state"] == "not started"   # nothing moved: not a trial
    assert "moved 7° after its pose was read" in run["drive"]["reason"]   # from 15° (the first plan's end) to 8°
    assert sum(1 for f in bench.spy.frames if f[2][:1] == b"\xa4") == n_a4


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_commands_are_the_samples_the_check_saw(bench, tmp_path):
    """A 10 kHz plan with a 20° bump 3 ms wide between two command instants: the check samples the
    grid t = kT from the plan's start, and the drive sends exactly those samples, so the bump is
    neither refused nor sent."""
    bench.fakes()
    t = np.arange(0, 1.5 + 1e-9, 1e-4)
    plan = {"theta2": 5 * np.sin(np.pi * t / 3.0) ** 2, "theta3": 80.0 + 0 * t}
    bump = (t > 1.0015) & (t < 1.0045)
    plan["theta3"] = plan["theta3"] + 20 * bump
    drv.check_plan(t, plan, drv.DriveSettings.from_profile(profile("x")))
    status, rows = bench.run(profile(bench.channel), (t, plan), 3.0, plan_start=0.537)
    assert status == "complete", bench.run_json["reason"]
    assert np.max(np.abs(np.diff(rows["theta3_cmd_deg"]))) < 1e-6      # θ3 never commanded off 80°


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_a_slow_can_log_never_holds_back_the_second_stop(bench, monkeypatch):
    from can.io.csv import CSVWriter
    bench.fakes()
    real = CSVWriter.on_message_received

    def slow_on_stop(self, msg):
        if bytes(msg.data)[:1] == b"\x81":
            time.sleep(0.3)                # a disk that takes 0.3 s for this line
        return real(self, msg)
    monkeypatch.setattr(CSVWriter, "on_message_received", slow_on_stop)

    def jam(b):
        time.sleep(0.7)
        b.fake.jam(1)

    status, _ = bench.run(profile(bench.channel), smooth_plan(), 3.0, during=jam)
    assert status == "aborted"
    stops = stops_rmd(bench)
    assert all(stops.values()) and abs(stops[1][0] - stops[2][0]) < 1e-3   # back to back, not 0.3 s apart


@pytest.mark.slow   # seconds of recording; CI runs it with -m slow
def test_an_unconfirmed_stop_is_said_and_keeps_that_motors_protection(bench):
    fake = bench.fakes()
    fake.mute_echo(2, can_joints.CMD_STOP)
    # comm_timeout_after_ms = 0: the protection is switched off after the run, except where the stop failed
    status, _ = bench.run(profile(bench.channel, comm_timeout_after_ms=0), smooth_plan(duration=1.0), 2.2)
    d = bench.run_json["drive"]
    assert status == "degraded" and "the stop was not confirmed by theta3" in bench.run_json["reason"]
    assert d["stop_unconfirmed"] == ["theta3"] and d["finish"]["protection_kept"] == ["theta3"]
    # three 0x81 to motor 2 (the stop and two more tries), its protection still 100 ms, motor 1's restored to 0
    assert sum(1 for f in bench.spy.frames if is_rmd(can_joints.CMD_STOP, 2)(f)) == 3
    assert fake.servo(2).timeout_s == pytest.approx(0.1) and fake.servo(1).timeout_s == 0.0


@pytest.mark.slow   # two recordings; CI runs it with -m slow
def test_force_keeps_the_previous_recording_when_refused(bench, tmp_path):
    from olident.acquisition.record import record
    from olident.errors import RecordError
    bench.fakes()
    prof = _real_profile(tmp_path, bench.channel)
    t, plan = smooth_plan(duration=1.0)
    out = tmp_path / "runA"
    first = record(out, rig=prof, experiment="trajectory", plan=_plan_csv(tmp_path / "p.csv", t, plan), drive=True,
                   confirm=True, duration_s=2.2)
    assert first.status == "complete"
    before = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    fast = _plan_csv(tmp_path / "fast.csv", t, {k: v * 20 for k, v in plan.items()})
    with pytest.raises(RecordError, match="refused before anything moved"):
        record(out, rig=prof, experiment="trajectory", plan=fast, drive=True, confirm=True, force=True)
    with pytest.raises(RecordError, match="not confirmed"):    # refused after the bus was opened
        record(out, rig=prof, experiment="trajectory", plan=out / "plan.csv", drive=True, confirm=lambda s: False,
               force=True)
    after = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    assert after == before                                     # run.json, the streams, can.csv: as they were
    # and the run's own plan.csv can be driven again into the same folder
    again = record(out, rig=prof, experiment="trajectory", plan=out / "plan.csv", drive=True, confirm=True,
                   force=True, duration_s=4.0)   # the ramp back from where the first run left the arm
    assert again.status == "complete"
