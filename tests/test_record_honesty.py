"""run.json says what happened and nothing more: complete, degraded, interrupted (any termination
signal), failed (a full disk, with every row before it whole); one recorder per folder."""
import errno
import json
import signal
import threading

import pytest

from olident import rigs
from olident.acquisition import storage as rec_mod
from olident.acquisition.recorder import Recorder
from olident.acquisition.record import build_devices, record
from olident.errors import RecordError

from .test_record import start_recorder, wait_for_rows


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow)])   # 4 s each
def test_termination_signals_end_the_run_like_ctrl_c(tmp_path, sig):
    out = tmp_path / "r"
    proc = start_recorder(out)
    wait_for_rows(out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=15)
    assert proc.returncode == 130, err
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "interrupted" and run["reason"] == sig.name   # it used to stay at "recording"
    for stream, s in run["streams"].items():
        assert len((out / stream).read_text().splitlines()) == s["rows"] + 1


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_a_device_short_of_its_rate_makes_the_run_degraded(tmp_path):
    # the simulated Wi-Fi loses every second datagram: half the IMU's 200 Hz promise arrives
    cfg = rigs.load("sim")
    cfg["noise"]["udp_drop_every"] = 2
    devices, sim = build_devices(cfg, tmp_path)
    assert devices[0].expected_hz == 200
    try:
        status = Recorder(tmp_path, devices, {}).run(2.0, status_line=False)
    finally:
        sim.stop()
    run = json.loads((tmp_path / "run.json").read_text())
    imu = run["streams"]["imu.csv"]
    assert status == run["status"] == "degraded" and "imu.csv misses" in run["reason"]
    assert imu["expected_rows"] > 300 and imu["rows"] < 0.7 * imu["expected_rows"]
    # counted on the sensor's own clock: every second frame of its clock is missing (±10 %: the ends)
    assert imu["missing_by"] == "device clock"
    assert 0.4 < imu["missing"] / (imu["rows"] + imu["missing"]) < 0.6
    assert "laser_x.csv misses" not in run["reason"]   # the devices that kept their rate are not blamed for it


def _record_on_sim(folder, seconds: float = 10.0):
    """A Recorder run on the simulated rig's devices into ``folder``: (its status, its run.json)."""
    devices, sim = build_devices(rigs.load("sim"), folder)
    try:
        status = Recorder(folder, devices, {}).run(seconds, status_line=False)
    finally:
        sim.stop()
    return status, json.loads((folder / "run.json").read_text())


def test_a_full_disk_fails_the_run_and_keeps_every_whole_row(tmp_path, monkeypatch):
    # ENOSPC injected into the one system call rows go through, once a stream has 2 kB: the run
    # ends as failed with the reason, every stream ends on a whole row
    real = rec_mod.StreamWriter.os_write

    def full(fd, data):
        import os
        if os.fstat(fd).st_size > 2048:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data[: max(1, len(data) // 2)])   # short writes on the way, as disks do

    monkeypatch.setattr(rec_mod.StreamWriter, "os_write", staticmethod(full))
    status, run = _record_on_sim(tmp_path)
    assert status == run["status"] == "failed" and "No space left" in run["reason"]
    assert run["duration_s"] < 8          # it stopped, it did not record on into nothing
    for stream, s in run["streams"].items():
        text = (tmp_path / stream).read_text()
        assert text.endswith("\n") and len(text.splitlines()) == s["rows"] + 1, stream


def test_a_full_disk_under_python_cans_buffered_writer_still_leaves_can_csv_on_a_whole_row(tmp_path, monkeypatch):
    """can.csv is python-can's CSVWriter, through a buffered text file: on a full disk a flush lands
    part of its buffer, then fails. Faked as such a flush (a partial row reaching the file, then
    ENOSPC) after 200 frames. Before: can.csv ended mid-row. Now the run fails with the reason and
    can.csv is cut back to its last whole row, every row of it the writer's 7 fields."""
    import can.io.csv as can_csv
    real = can_csv.CSVWriter.on_message_received
    count = {"n": 0}

    def on_message_received(self, msg):
        count["n"] += 1
        if count["n"] > 200:
            self.file.write(repr(msg.timestamp) + ",0x14")   # a part of the buffer reaches the disk
            self.file.flush()
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, msg)

    monkeypatch.setattr(can_csv.CSVWriter, "on_message_received", on_message_received)
    status, run = _record_on_sim(tmp_path)
    assert status == run["status"] == "failed" and "can.csv" in run["reason"], run.get("reason")
    raw = (tmp_path / "can.csv").read_bytes()
    assert raw.endswith(b"\n")
    lines = raw.decode().splitlines()
    assert len(lines) > 100 and all(len(line.split(",")) == 7 for line in lines), lines[-3:]


def test_a_disk_too_full_for_run_json_still_gets_the_true_one_from_the_space_set_aside(tmp_path, monkeypatch):
    """The disk fills: rows fail, and so does every run.json write, as long as the space set aside at
    the start is held. Before: run.json stayed "recording", a 0-byte run.json.tmp was left. Now the
    reserve is freed for the last write: run.json says failed, and no .tmp or reserve is left."""
    import pathlib
    real_os_write, real_write_text = rec_mod.StreamWriter.os_write, pathlib.Path.write_text
    full = {"on": False}

    def rows(fd, data):
        import os
        if os.fstat(fd).st_size > 2048:
            full["on"] = True
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_os_write(fd, data)

    def write_text(self, text, *a, **kw):
        if full["on"] and self.name == "run.json.tmp":
            reserved = (self.parent / ".run.json.reserve").exists()
            full["reserved"] = full.get("reserved") or reserved
            if reserved or not full["reserved"]:           # room again only once a reserve was freed
                real_write_text(self, "", *a, **kw)        # created, then no room for a byte
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_write_text(self, text, *a, **kw)

    monkeypatch.setattr(rec_mod.StreamWriter, "os_write", staticmethod(rows))
    monkeypatch.setattr(pathlib.Path, "write_text", write_text)
    status, run = _record_on_sim(tmp_path)
    assert status == run["status"] == "failed" and "No space left" in run["reason"]
    assert not (tmp_path / "run.json.tmp").exists() and not (tmp_path / ".run.json.reserve").exists()


def test_a_stop_signal_whose_exception_a_library_swallowed_still_ends_the_run_interrupted(tmp_path):
    """SIGTERM in the first instants raises KeyboardInterrupt wherever the main thread is; a library
    with a bare except (opening a port or a socket) may swallow it. The signal is noted too, and the
    recorder ends the run at once: "interrupted", not a full run that says "complete"."""
    from olident.common import stopping
    stopping.ask("SIGTERM")
    try:
        status, run = _record_on_sim(tmp_path)
    finally:
        stopping.clear()
    assert status == run["status"] == "interrupted" and run["reason"] == "SIGTERM"
    assert run["duration_s"] < 2


def test_a_folder_holding_only_a_dead_recorders_lock_is_not_refused(tmp_path, run_cli):
    """A recorder killed in its first instants leaves its lock file and nothing else; the next
    record into that folder goes ahead (a live recorder still holds the lock and is refused)."""
    out = tmp_path / "r"
    out.mkdir()
    (out / ".olident-record.lock").write_text("12345\n")
    code, _, err = run_cli("record", "--rig", "sim", "--duration", 1, "--out", out)
    assert code == 0, err
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_a_second_recorder_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "r"
    first = threading.Thread(target=record, args=(out,), kwargs={"duration_s": 3.0})
    first.start()
    try:
        deadline = threading.Event()
        for _ in range(100):
            if (out / "imu.csv").exists():
                break
            deadline.wait(0.05)
        with pytest.raises(RecordError, match="another recorder is writing into this folder"):
            record(out, duration_s=1.0, force=True)
    finally:
        first.join(15)
    run = json.loads((out / "run.json").read_text())
    assert run["status"] in ("complete", "degraded")
    rows = (out / "imu.csv").read_text().splitlines()
    assert len(rows) == run["streams"]["imu.csv"]["rows"] + 1   # not interleaved with a second writer


def test_the_live_status_shows_one_line_per_device_and_gaps_reach_run_json(tmp_path, capsys):
    import io

    from rich.console import Console

    from olident.acquisition.status import StatusBoard
    table = StatusBoard.table(12.3, 60, [("imu", 199.5, 200.0, 2460, 0, 3, "acc_z 1.001 g"),
                                         ("laser_x", 61.0, 100.0, 700, 4, 0, "12.30 mm")])
    out = io.StringIO()
    Console(file=out, width=120, color_system=None).print(table)
    text = out.getvalue()
    assert "recording 12.3 s of 60 s" in text
    assert [ln.split()[0] for ln in text.splitlines()[2:4]] == ["imu", "laser_x"]   # one line per device
    assert "199.5" in text and "acc_z 1.001 g" in text and "12.30 mm" in text
    # quiet when not asked (stderr not a terminal): nothing but run.json
    cfg = rigs.load("sim")
    devices, sim = build_devices(cfg, tmp_path)
    try:
        Recorder(tmp_path, devices, {}).run(1.5, status_line=False)
    finally:
        sim.stop()
    assert capsys.readouterr().err == ""
    run = json.loads((tmp_path / "run.json").read_text())
    assert all("gaps" in s for s in run["streams"].values())


def test_a_stream_that_cannot_be_created_fails_the_run_in_run_json(tmp_path, run_cli):
    # a folder named imu.csv where the stream must go: nothing can be recorded, and run.json (the
    # folder is writable) says "failed" with the reason instead of being absent; fit says why
    out = tmp_path / "r"
    (out / "imu.csv").mkdir(parents=True)
    code, _, err = run_cli("record", "--rig", "sim", "--duration", "1", "--out", out, "--force")
    assert code == 1 and "cannot create the streams" in err and "Errno" not in err
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "failed" and "cannot create the streams" in run["reason"] and run["streams"] == {}
    code, _, err = run_cli("fit", out)
    assert code == 1 and "failed before any row was written" in err


def test_when_not_even_run_json_can_be_written_the_error_says_so(tmp_path):
    # a folder where neither the stream nor run.json can be created (folders in their place: the
    # same on every machine, root or not): the error says that no run.json was written
    out = tmp_path / "r"
    (out / "imu.csv").mkdir(parents=True)
    (out / "run.json.tmp").mkdir()
    cfg = rigs.load("sim")
    devices, sim = build_devices(cfg, tmp_path)
    try:
        with pytest.raises(OSError, match="no run.json could be written"):
            Recorder(out, devices, {}).run(1.0, status_line=False)
    finally:
        sim.stop()
    assert not (out / "run.json").exists()


def test_host_times_that_repeat_fall_back_to_the_sensors_clock(tmp_path):
    # frames bunched into one TCP read share a host time; the fit uses the device clock then, and says so
    import numpy as np

    import olident
    from olident.io.recording import IMU_COLUMNS, write_csv

    from .conftest import ROOT, SAMPLES
    src = olident.read(str(SAMPLES[0]))
    t_host = np.round(src.t / 0.02) * 0.02          # host stamps in 20 ms steps: frames share them
    cols = {c: np.zeros(src.t.size) for c in IMU_COLUMNS}
    cols.update({"t_s": t_host, "device_time_s": 36000.0 + src.t, "acc_z_g": src.y})
    folder = tmp_path / "rec"
    folder.mkdir()
    write_csv(folder / "imu.csv", cols, float_format="%.9f")
    run = json.loads((ROOT / "data" / "trajectory" / "original-1" / "run.json").read_text())
    run["experiment"] = {"kind": "free-vibration", "load_kg": 6.6}
    run["streams"] = {"imu.csv": {"rows": int(src.t.size)}}
    (folder / "run.json").write_text(json.dumps(run))
    r = olident.fit(str(folder))
    ref = olident.fit(str(SAMPLES[0]), mass_kg=6.6)
    assert r.params["omega_n"].value == pytest.approx(ref.params["omega_n"].value, rel=1e-6)
    assert any("device_time_s is used instead" in w for w in r.warnings)


@pytest.mark.slow   # a recorder process per instant, ~3 s each; CI runs it with -m slow
@pytest.mark.parametrize("after_s", [0.2, 0.8, 1.6])
def test_a_sigterm_in_the_first_instants_leaves_no_folder_or_a_run_json_that_says_interrupted(tmp_path, after_s):
    """Killed while the stage loads, the profile is read or the rig starts: before, only the lock file
    was left, and the next record there was refused as "not empty". Now: no folder at all, or a
    run.json that says interrupted; and the next record into it goes ahead."""
    import subprocess
    import sys
    import time

    from .conftest import ROOT
    out = tmp_path / "r"
    p = subprocess.Popen([sys.executable, "-m", "olident", "record", "--rig", "sim", "--duration", "5", "--out",
                          str(out)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "Traceback" not in err, err[-500:]
    if (out / "run.json").exists():
        assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    else:
        assert not out.exists() or not [f for f in out.iterdir() if f.name != ".olident-record.lock"]
        again = subprocess.run([sys.executable, "-m", "olident", "record", "--rig", "sim", "--duration", "1",
                                "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert again.returncode == 0, again.stderr[-500:]


@pytest.mark.parametrize("content, kept", [
    (b"a,b\n1,2\n3,", b"a,b\n1,2\n"),             # part of a row cut
    (b"a,b\n1,2\n", b"a,b\n1,2\n"),               # already whole: untouched
    (b"no newline at all", b""),                  # not one whole row
    (b"h\n" + b"x" * 200_000, b"h\n"),            # the partial row longer than the block read back
])
def test_cut_to_whole_rows_keeps_up_to_the_last_newline_only(tmp_path, content, kept):
    from olident.acquisition.storage import cut_to_whole_rows
    f = tmp_path / "s.csv"
    f.write_bytes(content)
    assert cut_to_whole_rows(f, block=4096) == len(content) - len(kept)
    assert f.read_bytes() == kept
