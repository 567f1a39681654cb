"""`olident devices`: finds a WT901WIFI sending to this computer and drafts a profile from it.
The fake sensor sends on loopback only, 100 frames/s for about a second."""
import json
import socket
import threading
import time

from olident import rigs
from olident.protocols import witmotion as wm
from olident.acquisition.discover import discover, draft_profile

ID = "WT5500007991"


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fake_sensor(port, seconds, rate=100.0):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    frame = wm.encode_wifi_frame(ID, (26, 1, 1, 0, 0, 0, 5), (0, 0, 1), (0, 0, 0), (0, 0, 0))
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < seconds:
        s.sendto(frame, ("127.0.0.1", port))
        n += 1
        time.sleep(max(0.0, t0 + n / rate - time.monotonic()))
    s.close()


def test_discover_hears_the_sensor_and_drafts_a_valid_profile(tmp_path):
    port = free_port()
    th = threading.Thread(target=fake_sensor, args=(port, 1.6), daemon=True)
    th.start()
    time.sleep(0.1)
    found = discover(listen_s=1.2, bind="127.0.0.1", port=port)
    th.join(5)
    assert len(found.imus) == 1
    m = found.imus[0]
    assert m["address"] == "127.0.0.1" and m["device_ids"] == [ID]
    assert 60 < m["rate_hz"] < 110          # 100 frames/s sent; the shared machine may delay some
    assert isinstance(found.serial, list) and isinstance(found.can, list)
    out = draft_profile(found, tmp_path / "drafted.toml")
    cfg = rigs.load(out)                     # the draft passes the profile schema
    assert cfg["imu"]["sensor"] == "127.0.0.1" and cfg["imu"]["device_id"] == ID
    assert cfg["imu"]["bind"] == "127.0.0.1" and cfg["imu"]["port"] == port
    assert "WT55" in found.report() or ID in found.report()


def test_devices_command_without_listening(run_cli, tmp_path):
    code, out, err = run_cli("devices", "--listen", 0, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) == {"serial", "can", "imus", "listened"} and doc["listened"] is None
    code, _, err = run_cli("devices", "--listen", 100)
    assert code == 2 and "--listen" in err
