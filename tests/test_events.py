"""Free decays in a long log: every plucked decay found, none invented, each inside its own
interval; decays cut by the next excitation or by a gap said to be truncated and not fitted past
it; the log read a chunk at a time, with the rows held bounded by the chunk size."""
import numpy as np
import pytest

from olident.identify import events as ev
from olident.io.recording import write_csv

F, ZETA, FS = 2.0, 0.01, 50.0
WN = 2 * np.pi * F / np.sqrt(1 - ZETA ** 2)


def make_log(starts, hours=1.5, gap=None, seed=3):
    """A log with decays plucked at ``starts`` [s] on a drifting 1 g offset, 30-odd dB of noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, hours * 3600, 1 / FS)
    y = 1.0 + 1e-6 * t + rng.normal(0, 0.002, t.size)
    amps = rng.uniform(0.1, 0.4, len(starts))
    for s0, a in zip(starts, amps):
        m = t >= s0
        tau = t[m] - s0
        y[m] += a * np.exp(-ZETA * WN * tau) * np.cos(2 * np.pi * F * tau)
    if gap is not None:
        keep = ~((t > gap[0]) & (t < gap[1]))
        t, y = t[keep], y[keep]
    return t, y


# 14 separate decays, and 3 plucks 10 s after the one before (their predecessors are cut short)
STARTS = sorted([60.0 + 300.0 * i for i in range(14)] + [370.0, 1570.0, 3370.0])
CUT = {360.0, 1560.0, 3360.0}   # the decays the next pluck interrupts (10 s later)


def check_found(found, starts, cut=CUT):
    assert len(found) == len(starts), [round(e.start_s, 1) for e in found]
    for e, s0, nxt in zip(found, starts, starts[1:] + [np.inf]):
        # inside its own interval: after its pluck (past the block holding the peak), before the next one
        # within 5 periods of the pluck: past the blocks holding the excitation's peak
        assert s0 <= e.start_s <= s0 + 5 / F and e.end_s < nxt, (e, s0, nxt)
        assert e.truncated == (s0 in cut), (e, s0)
        if s0 in cut:
            assert e.ended == "excitation" and e.end_s <= nxt
        else:   # a complete decay lasts until it is within twice the noise: about 30 s here
            assert e.ended == "noise" and 15 < e.end_s - e.start_s < 60


def test_every_decay_is_found_and_none_invented():
    t, y = make_log(STARTS)
    found, floor = ev.find_events(t, y)
    check_found(found, STARTS)
    # the floor is the noise in the line's band (an octave either side of 2 Hz, of white noise up to
    # 25 Hz: about √(3/25) = 0.35 of its sd 0.002), quantiled low (10 %) over one-period blocks
    assert 0.05 * 0.002 < floor < 0.35 * 0.002


def test_a_log_read_in_chunks_gives_the_same_events_with_bounded_rows(tmp_path, monkeypatch):
    t, y = make_log(STARTS)
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    monkeypatch.setattr(ev, "CHUNK_ROWS", 7919)     # chunks cut through decays, a prime so they drift
    got = ev.scan(p)
    check_found(got["events"], STARTS)
    assert got["samples"] == t.size
    # memory: never more than a chunk plus the decay carried over from the chunk before
    longest = max(e.end_s - e.start_s for e in got["events"]) * FS + 2 * FS / F
    assert got["max_held"] <= 7919 + longest


def test_fitted_events_recover_the_line_and_truncated_ones_stop_at_the_next_pluck(tmp_path, run_cli):
    t, y = make_log(STARTS[:6])
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    doc = ev.fit_events(p, mass_kg=6.6)
    rows = doc["events"]
    assert len(rows) == 6 and not any(r["error"] for r in rows)
    for r in rows:   # each estimate within 5 of its own standard errors of the truth
        assert abs(r["omega_n"] - WN) < 5 * r["omega_n_stderr"] and abs(r["zeta"] - ZETA) < 5 * r["zeta_stderr"]
        assert r["k"] == pytest.approx(6.6 * r["omega_n"] ** 2, rel=1e-9)
    cut = next(r for r in rows if r["ended"] == "excitation")
    assert cut["end_s"] < 370.0                       # not fitted past the next pluck
    code, out, err = run_cli("fit", p, "--events", "--mass", 6.6, "--table", tmp_path / "ev.csv", "--jobs", 1)
    assert code == 0, err
    assert "6 free decay(s)" in out and "excitation (truncated)" in out
    import pandas as pd
    table = pd.read_csv(tmp_path / "ev.csv")
    assert tuple(table.columns) == ev.EVENT_COLUMNS and len(table) == 6


def test_a_gap_cuts_the_decay_it_falls_in():
    t, y = make_log([60.0, 400.0], hours=0.25, gap=(70.0, 130.0))   # the sensor restarts 10 s into a decay
    got = ev.scan_arrays(t, y)
    assert [e.ended for e in got["events"]] == ["gap", "noise"] and got["gaps"] == 1
    assert got["events"][0].end_s < 70.0


def test_a_quiet_log_has_no_events(tmp_path, run_cli):
    rng = np.random.default_rng(0)
    t = np.arange(0, 600, 1 / FS)
    y = 1 + 0.002 * rng.normal(size=t.size) + 0.01 * np.sin(2 * np.pi * F * t)   # a steady hum, no decay
    found, _ = ev.find_events(t, y, period_s=1 / F)
    assert found == []


def test_noise_alone_gives_no_event_whatever_the_seed():
    # a Welch peak of pure noise used to set a 10 ms "period" and turn noise into thousands of decays
    for seed in range(6):
        rng = np.random.default_rng(seed)
        t = np.arange(120_000) / 200.0
        got = ev.scan_arrays(t, 0.01 * rng.standard_normal(t.size))
        assert got["events"] == [] and got["period_s"] is None


def test_a_pluck_just_before_a_chunk_edge_and_a_quiet_first_chunk(tmp_path, monkeypatch):
    monkeypatch.setattr(ev, "CHUNK_ROWS", 50_000)                 # 1000 s at 50 Hz a chunk
    starts = [2500.0, 2998.6, 3600.0]                              # the second 1.4 s before row 150,000
    t, y = make_log(starts, hours=1.25)
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    got = ev.scan(p)
    assert [round(e.start_s) for e in got["events"]] == [round(e.start_s) for e in ev.scan_arrays(t, y)["events"]]
    check_found(got["events"], starts, cut=set())


@pytest.mark.parametrize("edge_s", [0.05, 0.3, 0.55])
def test_a_pluck_in_the_last_block_of_a_chunk_is_carried_into_the_next(tmp_path, monkeypatch, edge_s):
    """The excitation still rising in a chunk's last one-period block (a pluck a fraction of a period
    before the edge): its decay is in the next chunk. Found there as in the whole log, never an
    index past the chunk's end (which a day-long log at a million rows a chunk met)."""
    monkeypatch.setattr(ev, "CHUNK_ROWS", 50_000)                 # 1000 s at 50 Hz a chunk
    starts = [400.0, 1000.0 - edge_s, 1600.0]
    t, y = make_log(starts, hours=0.6)
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    got = ev.scan(p)
    check_found(got["events"], starts, cut=set())
    whole = ev.scan_arrays(t, y)["events"]
    # the chunk's blocks start elsewhere than the whole log's: the start may move by one block (a period)
    assert len(whole) == 3 and all(abs(a.start_s - b.start_s) <= 1 / F for a, b in zip(got["events"], whole))


def test_a_noise_burst_is_not_reported_as_a_decay(tmp_path):
    t, y = make_log([300.0, 900.0], hours=0.4)
    rng = np.random.default_rng(9)
    burst = (t > 600) & (t < 601)
    y[burst] += rng.normal(0, 0.5, burst.sum())
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    rows = ev.fit_events(p)["events"]
    decays = [r for r in rows if r["ended"] != "not a decay"]
    assert len(decays) == 2 and all(s0 <= r["start_s"] <= s0 + 5 / F for r, s0 in zip(decays, (300.0, 900.0)))
    assert all(r["error"] for r in rows if r["ended"] == "not a decay")


@pytest.mark.parametrize("shift", [-1, 0, 1])
def test_an_event_ending_exactly_on_a_chunk_boundary_is_found_as_in_the_whole_log(tmp_path, monkeypatch, shift):
    """The chunk size set so that a decay's end (as the whole log finds it) falls on the chunk's
    last row, or one row either side: the same events, none lost, none doubled, no index past the end."""
    starts = [300.0, 900.0, 1500.0]
    t, y = make_log(starts, hours=0.6)
    whole = ev.scan_arrays(t, y)["events"]
    end_row = int(np.searchsorted(t, whole[0].end_s))
    monkeypatch.setattr(ev, "CHUNK_ROWS", end_row + 1 + shift)
    p = tmp_path / "log.csv"
    write_csv(p, {"t_s": t, "acc_z_g": y}, float_format="%.7f")
    got = ev.scan(p)["events"]
    check_found(got, starts, cut=set())
    assert all(abs(a.start_s - b.start_s) <= 1 / F for a, b in zip(got, whole))
