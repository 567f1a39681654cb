"""What an adversarial review of the recorder and its readers found, each pinned by a test."""
import json
import os
import shutil
import signal
import time

import pytest

import olident
from olident import rigs
from olident.acquisition.devices.imu import ImuStream
from olident.acquisition.recorder import Recorder
from olident.errors import OlidentError, RecordError

from .conftest import ROOT
from .test_record import start_recorder, wait_for_rows

TRIAL = ROOT / "data" / "trajectory" / "original-1"


def test_decode_never_replaces_a_fifo_or_device_it_is_pointed_at(run_cli, tmp_path):
    from olident.protocols import witmotion as wm
    raw = tmp_path / "cap.bin"
    raw.write_bytes(wm.encode_wifi_frame("WT5500000001", (26, 1, 1, 0, 0, 0, 5), (0, 0, 1), (0, 0, 0), (0, 0, 0)) * 20)
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--rate", 200, "--out", fifo)
    assert code == 1 and "not a regular file" in err
    assert not fifo.is_file() and fifo.exists()      # still the FIFO
    keep = tmp_path / "imu.csv.part"
    keep.write_text("the user's own file")
    assert run_cli("decode", "--format", "wt901wifi", raw, "--rate", 200, "--out", tmp_path / "imu.csv")[0] == 0
    assert keep.read_text() == "the user's own file"


@pytest.mark.slow   # a 4 s recording in a subprocess; CI runs it with -m slow
def test_a_second_signal_during_shutdown_does_not_leave_run_json_at_recording(tmp_path):
    out = tmp_path / "r"
    proc = start_recorder(out)
    wait_for_rows(out)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=20)
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "interrupted" and run["reason"] == "SIGTERM"
    assert len((out / "imu.csv").read_text().splitlines()) == run["streams"]["imu.csv"]["rows"] + 1


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_force_removes_the_previous_runs_streams_and_readers_trust_only_listed_ones(tmp_path):
    out = tmp_path / "r"
    olident.record(out, duration_s=1.5)
    cfg = rigs.load("sim")
    prof = tmp_path / "noimu.toml"
    prof.write_text(rigs.text("sim")[0].split("[imu]")[0] + "[laser_y]\nport = \"sim\"\nrate_hz = 100\n"
                    + rigs.text("sim")[0].split("# the simulation itself")[1])
    assert "imu" not in rigs.load(prof) and cfg["imu"]
    olident.record(out, rig=prof, duration_s=1.5, force=True)
    assert not (out / "imu.csv").exists()            # the old IMU stream went with the old run
    shutil.copy(ROOT / "data" / "free-vibration" / "run1.csv", out / "imu.csv")   # planted afterwards
    sig = olident.read(out)
    assert sig.signal_column == "distance_mm"        # the planted imu.csv is not this run's stream


def test_a_device_that_delivered_nothing_is_never_complete(tmp_path):
    dev = ImuStream("imu", "tcp", bind="127.0.0.1", port=0, sensor="127.0.0.1")
    dev.expected_hz = 0.2                             # 0.2 Hz over 1 s promises "0 rows"
    status = Recorder(tmp_path, [dev], {}).run(1.0, status_line=False)
    run = json.loads((tmp_path / "run.json").read_text())
    assert status == "degraded" and "delivered no row" in run["reason"]


def test_a_stream_or_run_json_linked_from_outside_is_refused(tmp_path):
    d = tmp_path / "rec"
    shutil.copytree(TRIAL, d)
    outside = tmp_path / "elsewhere.csv"
    shutil.move(d / "imu.csv", outside)
    os.symlink(outside, d / "imu.csv")
    with pytest.raises(OlidentError, match="outside the Recording folder"):
        olident.fit(d)
    e = tmp_path / "rec2"
    shutil.copytree(TRIAL, e)
    shutil.move(e / "run.json", tmp_path / "other.json")
    os.symlink(tmp_path / "other.json", e / "run.json")
    with pytest.raises(OlidentError, match="outside the Recording folder"):
        olident.read(e)


@pytest.mark.parametrize("content", ['{"pid": ' + "9" * 5000 + '}', "[" * 100000 + "]" * 100000,
                                     '{"status": "recording", "pid": 1000000000000000000000000000000}'])
def test_pathological_run_json_is_a_clear_error(tmp_path, content):
    d = tmp_path / "rec"
    shutil.copytree(TRIAL, d)
    (d / "run.json").write_text(content)
    with pytest.raises(OlidentError):
        olident.read(d)


def test_analyze_with_a_null_rig_is_a_clear_error(tmp_path):
    d = tmp_path / "rec"
    shutil.copytree(TRIAL, d)
    run = json.loads((d / "run.json").read_text())
    run["rig"] = None
    (d / "run.json").write_text(json.dumps(run))
    with pytest.raises(OlidentError, match="geometry"):
        olident.analyze([d])


def test_devices_port_out_of_range_and_a_sensor_name_are_refused(run_cli, tmp_path):
    code, _, err = run_cli("devices", "--listen", 0, "--port", 70000)
    assert code == 2 and "port must be" in err
    prof = tmp_path / "p.toml"
    prof.write_text(rigs.text("sim")[0].replace('sensor = "127.0.0.1"', 'sensor = "localhost"'))
    with pytest.raises(RecordError, match="not an IP address"):
        olident.record(tmp_path / "r", rig=prof, duration_s=1)
