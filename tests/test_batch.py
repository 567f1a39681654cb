"""olident fit in batch: worker processes and a Dask cluster give the same fits as one process;
the table has its fixed columns and equals the per-file fits; a bad record does not stop the
others; groups by a run.json field give their aggregates and the trend of k against the load."""
import json
import shutil

import numpy as np
import pytest

import olident
from olident.identify import batch
from .conftest import ROOT, SAMPLES


def per_file(paths, **kw):
    return [olident.fit(str(p), **kw) for p in paths]


def test_the_table_of_a_parallel_batch_equals_the_per_file_fits(tmp_path, run_cli):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,acc_z_g\n0,1\n0.005,1\n")          # two samples: no decay to fit
    inputs = [*SAMPLES[:3], bad, SAMPLES[3]]
    code, _, err = run_cli("fit", *inputs, "--mass", 6.6, "--jobs", 2, "--table", tmp_path / "t.csv")
    assert code == 1 and "1 of 5 input(s) could not be fitted" in err   # the bad one, reported; the others fitted
    import pandas as pd
    table = pd.read_csv(tmp_path / "t.csv", keep_default_na=False, na_values=[""])
    assert tuple(table.columns) == batch.TABLE_COLUMNS
    assert list(table["input"]) == [str(p) for p in inputs]   # input order, as given
    want = per_file([*SAMPLES[:3], SAMPLES[3]], mass_kg=6.6)
    good = table[table["error"].isna()]
    assert len(good) == 4 and table.loc[3, "error"].startswith(str(bad))
    for (_, row), r in zip(good.iterrows(), want):
        for q in batch.QUANTITIES:   # %.10g in the file: 1e-9 relative
            assert row[q] == pytest.approx(r.params[q].value, rel=1e-9)
            assert row[f"{q}_stderr"] == pytest.approx(r.params[q].stderr, rel=1e-9)
        assert row["window_start_s"] == pytest.approx(r.window.start_s, rel=1e-9)
        assert row["n_warnings"] == len(r.warnings) and row["signal"] == r.signal


def test_the_table_written_row_by_row_is_the_table_written_at_once(tmp_path, run_cli):
    """The CLI's table goes to disk as records are fitted; its bytes are those of write_table on the
    finished batch (pandas, %.10g, empty for none), a refused record's row included."""
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,acc_z_g\n0,1\n0.005,1\n")
    inputs = [SAMPLES[0], bad, SAMPLES[1]]
    code, _, _ = run_cli("fit", *inputs, "--table", tmp_path / "rows.csv")
    assert code == 1
    batch.write_table(batch.table_rows(olident.fit_many(inputs)), tmp_path / "once.csv")
    assert (tmp_path / "rows.csv").read_bytes() == (tmp_path / "once.csv").read_bytes()


def test_an_interrupted_batch_keeps_the_rows_fitted_so_far(tmp_path, run_cli, monkeypatch):
    """Ctrl-C during the third record: exit 130, and the table holds the first two rows (not a
    hidden .part file, not nothing)."""
    real, calls = batch.table_row, []

    def row_then_interrupt(kind, value, label):
        calls.append(label)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(kind, value, label)
    monkeypatch.setattr(batch, "table_row", row_then_interrupt)
    code, _, err = run_cli("fit", *SAMPLES[:4], "--table", tmp_path / "t.csv")
    assert code == 130 and "the 2 of 4 record(s) fitted so far" in err
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[1].startswith(str(SAMPLES[0])) and lines[2].startswith(str(SAMPLES[1]))
    assert not list(tmp_path.glob(".*.part"))


def test_worker_processes_give_the_one_process_result_in_input_order():
    paths = [*SAMPLES, *SAMPLES[:2]]   # repeated records are separate entries
    one = olident.fit_many(paths, mass_kg=6.6, jobs=1)
    two = olident.fit_many(paths, mass_kg=6.6, jobs=2)
    assert [r.input for r in two.runs] == [str(p) for p in paths]
    for a, b in zip(one.runs, two.runs):
        assert a.params["k"].value == b.params["k"].value and a.params["zeta"].value == b.params["zeta"].value
    assert one.aggregate == two.aggregate


def test_parquet_table_keeps_the_columns_and_types(tmp_path):
    import pyarrow.parquet as pq
    fs = olident.fit_many(SAMPLES[:2])   # no mass: k and c columns stay empty
    batch.write_table(batch.table_rows(fs), tmp_path / "t.parquet")
    t = pq.read_table(tmp_path / "t.parquet")
    assert tuple(t.column_names) == batch.TABLE_COLUMNS
    assert t.column("k").null_count == 2 and t.column("omega_n").null_count == 0
    assert str(t.schema.field("omega_n").type) == "double"


def make_recording(folder, csv, load_kg):
    """A Recording holding a decay CSV as its IMU stream, with the test weight in run.json."""
    folder.mkdir(parents=True)
    shutil.copy(csv, folder / "imu.csv")
    run = json.loads((ROOT / "data" / "trajectory" / "original-1" / "run.json").read_text())
    run["experiment"] = {"kind": "free-vibration", "load_kg": load_kg}
    run["streams"] = {"imu.csv": {"rows": 1}}
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def test_group_by_a_run_json_field_gives_each_load_its_aggregate_and_the_trend(tmp_path, run_cli):
    loads = (4.0, 6.6, 9.0)
    folders = [make_recording(tmp_path / f"fv-{m:g}-{i}", SAMPLES[i], m) for m in loads for i in range(2)]
    code, out, err = run_cli("fit", tmp_path, "--group-by", "experiment.load_kg", "--json", "--jobs", 1,
                             "--plot", tmp_path / "trend.png")
    assert code == 0, err
    doc = json.loads(out)[-1]
    assert doc["kind"] == "groups" and doc["numeric"] and [g["value"] for g in doc["groups"]] == list(loads)
    assert all(g["n_runs"] == 2 for g in doc["groups"]) and (tmp_path / "trend.png").stat().st_size > 5000
    # the same decays at another mass: ωn is the same, so k = m·ωn² grows by ωn² per kg, exactly
    runs = per_file([SAMPLES[0], SAMPLES[1]])
    w2 = np.mean([r.params["omega_n"].value ** 2 for r in runs])
    trend = doc["trend"]["k"]
    assert trend["slope"] == pytest.approx(w2, rel=1e-3)
    assert abs(doc["trend"]["zeta"]["slope"]) < 1e-9         # ζ does not depend on the mass given
    assert len(folders) == 6


def test_group_by_a_file_name_pattern(tmp_path, run_cli):
    for i, s in enumerate(SAMPLES[:4]):
        shutil.copy(s, tmp_path / f"span{1 + i % 2}_run{i}.csv")
    code, out, err = run_cli("fit", tmp_path, "--group-by", r"span(\d)", "--mass", 6.6)
    assert code == 0, err
    assert "groups by span(\\d)" in out and "trend of k" in out      # the key reads as a number: a trend
    code, out, _ = run_cli("fit", tmp_path, "--group-by", r"(span\d)", "--mass", 6.6, "--json")
    doc = json.loads(out)[-1]
    assert [(g["value"], g["n_runs"]) for g in doc["groups"]] == [("span1", 2), ("span2", 2)]
    assert not doc["numeric"] and "trend" not in doc
    code, _, err = run_cli("fit", tmp_path, "--group-by", "span(", "--mass", 6.6)
    assert code == 2 and "not a regular expression" in err


def test_inputs_expand_folders_and_patterns(tmp_path):
    sub = tmp_path / "a" / "b"
    sub.mkdir(parents=True)
    for s in SAMPLES[:2]:
        shutil.copy(s, sub / s.name)
    (sub / ".hidden.csv").write_text("t,y\n")
    rec = make_recording(tmp_path / "rec", SAMPLES[2], 6.6)
    got = batch.expand_inputs([tmp_path])
    assert got == [str(rec), str(sub / SAMPLES[0].name), str(sub / SAMPLES[1].name)]
    assert batch.expand_inputs([str(tmp_path / "a" / "**" / "*.csv")]) == got[1:]
    from olident.errors import InputError
    with pytest.raises(InputError, match="matches no file"):
        batch.expand_inputs([str(tmp_path / "*.tdms")])


def test_bad_batch_options(run_cli, tmp_path):
    (tmp_path / "file").write_text("x")
    for args, words in ((["--jobs", "0"], "jobs must be a whole number"),
                        (["--table", tmp_path / "t.xlsx"], "must end in .csv or .parquet"),
                        (["--table", tmp_path / "file" / "t.csv"], "cannot write"),   # refused before fitting
                        (["--group-by", ""], "not empty"),
                        (["--group-by", r"span\d"], "needs exactly one group")):
        code, _, err = run_cli("fit", SAMPLES[0], *args)
        assert code == 2 and words in err, err
        assert "fitting" not in err


@pytest.mark.slow
def test_a_dask_local_cluster_gives_the_local_result():
    distributed = pytest.importorskip("distributed")
    paths = [*SAMPLES, SAMPLES[0]]
    local = olident.fit_many(paths, mass_kg=6.6, jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        remote = olident.fit_many(paths, mass_kg=6.6, scheduler=cluster.scheduler_address)
    assert [r.input for r in remote.runs] == [r.input for r in local.runs]
    for a, b in zip(local.runs, remote.runs):
        for q in batch.QUANTITIES:
            assert a.params[q].value == b.params[q].value
    assert remote.aggregate == local.aggregate
