"""``railvib study`` (railvib.cli.study.main), called directly: the JSON contract, the
files it writes, bad input."""
import csv
import json

import numpy as np
import pytest

from railvib.prediction.mobility import Mobility
from railvib.cli.study import main
from railvib.prediction.study import parse_grid


def test_json_rows_and_files(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["--speeds", "20,40", "--heights", "1,2", "--json", "--out", str(out), "--workers", "2",
                 "--samples", "10"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = doc["rows"]
    receivers = ["track_edge/z", "sidewalk/z", "foundation/z", "building_13m/z"]  # the default site's
    assert len(rows) == 2 * 2 * len(receivers)
    assert set(rows[0]) == {"speed_kmh", "height_mm", "receiver", "ppv_mm_s", "vdb", "kb_fmax", "dominant_frequency_hz",
                            "ppv_mm_s_low", "ppv_mm_s_high", "kb_fmax_low", "kb_fmax_high", "vdb_low", "vdb_high",
                            "largest_source"}
    assert doc["interval"] == {"confidence": 0.9, "samples": 10}
    for r in rows:
        assert 0 < r["ppv_mm_s_low"] < r["ppv_mm_s_high"] and 0 < r["kb_fmax_low"] < r["kb_fmax_high"]
        assert r["vdb_low"] < r["vdb_high"]
        # the draws are the same at both heights (same seed): a step twice as high, a higher interval
        if r["height_mm"] == 2.0:
            one = next(q for q in rows if q["height_mm"] == 1.0 and q["speed_kmh"] == r["speed_kmh"]
                       and q["receiver"] == r["receiver"])
            assert r["ppv_mm_s_low"] > one["ppv_mm_s_low"] and r["ppv_mm_s_high"] > one["ppv_mm_s_high"]
    assert {(r["speed_kmh"], r["height_mm"]) for r in rows} == {(20.0, 1.0), (40.0, 1.0), (20.0, 2.0), (40.0, 2.0)}
    by = {(r["speed_kmh"], r["height_mm"], r["receiver"]): r for r in rows}
    for s in (20.0, 40.0):
        for h in (1.0, 2.0):
            ppv = [by[(s, h, n)]["ppv_mm_s"] for n in receivers]
            assert all(b < a for a, b in zip(ppv, ppv[1:]))  # decays with distance, as the mobilities do
        for n in receivers:
            assert by[(s, 2.0, n)]["ppv_mm_s"] > by[(s, 1.0, n)]["ppv_mm_s"]
    with open(out / "table.csv") as fh:
        table = list(csv.reader(fh))
    assert table[0] == ["height_mm", "receiver", "ppv_mm_s_at_20_kmh", "ppv_mm_s_at_40_kmh"]
    assert float(table[1][2]) == pytest.approx(by[(20.0, 1.0, receivers[0])]["ppv_mm_s"], rel=1e-3)
    with open(out / "study.csv") as fh:
        written = list(csv.DictReader(fh))
    assert len(written) == len(rows) and float(written[0]["ppv_mm_s_high"]) > float(written[0]["ppv_mm_s_low"])
    assert (out / "study.png").stat().st_size > 10_000


def test_grid_parsing():
    assert parse_grid("20:80:10", "--speeds") == [20, 30, 40, 50, 60, 70, 80]
    assert parse_grid("0.5,1,2", "--heights") == [0.5, 1.0, 2.0]
    for bad in ("", "80:20:10", "20:80:0", "a,b", "-1,2"):
        with pytest.raises(ValueError, match="--speeds"):
            parse_grid(bad, "--speeds")


@pytest.mark.parametrize("argv, needle", [
    (["--speeds", ""], "--speeds"),
    (["--heights", "80:20:5"], "--heights"),
    (["--speeds", "500"], "--speeds"),
    (["--heights", "60"], "height"),
    (["--site", "no_such_site"], "no_such_site"),
    (["--vehicle", "no_such_tram"], "no_such_tram"),
    (["--workers", "0"], "--workers"),
])
def test_bad_input_is_a_one_line_error(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_mobility_missing_the_band_is_warned(tmp_path, capsys):
    f = np.fft.rfftfreq(4096, 1 / 2048)
    coh = np.where((f > 30) & (f < 60), 0.99, 0.2)[None, :]
    Mobility(f, 1e-8 * np.ones((1, f.size), complex), coh, ["r/z"], 5, 2048.0).save(tmp_path / "m.npz")
    assert main(["--speeds", "30", "--mobility", str(tmp_path / "m.npz"), "--no-interval"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "r/z" in err and "10–80 Hz" in err and "30" in err
