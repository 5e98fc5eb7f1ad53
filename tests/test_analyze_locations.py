"""``railvib analyze REC.csv --locations geo=top_floor,...``: each channel judged by DIN 4150-3 at its
own location (the guideline values of DIN 4150-3 Table 1, line 2, short-term: foundation 5 mm/s below
10 Hz, top floor 15 mm/s at every frequency, the top floor's vertical axis not judged), the table sorted
with a location column; bad values one line, exit 2."""
from __future__ import annotations

import json

import pytest

from railvib.cli.analyze import main
from tests.helpers.records import burst, write_csv


@pytest.fixture
def record(tmp_path):
    t, v = burst(1024.0, 12.0, 4e-3, f_hz=8.0, at_s=6.0, noise_m_s=0.0)
    # columns out of alphabetical order: the table sorts them
    return write_csv(tmp_path / "r.csv", t, {"zz_z": v, "geo_z": 2 * v, "geo_x": 3 * v})


def test_each_channel_is_judged_at_its_own_location(record, capsys):
    assert main([str(record), "--json", "--locations", "geo=top_floor"]) == 0
    ch = json.loads(capsys.readouterr().out)["channels"]
    assert ch["geo_x"]["din4150_3"]["limit_mm_s"] == pytest.approx(15.0)        # top floor, horizontal
    assert ch["geo_x"]["din4150_3"]["utilisation"] == pytest.approx(12.0 / 15.0, rel=1e-3)
    assert ch["geo_z"]["din4150_3"]["verdict"] == "not judged"                   # top floor, vertical
    assert ch["zz_z"]["din4150_3"]["limit_mm_s"] == pytest.approx(5.0)          # --location: foundation
    assert ch["zz_z"]["din4150_3"]["utilisation"] == pytest.approx(4.0 / 5.0, rel=1e-3)


def test_one_channel_by_its_name(record, capsys):
    assert main([str(record), "--json", "--locations", "geo_z=floor_slab"]) == 0
    ch = json.loads(capsys.readouterr().out)["channels"]
    assert ch["geo_z"]["din4150_3"]["limit_mm_s"] == pytest.approx(20.0)        # floor slab, vertical: 20 mm/s
    assert ch["geo_x"]["din4150_3"]["limit_mm_s"] == pytest.approx(5.0)


def test_the_table_is_sorted_and_names_each_location(record, capsys):
    assert main([str(record), "--locations", "geo=top_floor"]) == 0
    lines = capsys.readouterr().out.splitlines()
    hdr = next(i for i, ln in enumerate(lines) if ln.startswith("channel"))
    assert lines[hdr].split()[:2] == ["channel", "location"]
    rows = [ln.split() for ln in lines[hdr + 1:hdr + 4]]
    assert [r[:3] for r in rows[:2]] == [["geo_x", "top", "floor"], ["geo_z", "top", "floor"]]
    assert rows[2][:2] == ["zz_z", "foundation"]


@pytest.mark.parametrize("value, message", [
    ("nope=top_floor", "--locations nope: no channel or sensor of that name"),
    ("geo=roof", "--locations geo=roof: expected a DIN 4150-3 location, one of foundation, top_floor, floor_slab"),
    ("geo", "--locations 'geo': expected CHANNEL=LOCATION"),
])
def test_bad_locations_one_line_exit_2(record, capsys, value, message):
    assert main([str(record), "--locations", value]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_locations_are_refused_for_a_bag(tmp_path, capsys):
    (tmp_path / "bag").mkdir()
    assert main([str(tmp_path / "bag"), "--locations", "geo=top_floor"]) == 2
    err = capsys.readouterr().err
    assert "--locations apply to CSV and WAV records" in err and err.count("\n") == 1, err


def test_fuzz_locations_texts_are_parsed_or_refused_with_a_value_error():
    """Any --locations text: {channel: location} of known channels and locations, or a ValueError."""
    from hypothesis import given, settings, strategies as st
    from railvib.analyze import parse_locations
    channels = ["geo_x", "geo_z", "zz_z", "a/z"]
    word = st.sampled_from(["geo", "geo_x", "zz", "a", "a/z", "top_floor", "foundation", "floor_slab", "", "x"])
    text = st.one_of(st.text(max_size=40), st.lists(st.tuples(word, word).map("=".join), min_size=1, max_size=3)
                     .map(",".join))

    @settings(deadline=None, max_examples=300)
    @given(text)
    def check(t):
        try:
            out = parse_locations(t, channels)
        except ValueError as exc:
            assert str(exc).startswith("--locations") and "\n" not in str(exc)
            return
        assert set(out) <= set(channels) and set(out.values()) <= {"foundation", "top_floor", "floor_slab"}
    check()
