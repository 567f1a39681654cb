"""A busy machine is the normal case: fakes that keep their own schedule, arrival times from the
kernel, one rule for "enough" shared by the recorder and its readers, gaps bridged or refused with
what happened, the demo making a degraded recording again, and a driven trial beside real load."""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest

from olident.acquisition.storage import StreamWriter
from olident.acquisition.transports import UdpListener
from olident.errors import AnalysisError, InputError, ReportError
from olident.io.coverage import MAX_GAP_PERIODS, Coverage, Tally, coverage_of, stream_coverage
from olident.io.recording import read_signal
from olident.sim.devices import Servo, ServoBank
from olident.sim.socketcand import SocketcandBus, frame_text, parse_send

ROOT = Path(__file__).resolve().parents[1]


# -- one rule for "enough" -------------------------------------------------------------------------

def _rows(rng, rate, n, holes):
    """n rows at ``rate`` with jittered host times, a device clock, and ``holes`` (start, length) removed."""
    k = np.arange(n)
    drop = np.zeros(n, bool)
    for a, length in holes:
        drop[a:a + length] = True
    t = k / rate + rng.uniform(0, 0.2 / rate, n)
    dev = 43200.0 + k / rate
    return [(float(t[i]), float(dev[i]), float(rng.normal())) for i in range(n) if not drop[i]]


@pytest.mark.parametrize("holes", [[], [(100, 4)], [(100, 5)], [(50, 1), (300, 2)] * 1, [(10, 30)]])
def test_the_recorders_verdict_is_the_one_its_readers_reach_on_the_file(tmp_path, holes):
    """The recorder's Tally (row by row) and coverage_of on the CSV it wrote agree exactly: rows,
    missing samples, the longest gap and the verdict. A gap of 4 missing samples is 5 periods (bridged),
    5 missing is 6 (short)."""
    rng = np.random.default_rng(len(holes) * 7 + sum(a for a, _ in holes))
    rate, n = 200.0, 1000
    rows = _rows(rng, rate, n, holes)
    w = StreamWriter(tmp_path / "imu.csv", ("t_s", "device_time_s", "acc_z_g"))
    w.tally = Tally("imu.csv", rate, ("t_s", "device_time_s", "acc_z_g"))
    for r in rows:
        w.write(r)
    w.close()
    recorder = w.tally.coverage(n)
    t = read_signal(tmp_path / "imu.csv", time="t_s", signal="acc_z_g").t
    dev = read_signal(tmp_path / "imu.csv", time="t_s", signal="device_time_s").y
    reader = stream_coverage({"streams": {"imu.csv": {"expected_hz": rate, "expected_rows": n}}}, "imu.csv", t, dev)
    assert reader == recorder
    assert reader.missing == sum(length for _, length in holes)
    longest = max([length for _, length in holes] + [0]) + 1
    assert reader.longest_gap_s == pytest.approx(longest / rate, abs=2e-6)
    assert (reader.shortfall() is None) == (longest <= MAX_GAP_PERIODS and reader.missing <= 0.05 * n)


def test_a_sensor_without_a_clock_or_a_thermometer_and_a_laser_out_of_range(tmp_path):
    """Rows that lack the device clock and the temperature (a BWT901BLE) are samples, counted by
    period; a laser's empty distance (out of range) is a missing sample; the recorder and the readers
    agree on both."""
    cols = ("t_s", "device_time_s", "acc_x_g", "temp_c")
    w = StreamWriter(tmp_path / "imu.csv", cols)
    w.tally = Tally("imu.csv", 100.0, cols)
    for k in range(500):
        w.write((k / 100.0, None, 0.01 * k, None))
    w.close()
    cov = w.tally.coverage(500)
    assert (cov.rows, cov.missing, cov.clock, cov.shortfall()) == (500, 0, "period", None)
    sig = read_signal(tmp_path / "imu.csv", time="t_s", signal="acc_x_g")
    assert stream_coverage({"streams": {"imu.csv": {"expected_hz": 100.0, "expected_rows": 500}}}, "imu.csv",
                           sig.t) == cov
    w = StreamWriter(tmp_path / "laser_y.csv", ("t_s", "distance_mm"))
    w.tally = Tally("laser_y.csv", 100.0, ("t_s", "distance_mm"))
    for k in range(1000):
        w.write((k / 100.0, None if k % 40 == 0 else 100.0))     # 2.5 % out of range
    w.close()
    cov = w.tally.coverage(1000)
    # 25 polls out of range: 2.5 % of the rows empty (more than the 2 % every reader accepts), 2.5 % of
    # the samples missing (less than 5 %): short for the empty rows alone
    assert (cov.missing, cov.empty) == (25, 25)
    assert cov.shortfall() == "laser_y.csv has 25 rows of 1000 with an empty value (more than 2%: a sensor out of range?)"
    from olident.io.schemas import RECORDING
    (tmp_path / "run.json").write_text(json.dumps({"schema": RECORDING, "status": "degraded", "streams": {
        "laser_y.csv": {"rows": 1000, "expected_hz": 100.0, "expected_rows": 1000}}}))
    (tmp_path / "imu.csv").unlink()
    with pytest.raises(InputError, match="the recording lost them .* record it again") as exc:
        read_signal(tmp_path, signal="laser_y:distance_mm")    # more than 2 % empty: what happened, not "fix"
    assert "fix the file" not in str(exc.value)


def test_the_rule_counts_by_period_without_a_device_clock_and_says_why():
    rate = 100.0
    t = np.delete(np.arange(1000) / rate, np.arange(500, 507))      # 7 polls missed in a row: 80 ms
    cov = coverage_of("laser_y.csv", t, rate, 1000)
    assert (cov.clock, cov.missing, cov.rows) == ("period", 7, 993)
    why = cov.shortfall()
    assert why.startswith("laser_y.csv has a gap of 80 ms (8 periods")
    # a stream polled a little slow all along (4 % of polls missed, none in a row) is enough
    t = np.delete(np.arange(1000) / rate, np.arange(10, 1000, 25))
    assert coverage_of("laser_y.csv", t, rate, 1000).shortfall() is None
    # 6 % missed is not, and the reason counts them
    t = np.delete(np.arange(1000) / rate, np.arange(10, 1000, 16))
    assert "misses 6.2 % of its samples (62 of 1000, counted by period)" in coverage_of("l.csv", t, rate, 1000).shortfall()
    # no rate promised: nothing to hold the stream to
    assert coverage_of("l.csv", t, None, None).shortfall() is None


def test_a_wrapping_device_clock_misses_nothing():
    dev = np.r_[86399.990, 86399.995, 0.0, 0.005]     # midnight on the sensor's clock
    cov = coverage_of("imu.csv", np.arange(4) * 0.005, 200.0, 4, dev)
    assert cov.missing == 0 and cov.shortfall() is None


# -- analyze bridges what can be bridged, refuses the rest with what happened -----------------------

def _trial(tmp_path, drop_rows: slice | None):
    src = ROOT / "data" / "trajectory" / "original-1"
    folder = tmp_path / "trial"
    shutil.copytree(src, folder)
    run = json.loads((folder / "run.json").read_text())
    # as a current recorder writes it: each stream's promise (this bundled trial polled at 100 Hz)
    for name, st in run["streams"].items():
        t = read_signal(folder / name, time="t_s", signal="1").t
        rate = float(np.round(1.0 / np.median(np.diff(t))))      # 100 Hz for every stream of this trial
        st["expected_hz"], st["expected_rows"] = rate, int(round((t[-1] - t[0]) * rate)) + 1
    (folder / "run.json").write_text(json.dumps(run))
    if drop_rows is not None:
        lines = (folder / "joints.csv").read_text().splitlines(keepends=True)
        t = np.array([float(x.split(",")[0]) for x in lines[1:]])
        start = float(run["experiment"]["plan_start_s"])
        i0 = int(np.searchsorted(t, start + 0.5))     # inside the planned motion
        keep = lines[:1] + [ln for k, ln in enumerate(lines[1:]) if not (i0 + drop_rows.start <= k < i0 + drop_rows.stop)]
        (folder / "joints.csv").write_text("".join(keep))
    return folder


def test_analyze_bridges_a_short_gap_and_names_it(tmp_path):
    from olident.analysis.trial import load_trial
    trial = load_trial(_trial(tmp_path, slice(0, 3)))     # 3 polls lost: a 40 ms step at 100 Hz
    joints = trial.alignment["joints"]
    assert joints["bridged_gaps"] == 1 and joints["longest_gap_ms"] == pytest.approx(40, abs=3)
    assert joints["dropped_in_gaps"] == 0


def test_analyze_refuses_a_gap_it_cannot_bridge_saying_what_happened(tmp_path):
    from olident.analysis.trial import load_trial
    folder = _trial(tmp_path, slice(0, 7))                # 80 ms: more than 5 periods
    with pytest.raises(AnalysisError) as exc:
        load_trial(folder)
    msg = str(exc.value)
    assert "joints.csv has a gap of 80 ms" in msg and "record it again" in msg and "fix the file" not in msg
    # the very verdict the recorder would have reached on the same rows
    run = json.loads((folder / "run.json").read_text())
    t = read_signal(folder / "joints.csv", time="t_s", signal="theta2_deg").t
    assert stream_coverage(run, "joints.csv", t).shortfall() in msg


def test_fit_of_a_short_recording_says_so_in_its_warnings(tmp_path):
    folder = _trial(tmp_path, slice(0, 7))
    sig = read_signal(folder, signal="joints:theta2_deg")
    assert any("joints.csv has a gap of 80 ms" in w and "recorder's rule" in w for w in sig.warnings)


# -- the fakes keep their own schedule -------------------------------------------------------------

def test_a_fake_motor_integrates_over_real_elapsed_time_however_late_its_thread_runs():
    """A bank whose thread is held off for 0.3 s (a starved process) puts the shaft exactly where 0.3 s
    of motion takes it: the same 1 ms steps, computed late."""
    sv = Servo(0.0, max_speed_dps=120.0, bandwidth_hz=20.0)
    sv.mode, sv.target = "position", 30.0
    bank = ServoBank({1: sv})
    try:
        with bank.lock:          # the thread cannot step: as if this process got no CPU
            t0, start = bank.t, sv.angle      # (it may have stepped a few times before this)
            time.sleep(0.3)
            now = time.monotonic()
            bank.advance(now)
        assert now - ServoBank.STEP_S < bank.t <= now      # every step up to now, none beyond
        ref = Servo(start, max_speed_dps=120.0, bandwidth_hz=20.0)
        ref.mode, ref.target = "position", 30.0
        for _ in range(int(round((bank.t - t0) / ServoBank.STEP_S))):
            ref.step(ServoBank.STEP_S, 0.0)
        assert sv.angle == pytest.approx(ref.angle, abs=1e-9) and sv.angle > 20.0
    finally:
        bank.stop()


def test_a_frame_acts_when_it_reached_the_motor_not_when_its_thread_got_to_it():
    """0xB3's communication-loss stop is not tripped by a fake whose own thread was late: each frame
    counts from its time stamp on the bus."""
    from olident.protocols import rmd
    from olident.sim.devices import RmdMotors
    ch = f"late-{os.getpid()}-{time.monotonic_ns()}"
    motors = RmdMotors(ch, {1: 0.0})
    bus = can.Bus(interface="virtual", channel=ch)
    try:
        arb, data = rmd.command(1, rmd.CMD_COMM_TIMEOUT, 150)
        bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        time.sleep(0.1)
        with motors.bank.lock:       # the fake's threads are held off for 0.4 s while commands keep coming
            for _ in range(40):
                arb, data = rmd.position_command(1, 5.0, 60.0)
                bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
                time.sleep(0.01)
        t_last = time.monotonic()
        time.sleep(0.02)
        # well within 150 ms of the last frame: no trip, although the fake got to its frames 0.4 s late
        if time.monotonic() - t_last < 0.12:
            assert motors.servo(1).protection_trips == 0 and motors.servo(1).mode == "position"
        time.sleep(0.3)              # and now the commands have stopped for longer than 150 ms: it trips
        assert motors.servo(1).protection_trips == 1 and motors.servo(1).mode == "off"
    finally:
        bus.shutdown()
        motors.stop()


# -- the motors' bus served as socketcand serves one ------------------------------------------------

def test_socketcand_text_matches_the_protocol_documents_examples():
    """linux-can/socketcand doc/protocol.md: '< send 1AAAAAAA 2 1 F1 >' is ID 1AAAAAAA (extended), two
    bytes 01 F1; raw mode's '< frame 123 23.424242 … >' carries the data as one hex string, the form
    python-can's socketcand client parses."""
    m = parse_send("< send 1AAAAAAA 2 1 F1 >")
    assert (m.arbitration_id, m.is_extended_id, bytes(m.data)) == (0x1AAAAAAA, True, b"\x01\xf1")
    m = parse_send("< send 123 0 >")
    assert (m.arbitration_id, m.is_extended_id, bytes(m.data)) == (0x123, False, b"")
    assert parse_send("< send 123 3 11 22 >") is None            # the DLC says 3, two bytes came
    assert parse_send("< send 123 9 1 2 3 4 5 6 7 8 9 >") is None  # classic CAN has at most 8
    text = frame_text(can.Message(timestamp=23.424242, arbitration_id=0x123, data=b"\x11\x22\x33\x44",
                                  is_extended_id=False))
    assert text == b"< frame 123 23.424242 11223344 >"
    from can.interfaces.socketcand.socketcand import convert_ascii_message_to_can_message
    back = convert_ascii_message_to_can_message(text.decode())
    assert (back.arbitration_id, bytes(back.data), back.timestamp) == (0x123, b"\x11\x22\x33\x44", 23.424242)


def test_python_cans_socketcand_client_shares_one_bus_with_the_fakes():
    """python-can's own socketcand interface (an implementation independent of ours) opens the bus,
    sends to the devices and hears their replies and the other client's frames."""
    server = SocketcandBus("sim")
    a = can.Bus(interface="socketcand", channel="sim", host=server.host, port=server.port, tcp_tune=True)
    b = can.Bus(interface="socketcand", channel="sim", host=server.host, port=server.port, tcp_tune=True)
    try:
        time.sleep(0.1)
        a.send(can.Message(arbitration_id=0x141, data=bytes([0x92, 0, 0, 0, 0, 0, 0, 0]), is_extended_id=False))
        got = server.recv(2.0)
        assert got.arbitration_id == 0x141 and bytes(got.data) == bytes([0x92] + [0] * 7)
        heard = b.recv(2.0)       # the other client is on the same bus
        assert heard.arbitration_id == 0x141 and bytes(heard.data)[0] == 0x92
        t = time.time()
        server.send(can.Message(arbitration_id=0x241, data=bytes(range(8)), is_extended_id=False))
        for bus in (a, b):
            r = bus.recv(2.0)
            assert r.arbitration_id == 0x241 and bytes(r.data) == bytes(range(8))
            assert abs(r.timestamp - t) < 1.0      # stamped by the server on the wall clock, as socketcand does
        with pytest.raises(can.CanError):          # a bus the server does not have
            can.Bus(interface="socketcand", channel="can9", host=server.host, port=server.port)
    finally:
        a.shutdown()
        b.shutdown()
        server.shutdown()


# -- arrival times from the kernel -----------------------------------------------------------------

def test_a_late_read_still_gets_the_datagrams_arrival_time():
    listener = UdpListener("127.0.0.1", 0, "127.0.0.1")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if not listener.kernel_stamps:
            pytest.skip("no SO_TIMESTAMPNS on this system")
        # Linux switches receive time stamping on in a deferred work item (net_enable_timestamp): a
        # datagram in the first instants after the first such socket opens is stamped when read
        time.sleep(0.2)
        t_sent = time.monotonic()
        tx.sendto(b"x" * 54, ("127.0.0.1", listener.port))
        time.sleep(0.3)                       # the reading thread is held up
        t_arrival, data = listener.recv()
        # loopback delivers within the send call: the stamp is the arrival, not the read 300 ms later
        assert data == b"x" * 54 and t_sent - 1e-3 <= t_arrival <= t_sent + 0.05
        # and the kernel keeps at least 1 s of the sensor's full rate while nobody reads: 200 frames
        for _ in range(200):
            tx.sendto(b"y" * 54, ("127.0.0.1", listener.port))
        time.sleep(0.1)
        listener.sock.settimeout(0.05)
        kept = 0
        while listener.recv() is not None:
            kept += 1
        assert kept == 200
    finally:
        tx.close()
        listener.close()


# -- the drive never writes a row of empty cells -----------------------------------------------------

def test_a_command_without_every_answer_is_a_missing_sample_not_an_empty_row():
    from olident.acquisition.joints.drive import JointsDrive, _CommandLog
    rows, log = [], _CommandLog()

    class Spool:
        put = rows.append

    targets = {"theta2": 1.0, "theta3": 2.0}
    JointsDrive._keep(Spool, log, (0.5, targets), {"theta2": (0.5, 1.1, True), "theta3": (0.5, 2.1, True)})
    JointsDrive._keep(Spool, log, (0.51, targets), {"theta2": (0.51, 1.1, True), "theta3": (0.5, 2.1, False)})
    JointsDrive._keep(Spool, log, (0.52, targets), {"theta2": (0.52, math.nan, True)})
    assert rows == [(0.5, 1.1, 2.1, 1.0, 2.0)] and log.unanswered == 2


# -- the demo makes a degraded recording again ----------------------------------------------------------

def test_the_demo_records_a_degraded_run_again_and_says_so(tmp_path, monkeypatch):
    from olident.reporting import demo as demo_mod
    outcomes = iter(["degraded", "degraded", "complete"])
    made = []

    class Run:
        def __init__(self, folder, status):
            self.folder, self.status = folder, status
            self.run = {"reason": "laser_y.csv has a gap of 60 ms (6 periods; at most 5 can be bridged)"}

    def fake_record(folder, **how):
        assert not folder.exists()           # each try starts from an empty folder
        folder.mkdir()
        made.append(folder)
        return Run(folder, next(outcomes))

    said = []
    monkeypatch.setattr(demo_mod, "record", fake_record)
    assert demo_mod._recorded(said.append, tmp_path / "fv1", rig="sim") == tmp_path / "fv1"
    assert len(made) == 3 and len(said) == 2
    assert said[0].startswith("re-recording fv1 (1 of 3): it came out degraded: laser_y.csv has a gap of 60 ms")

    monkeypatch.setattr(demo_mod, "record", lambda folder, **how: (folder.mkdir(), Run(folder, "degraded"))[1])
    with pytest.raises(ReportError, match="came out degraded in 4 tries .* cannot keep the simulated rig's rates"):
        demo_mod._recorded(said.append, tmp_path / "fv2", rig="sim")


# -- a driven trial beside real load --------------------------------------------------------------------

LOAD = ["import numpy as n\na = n.random.rand(1500, 1500)\nwhile True:\n    a @ a\n"] * (os.cpu_count() or 1) \
    + ["while True:\n    pass\n"]


@pytest.mark.slow   # ~20 s of recording beside a machine-filling load; CI runs it with -m slow
def test_a_driven_trial_beside_matrix_products_and_a_busy_loop_is_complete_and_analysable(tmp_path):
    """One numpy matrix-product process per core and a pure-Python busy loop beside a trajectory trial
    on the simulated rig. Where the system grants SCHED_RR (root, CAP_SYS_NICE), the trial is complete
    (the drive's outcome ``completed``, no stream short by the rule) and analyze accepts it. Without
    it, the recorder and analyze must still agree: complete and accepted, or degraded and refused with
    the very shortfall run.json names. A degraded first trial is recorded once more (a VM's host can
    stop every thread at once); the second decides."""
    from olident.analysis.trial import load_trial
    plans = tmp_path / "plans"
    subprocess.run([sys.executable, "-m", "olident", "simulate", "--forcing", "newton", "--out", str(plans)],
                   check=True, capture_output=True, cwd=ROOT)
    load = [subprocess.Popen([sys.executable, "-c", code]) for code in LOAD]
    try:
        time.sleep(1.0)
        # a shared CI machine (a VM) can stop every thread for 100 ms or more at once: a degraded
        # first trial is recorded again once (as `olident demo` does); two in a row fail the test
        for attempt in (1, 2):
            out = tmp_path / f"t{attempt}"
            p = subprocess.run([sys.executable, "-m", "olident", "record", "--rig", "sim", "--experiment",
                                "trajectory", "--plan", str(plans / "adjust2.csv"), "--desired-from",
                                str(plans / "original.csv"), "--duration", "6.5", "--out", str(out)],
                               capture_output=True, text=True, cwd=ROOT, timeout=300)
            if json.loads((out / "run.json").read_text())["status"] == "complete":
                break
    finally:
        for q in load:
            q.kill()
            q.wait()
    run = json.loads((out / "run.json").read_text())
    realtime = all(v.get("policy") == "SCHED_RR" for v in (run.get("priority") or {"-": {}}).values())
    if realtime or run["status"] == "complete":
        assert run["status"] == "complete", (run.get("reason"), p.stderr[-500:])
        assert run["drive"]["state"] == "completed"
        assert load_trial(out).alignment["samples"] > 100
    else:
        assert run["status"] == "degraded", (run.get("reason"), p.stderr[-500:])
        with pytest.raises(AnalysisError) as exc:
            load_trial(out)
        assert str(exc.value).split(": ", 1)[1].split(" (")[0] in run["reason"]


@pytest.mark.slow   # a whole `olident record` process, ~6 s; CI runs it with -m slow
def test_a_ctrl_c_at_the_terminal_ends_the_recording_not_the_benchs_devices(tmp_path):
    """Ctrl-C reaches every process of the terminal's foreground group. The simulated rig's process is
    in a session of its own, so it outlives the recorder's shutdown and reports what it delivered."""
    import signal
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "olident", "record", "--rig", "sim", "--duration", "30", "--out",
                          str(out)], cwd=ROOT, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:      # until rows are being written
            run = out / "run.json"
            if run.exists() and (out / "imu.csv").exists() and (out / "imu.csv").stat().st_size > 2000:
                break
            time.sleep(0.1)
        os.killpg(p.pid, signal.SIGINT)          # what the terminal does on Ctrl-C
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    doc = json.loads((out / "run.json").read_text())
    assert p.returncode == 130 and doc["status"] == "interrupted", err[-400:]
    sent = doc["simulated_devices"]["imu_frames_sent"]
    assert isinstance(sent, int) and sent > 0     # the rig was still there to say what it sent


def test_the_rig_process_is_in_its_own_session_and_outlives_a_sigint():
    from olident import rigs
    from olident.sim.process import RigProcess
    rig = RigProcess(rigs.load("sim"), imu_port=9)
    try:
        assert os.getsid(rig.proc.pid) != os.getsid(0)       # a terminal's Ctrl-C does not reach it
        os.kill(rig.proc.pid, __import__("signal").SIGINT)  # and one sent to it is ignored
        time.sleep(0.3)
        assert rig.proc.poll() is None and rig.control("angles")["ok"] is True
    finally:
        got = rig.stop()
    assert got["stopped"] is True and rig.proc.poll() is not None


def test_the_demo_does_not_record_again_after_ctrl_c_or_a_failure(tmp_path, monkeypatch):
    from olident.reporting import demo as demo_mod

    class Run:
        def __init__(self, folder, status):
            self.folder, self.status, self.run = folder, status, {"reason": "No space left on device"}

    for status, raised in (("interrupted", KeyboardInterrupt), ("failed", ReportError)):
        tries = []
        monkeypatch.setattr(demo_mod, "record", lambda folder, s=status, **how: (tries.append(folder), Run(folder, s))[1])
        with pytest.raises(raised):
            demo_mod._recorded(lambda msg: None, tmp_path / status, rig="sim")
        assert len(tries) == 1     # once: a Ctrl-C is the user's, a full disk is not the machine's load


def test_a_socketcand_server_gone_is_an_error_not_a_spinning_thread():
    """python-can's client would read a closed connection as 'no frame yet' for ever; olident's bus
    turns it into a CanError at once (CPU time of the thread measured: a spin would use the whole wait)."""
    from olident.acquisition.devices.can_joints import CanBus
    server = SocketcandBus("sim")
    bus = CanBus("socketcand", "sim", {"host": server.host, "port": server.port, "tcp_tune": True}).open()
    try:
        server.shutdown()
        time.sleep(0.1)
        cpu = time.thread_time()
        with pytest.raises(can.CanError, match="closed the connection"):
            for _ in range(5):
                bus.recv(0.2)
        assert time.thread_time() - cpu < 0.1
    finally:
        bus.shutdown()


def _in_a_thread(fn):
    out = {}
    t = threading.Thread(target=lambda: out.update(got=fn(), nice=os.getpriority(
        os.PRIO_PROCESS, threading.get_native_id())))
    t.start()
    t.join(5)
    return out


def test_without_sched_rr_a_thread_gets_the_lowest_nice_it_may_and_says_so(monkeypatch):
    from olident.common import realtime

    def refused(*_a):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(realtime.os, "sched_setscheduler", refused)
    out = _in_a_thread(realtime.raise_priority)
    got = out["got"]
    assert got["policy"] == "normal" and "CAP_SYS_NICE" in got["why"]
    # what is reported is what the thread has, and it never goes past the target or up
    assert got["nice"] == out["nice"] and realtime.NICE_TARGET <= got["nice"] <= os.getpriority(
        os.PRIO_PROCESS, 0)
    monkeypatch.setenv("OLIDENT_REALTIME", "0")
    off = _in_a_thread(realtime.raise_priority)["got"]
    assert off["policy"] == "normal" and off["why"] == "OLIDENT_REALTIME=0"
