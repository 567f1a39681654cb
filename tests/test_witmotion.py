"""WitMotion framings decoded to docs/hardware.md §1's documented values; streams with garbage and
arbitrary splits give back every valid frame; commands are the documented bytes."""
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from olident.protocols import witmotion as wm
from olident.io.recording import read_signal


def hand_wifi_frame(acc=(2048, -2048, 4096), gyro=(16384, 0, -16384), mag=(1024, 0, 0),
                    angle=(16384, -8192, 0), temp=2512, batt=395, rssi=-40, ver=7,
                    clock=(23, 7, 28, 12, 59, 59, 1)):
    """Built byte by byte from the documented offsets, independently of the encoder."""
    f = bytearray(54)
    f[0:12] = b"WT5500001234"
    f[12:18] = bytes(clock[:6])
    struct.pack_into("<H", f, 18, clock[6])
    for off, words in ((20, acc), (26, gyro), (32, mag), (38, angle)):
        struct.pack_into("<3h", f, off, *words)
    struct.pack_into("<4h", f, 44, temp, batt, rssi, ver)
    f[52:54] = b"\r\n"
    return bytes(f)


def test_wifi_frame_decodes_to_documented_scales():
    s = wm.decode_wifi_frame(hand_wifi_frame())
    assert s.acc_g == (1.0, -1.0, 2.0)                       # raw/32768·16 g
    assert s.gyro_dps == (1000.0, 0.0, -1000.0)              # raw/32768·2000 °/s
    assert s.angle_deg == (90.0, -45.0, 0.0)                 # raw/32768·180 °
    assert s.temp_c == pytest.approx(25.12) and s.extra["battery_V"] == pytest.approx(3.95)
    assert s.extra["mag_uT"][0] == pytest.approx(100.0)      # raw·100/1024 µT
    assert s.extra["device_id"] == "WT5500001234" and s.extra["date"] == (2023, 7, 28)
    assert s.device_time_s == pytest.approx(12 * 3600 + 59 * 60 + 59.001)
    assert wm.encode_wifi_frame("WT5500001234", (23, 7, 28, 12, 59, 59, 1), (1, -1, 2), (1000, 0, -1000),
                                (90, -45, 0), 25.12, (100, 0, 0), 3.95, -40, 7) == hand_wifi_frame()


def test_wifi_payload_may_contain_crlf():
    # 0x0A0D as an acceleration word puts "\r\n" inside the payload: the parser must not split there
    frame = hand_wifi_frame(acc=(0x0A0D, 0x0A0D, 0))
    assert b"\r\n" in frame[20:52]
    p = wm.Wt901WifiParser()
    got = p.feed(frame + frame) + p.flush()
    assert len(got) == 2 and got[0].acc_g[0] == pytest.approx(0x0A0D * 16 / 32768)


def test_wifi_bad_trailer_or_clock_is_rejected():
    bad = bytearray(hand_wifi_frame())
    bad[53] = 0x00
    assert wm.decode_wifi_frame(bytes(bad)) is None
    assert wm.decode_wifi_frame(hand_wifi_frame(clock=(23, 13, 1, 0, 0, 0, 0))) is None  # month 13
    assert wm.decode_wifi_frame(hand_wifi_frame(clock=(0, 0, 0, 0, 0, 0, 0))) is not None  # clock not set


def test_wired_packets():
    acc = bytes([0x55, 0x51, 0x00, 0x08, 0x00, 0xF8, 0x00, 0x10, 0xC4, 0x09])
    acc += bytes([sum(acc) & 0xFF])
    pkt = wm.decode_packet(acc)
    assert pkt.kind == "acc" and pkt.values == (1.0, -1.0, 2.0, 25.0)  # 0x09C4 = 2500 → 25.00 °C
    assert wm.encode_packet("acc", acc[2:10]) == acc
    corrupt = acc[:10] + bytes([(acc[10] + 1) & 0xFF])
    assert wm.decode_packet(corrupt) is None
    p = wm.Wt901Parser()
    angle = wm.encode_packet("angle", (16384, 0, -16384, 3))
    got = p.feed(b"\x00\x12" + corrupt + acc + wm.encode_packet("gyro", (16384, 0, 0, 0)) + angle)
    assert len(got) == 1 and got[0].acc_g == (1.0, -1.0, 2.0) and got[0].gyro_dps[0] == 1000.0
    assert got[0].angle_deg == (90.0, 0.0, -90.0) and p.rejected_bytes > 0


def test_ble_frame():
    f = b"\x55\x61" + struct.pack("<9h", 2048, 0, -2048, 0, 16384, 0, 0, 0, 16384)
    p = wm.BleParser()
    assert p.feed(f) == []          # no checksum: a frame waits for what follows it…
    (s,) = p.flush()                # …or for the end of the stream
    assert s.acc_g == (1.0, 0.0, -1.0) and s.gyro_dps[1] == 1000.0 and s.angle_deg[2] == 90.0
    assert wm.encode_ble_frame((1, 0, -1), (0, 1000, 0), (0, 0, 90)) == f


def test_commands_are_the_documented_bytes():
    assert wm.UNLOCK == bytes.fromhex("FFAA6988B5")
    assert wm.SAVE == bytes.fromhex("FFAA000000")
    assert wm.wifi_rate(200) == bytes.fromhex("FFAA680500")      # docs/hardware.md: FF AA 68 05 00 = 200 Hz
    assert wm.wired_rate(200) == bytes.fromhex("FFAA030B00") and wm.wired_rate(10) == bytes.fromhex("FFAA030600")
    assert wm.CALIBRATE_ACC_START == bytes.fromhex("FFAA010100")
    assert wm.read_register(0x03) == bytes.fromhex("FFAA270300")
    assert wm.wifi_set_time(2023, 7, 28, 12, 59, 59, 1) == b"WTTIME:20230728125959001\r\n"
    assert wm.wifi_send_to("192.168.4.2") == b"WIT192.168.4.2\r\n"
    with pytest.raises(ValueError):
        wm.wifi_rate(500)


# -- property tests: garbage and splits ------------------------------------------------------------

words = st.integers(-32768, 32767)


def no_header(header_byte):
    # Garbage without the sync byte: a header inside garbage could fake a frame (with probability
    # 1/256 for the checksummed wired packets, always for the unchecked BLE frame): a protocol limit.
    return st.binary(max_size=40).map(lambda b: bytes(x for x in b if x != header_byte))


def interleave_and_split(frames, garbage, cuts):
    stream = b"".join(g + f for g, f in zip(garbage, frames)) + garbage[-1]
    pts = sorted({min(c, len(stream)) for c in cuts})
    return stream, [stream[a:b] for a, b in zip([0] + pts, pts + [len(stream)])]


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_wifi_datagrams_return_every_frame_after_any_garbage(data):
    # over UDP a datagram ends where the sensor's frame ends: each frame counts at the datagram's
    # end, whatever garbage came before it
    n = data.draw(st.integers(1, 6))
    frames = [hand_wifi_frame(acc=tuple(data.draw(st.lists(words, min_size=3, max_size=3))),
                              angle=tuple(data.draw(st.lists(words, min_size=3, max_size=3)))) for _ in range(n)]
    garbage = [data.draw(no_header(ord("W"))) for _ in range(n)]
    p = wm.Wt901WifiParser()
    got = [s for g, f in zip(garbage, frames) for s in p.feed(g + f, boundary=True)]
    assert [s.acc_g for s in got] == [wm.decode_wifi_frame(f).acc_g for f in frames]
    assert p.rejected_bytes == sum(map(len, garbage)) and not p.buf


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_wifi_byte_stream_returns_every_frame_however_the_reads_cut_it(data):
    # over TCP or a capture file there are no message ends: a frame counts when the next header
    # follows it (or the stream ends), so back-to-back frames after any leading garbage all count
    n = data.draw(st.integers(1, 6))
    frames = [hand_wifi_frame(acc=tuple(data.draw(st.lists(words, min_size=3, max_size=3)))) for _ in range(n)]
    lead = data.draw(no_header(ord("W")))
    stream = lead + b"".join(frames)
    pts = sorted({min(c, len(stream)) for c in data.draw(st.lists(st.integers(0, 400), max_size=8))})
    p = wm.Wt901WifiParser()
    got = [s for a, b in zip([0] + pts, pts + [len(stream)]) for s in p.feed(stream[a:b])] + p.flush()
    assert [s.acc_g for s in got] == [wm.decode_wifi_frame(f).acc_g for f in frames]
    assert p.rejected_bytes == len(lead)


def test_a_truncated_wifi_fragment_is_no_sample_and_keeps_the_frame_after_it():
    # a 20-byte fragment then a whole frame whose magnetometer word is 0D 0A: the 54 bytes from the
    # fragment's start pass the trailer and clock checks, and only the next-header rule tells
    # them apart from a frame; without it the fragment became a sample and the real frame was lost
    good = hand_wifi_frame(mag=(0x0A0D, 0, 0), acc=(0, 0, 2048))
    fragment = good[:20]
    assert wm.decode_wifi_frame((fragment + good)[:54]) is not None   # the trailer check alone is fooled
    for boundary in (False, True):
        p = wm.Wt901WifiParser()
        got = p.feed(good + fragment + good + good, boundary=boundary) + p.flush()
        assert len(got) == 3 and all(s.acc_g == (0.0, 0.0, 1.0) for s in got)
        assert p.rejected_bytes == 20


def test_a_wifi_frame_followed_by_garbage_on_a_byte_stream_is_refused():
    p = wm.Wt901WifiParser()
    f = hand_wifi_frame()
    assert p.feed(f + b"xyzw" + f) == [] and p.flush() != []   # the first one cannot be vouched for
    assert p.rejected_bytes == 54 + 4


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_wired_stream_returns_every_packet(data):
    n = data.draw(st.integers(1, 8))
    kinds = data.draw(st.lists(st.sampled_from(["acc", "gyro", "angle", "time", "mag"]), min_size=n, max_size=n))
    frames = [wm.encode_packet(k, tuple(data.draw(st.lists(words, min_size=4, max_size=4)))) for k in kinds]
    garbage = [data.draw(no_header(0x55)) for _ in range(n + 1)]
    stream, chunks = interleave_and_split(frames, garbage, data.draw(st.lists(st.integers(0, 200), max_size=8)))
    p = wm.Wt901Parser()
    got = [pk for c in chunks for pk in p.feed_packets(c)]
    assert len(got) == n and p.packets == n
    assert p.rejected_bytes + len(p.buf) == sum(map(len, garbage))


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_ble_stream_returns_every_frame(data):
    # BLE frames carry no checksum: a frame counts when the next header follows it or the stream
    # ends there, so frames come back to back after any leading garbage, however the reads cut them
    n = data.draw(st.integers(1, 6))
    frames = [b"\x55\x61" + struct.pack("<9h", *data.draw(st.lists(words, min_size=9, max_size=9))) for _ in range(n)]
    stream = data.draw(no_header(0x55)) + b"".join(frames)
    pts = sorted({min(c, len(stream)) for c in data.draw(st.lists(st.integers(0, 200), max_size=8))})
    p = wm.BleParser()
    got = [s for a, b in zip([0] + pts, pts + [len(stream)]) for s in p.feed(stream[a:b])] + p.flush()
    assert len(got) == n


def test_a_ble_frame_missing_a_byte_before_a_lone_header_byte_is_no_sample():
    # a serial read returns the next frame's first byte alone: "the read ended here" must not
    # vouch for the damaged frame before it
    good = wm.encode_ble_frame((0, 0, 1), (0, 0, 0), (-178.8, 2.0, 31.0))
    damaged = good[:7] + good[8:]
    p = wm.BleParser()
    got = p.feed(damaged + good[:1]) + p.feed(good[1:]) + p.feed(good) + p.flush()
    assert len(got) == 2 and all(abs(s.angle_deg[2] - 31.0) < 0.01 for s in got)


def test_a_truncated_ble_fragment_is_no_sample_and_keeps_the_frame_after_it():
    good = [wm.encode_ble_frame((0, 0, 1), (0, 0, 0), (-178.8, 0, 0)) for _ in range(3)]
    fragment = good[0][:12]                      # a notification cut short
    p = wm.BleParser()
    got = p.feed(good[0] + fragment + good[1] + good[2]) + p.flush()
    assert len(got) == 3                         # the three real frames, nothing built from the fragment
    assert all(abs(s.angle_deg[0] + 178.8) < 0.01 and abs(s.acc_g[2] - 1) < 1e-3 for s in got)


@pytest.mark.parametrize("fmt,pattern", [("wt901wifi", b"WT55"), ("wt901wifi", b"\x55"), ("bwt901ble", b"\x55\x61"),
                                         ("bwt901ble", b"\x55"), ("wt901", b"\x55\x51")])
def test_parsers_touch_each_byte_a_bounded_number_of_times(fmt, pattern):
    # adversarial input (repeated headers, all 0x55): decode attempts grow linearly with the
    # input, at most one per byte; the old WT901WIFI parser rescanned its buffer per header (1.35 s
    # for 64 kB). Timing belongs in benchmarks/parse_scale.py; this counts the work instead
    calls = {"n": 0}
    p = wm.PARSERS[fmt]()
    if hasattr(p, "decode"):
        real = p.decode
        def counting(frame):
            calls["n"] += 1
            return real(frame)
        p.decode = counting
    data = pattern * (64000 // len(pattern))
    for i in range(0, len(data), 4096):
        p.feed(data[i:i + 4096])
    assert calls["n"] <= len(data)
    assert len(p.buf) < 64          # nothing piles up


@settings(max_examples=150, deadline=None)
@given(blob=st.binary(max_size=600), fmt=st.sampled_from(sorted(wm.PARSERS)))
def test_random_bytes_never_raise(blob, fmt):
    p = wm.PARSERS[fmt]()
    p.feed(blob[: len(blob) // 2])
    p.feed(blob[len(blob) // 2:])


# -- olident decode ---------------------------------------------------------------------------------

def test_decode_a_wifi_capture_into_imu_csv(run_cli, tmp_path):
    frames = b"".join(hand_wifi_frame(acc=(0, 0, 2048 + i), clock=(23, 7, 28, 12, 0, 0, 5 * i)) for i in range(50))
    raw = tmp_path / "capture.bin"
    raw.write_bytes(b"junk" + frames + b"\x00\x01")
    code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--out", tmp_path / "imu.csv")
    assert code == 0, err
    # the last frame is followed by two stray bytes, not a header: nothing vouches that it is whole
    assert "49 samples" in err and "(60 rejected)" in err
    sig = read_signal(tmp_path / "imu.csv")  # the imu.csv schema: acc_z_g is found by default
    assert sig.signal_column == "acc_z_g"
    np.testing.assert_allclose(sig.t, np.arange(49) * 0.005, atol=1e-9)
    np.testing.assert_allclose(sig.y, (2048 + np.arange(49)) * 16 / 32768, atol=1e-6)


def test_decode_refuses_what_it_cannot_time_or_find(run_cli, tmp_path):
    raw = tmp_path / "w.bin"
    raw.write_bytes(b"".join(wm.encode_packet("acc", (0, 0, 2048, 0)) + wm.encode_packet("angle", (0, 0, 0, 0))
                             for _ in range(10)))
    code, _, err = run_cli("decode", "--format", "wt901", raw, "--out", tmp_path / "o.csv")
    assert code == 1 and "--rate" in err
    code, _, err = run_cli("decode", "--format", "wt901", raw, "--rate", 100, "--out", tmp_path / "o.csv")
    assert code == 0
    code, _, err = run_cli("decode", "--format", "bwt901ble", raw, "--out", tmp_path / "o.csv")
    assert code == 1 and "no bwt901ble frame" in err


def test_decode_streams_to_csv_and_matches_the_in_memory_decode(tmp_path, monkeypatch):
    from olident.acquisition import decode as dec
    monkeypatch.setattr(dec, "CHUNK", 1000)   # many chunks, frames cut across them
    frames = b"".join(hand_wifi_frame(acc=(0, 0, 2048 + i), clock=(23, 7, 28, 12, 0, i // 200, 5 * (i % 200)))
                      for i in range(300))
    raw = tmp_path / "cap.bin"
    raw.write_bytes(b"junk" + frames)
    cols, n = dec.decode_capture(raw, "wt901wifi")
    got = dec.decode_to_csv(raw, "wt901wifi", tmp_path / "imu.csv")
    assert got == n and n["samples"] == 300 and n["clock"] == "device"
    sig = read_signal(tmp_path / "imu.csv")
    np.testing.assert_allclose(sig.t, cols["t_s"], atol=1e-6)
    np.testing.assert_allclose(sig.t, np.arange(300) * 0.005, atol=1e-6)
    with pytest.raises(wm_errors().DecodeError, match="is a folder"):
        dec.decode_to_csv(raw, "wt901wifi", tmp_path)
    assert not (tmp_path / "imu.csv.part").exists()


def wm_errors():
    from olident import errors
    return errors


def decode_in_chunks(stream: bytes, fmt: str, chunk: int) -> tuple[list, list, int]:
    """What `olident decode` makes of ``stream`` read ``chunk`` bytes at a time (reads that cut
    through frames): its value rows, device times and the rejected bytes counted at the end."""
    import tempfile
    from olident.acquisition import decode as dec
    with tempfile.TemporaryDirectory() as d:
        raw = Path(d) / "cap.bin"
        raw.write_bytes(stream)
        old = dec.CHUNK
        dec.CHUNK = chunk
        try:
            blocks = list(dec._blocks(raw, fmt))
        finally:
            dec.CHUNK = old
    return ([v for b in blocks for v in b[0]], [t for b in blocks for t in b[1]], blocks[-1][2] if blocks else 0)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data())
def test_the_vectorised_wifi_decode_finds_exactly_the_parsers_frames(data):
    # the fast path of `olident decode` must agree frame for frame with the streaming parser the
    # recorder uses, on frames mixed with garbage, truncated frames and reads cut anywhere
    n = data.draw(st.integers(1, 8))
    frames = [hand_wifi_frame(acc=tuple(data.draw(st.lists(words, min_size=3, max_size=3))),
                              clock=(23, 7, 28, 12, 0, i, 5)) for i in range(n)]
    pieces = []
    for f in frames:
        pieces.append(data.draw(st.binary(max_size=30)))
        if data.draw(st.booleans()):
            pieces.append(f[:data.draw(st.integers(1, 53))])    # a truncated copy first
        pieces.append(f)
    stream = b"".join(pieces)
    parser = wm.Wt901WifiParser()
    want = [(s.device_time_s, s.acc_g) for s in parser.feed(stream) + parser.flush()]
    vals, dev, _ = decode_in_chunks(stream, "wt901wifi", data.draw(st.integers(60, 400)))
    got = [(dv, tuple(v[:3])) for v, dv in zip(vals, dev)]
    assert len(got) == len(want)
    for (dg, ag), (dw, aw) in zip(got, want):
        assert dg == pytest.approx(dw) and ag == pytest.approx(aw)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_the_vectorised_ble_decode_finds_exactly_the_parsers_frames(data):
    # the same agreement for the BWT901BLE's unchecked 55 61 frames, whose payload may hold 55 61
    n = data.draw(st.integers(1, 8))
    frames = [b"\x55\x61" + struct.pack("<9h", *data.draw(st.lists(words, min_size=9, max_size=9))) for _ in range(n)]
    pieces = []
    for f in frames:
        pieces.append(data.draw(st.binary(max_size=12)))
        if data.draw(st.booleans()):
            pieces.append(f[:data.draw(st.integers(1, 19))])    # a truncated copy first
        pieces.append(f)
    stream = b"".join(pieces)
    parser = wm.BleParser()
    want = [s.angle_deg + s.acc_g for s in parser.feed(stream) + parser.flush()]
    vals, _, rejected = decode_in_chunks(stream, "bwt901ble", data.draw(st.integers(24, 200)))
    got = [tuple(v[6:9]) + tuple(v[:3]) for v in vals]
    assert len(got) == len(want)
    np.testing.assert_allclose(np.array(got).reshape(-1, 6), np.array(want).reshape(-1, 6), atol=1e-9)
    assert rejected == len(stream) - 20 * len(want)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_the_vectorised_wired_decode_makes_exactly_the_parsers_samples(data):
    # wired WT901 packets with checksums, in any order of kinds, with garbage and truncated packets
    # between them: the array decoder of `olident decode` must give the streaming parser's samples
    # (a sample per angle packet from the latest acc, gyro and time before it, across chunk cuts)
    kinds = data.draw(st.lists(st.sampled_from(["acc", "gyro", "angle", "time", "mag"]), min_size=1, max_size=14))
    pieces = []
    for k in kinds:
        if k == "time":
            body = bytes([26, 12, 14, data.draw(st.integers(0, 23)), data.draw(st.integers(0, 59)),
                          data.draw(st.integers(0, 59))]) + struct.pack("<H", data.draw(st.integers(0, 999)))
        else:
            body = tuple(data.draw(st.lists(words, min_size=4, max_size=4)))
        pkt = wm.encode_packet(k, body)
        pieces.append(data.draw(st.binary(max_size=8)))
        if data.draw(st.booleans()):
            pieces.append(pkt[:data.draw(st.integers(1, 10))])
        pieces.append(pkt)
    stream = b"".join(pieces)
    parser = wm.Wt901Parser()
    want = [(np.nan if s.device_time_s is None else s.device_time_s, *s.acc_g, *s.gyro_dps, *s.angle_deg, s.temp_c)
            for s in parser.feed(stream)]
    vals, dev, _ = decode_in_chunks(stream, "wt901", data.draw(st.integers(12, 120)))
    got = [(dv, *v) for v, dv in zip(vals, dev)]
    assert len(got) == len(want)
    if want:
        np.testing.assert_allclose(np.array(got, float), np.array(want, float), atol=1e-9)


def test_decode_keeps_the_capture_bounds_the_rate_and_says_why_the_clock_fails(run_cli, tmp_path):
    frames = [hand_wifi_frame(clock=(23, 7, 28, 12, 0, 0, 5 * i)) for i in range(60)]
    frames[30], frames[31] = frames[31], frames[30]           # one reordered datagram
    raw = tmp_path / "cap.bin"
    raw.write_bytes(b"".join(frames))
    code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--out", raw)
    assert code == 1 and "is the capture itself" in err and raw.stat().st_size == 60 * 54
    code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--out", tmp_path / "o.csv")
    assert code == 1 and "1 step(s) back or repeated, the first at sample 31" in err
    for rate in ("1e-13", "1e7"):   # times beyond what imu.csv holds, or all 0.000000
        code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--out", tmp_path / "o.csv", "--rate", rate)
        assert code == 2 and "--rate must be a sample rate from 0.01 to 10000 Hz" in err
    code, _, err = run_cli("decode", "--format", "wt901wifi", raw, "--out", tmp_path / "o.csv", "--rate", 200)
    assert code == 0 and (tmp_path / "o.csv").stat().st_mode & 0o044   # readable by the lab, not 0600


def test_wifi_frame_status_as_one_value_or_its_fields():
    args = ("WT5500001234", (23, 7, 28, 12, 59, 59, 1), (1, -1, 2), (1000, 0, -1000), (90, -45, 0))
    st = wm.WifiStatus(temp_c=25.12, mag_uT=(100, 0, 0), battery_V=3.95, rssi=-40, version=7)
    assert wm.encode_wifi_frame(*args, st) == hand_wifi_frame()
    assert wm.encode_wifi_frame(*args, 25.12, (100, 0, 0), battery_V=3.95, version=7) == hand_wifi_frame()
    assert wm.encode_wifi_frame(*args) == wm.encode_wifi_frame(*args, wm.WifiStatus())
    with pytest.raises(TypeError, match="tempc"):
        wm.encode_wifi_frame(*args, tempc=20.0)
