"""run.json says what happened and nothing more: complete, degraded, interrupted (any termination
signal), failed (a full disk, with every row before it whole); one recorder per folder."""
import errno
import json
import signal
import threading

import pytest

from olident import rigs
from olident.acquisition import recorder as rec_mod
from olident.acquisition.recorder import Recorder
from olident.acquisition.session import build_devices, record
from olident.errors import RecordError

from .test_record import start_recorder, wait_for_rows


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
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
    assert status == run["status"] == "degraded" and "imu delivered" in run["reason"]
    assert imu["expected_rows"] > 300 and imu["rows"] < 0.7 * imu["expected_rows"]
    assert "laser_x" not in run["reason"]   # the devices that kept their rate are not blamed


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
    cfg = rigs.load("sim")
    devices, sim = build_devices(cfg, tmp_path)
    try:
        status = Recorder(tmp_path, devices, {}).run(10.0, status_line=False)
    finally:
        sim.stop()
    run = json.loads((tmp_path / "run.json").read_text())
    assert status == run["status"] == "failed" and "No space left" in run["reason"]
    assert run["duration_s"] < 8          # it stopped, it did not record on into nothing
    for stream, s in run["streams"].items():
        text = (tmp_path / stream).read_text()
        assert text.endswith("\n") and len(text.splitlines()) == s["rows"] + 1, stream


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
