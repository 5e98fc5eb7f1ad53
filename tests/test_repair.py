"""``railvib repair`` (railvib.prediction.repair): the DIN 4150-2/-3 aggregation over a line's
traffic checked by hand, line-file validation, and one small line simulated end to end (the
ranking, the repaired track, the JSON/CSV contract)."""
import contextlib
import copy
import csv
import io
import json
import math
import pathlib

import numpy as np
import pytest
import yaml

from railvib.config import ConfigError
from railvib.prediction import repair
from railvib.cli.repair import main as repair_main
from railvib.prediction.repair import TrafficClass, kb_ftr_passages, load_line, period_assessment, receiver_assessment

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_SITE = ROOT / "config" / "sites" / "seed001_like.yaml"
SEED_MOBILITY = ROOT / "config" / "sites" / "seed001_like_mobility.npz"
DAY_S, NIGHT_S = 16 * 3600.0, 8 * 3600.0
#: DIN 4150-3 Table 1, line 2, foundation [mm/s] at 1, 10, 50, 100 Hz (the guideline table)
LINE2_FOUNDATION = ([1.0, 10.0, 50.0, 100.0], [5.0, 5.0, 15.0, 20.0])


# --------------------------------------------------------------------------- aggregation by hand


def test_kb_ftr_of_passages_by_hand():
    # night, 120 passages of KB_Fmax 0.4, one 30 s cycle each: sqrt(120 · 30 · 0.16 / 28800) = sqrt(0.02)
    assert kb_ftr_passages([0.4], [120], "night") == pytest.approx(math.sqrt(0.02), rel=1e-12)
    # the same as the one-class form KB_FTm · sqrt(n/120) with n = 120 / 8 h = 15 per hour
    assert kb_ftr_passages([0.4], [120], "night") == pytest.approx(0.4 * math.sqrt(15 / 120), rel=1e-12)
    # cycles at or below 0.1 count as 0: 500 more passages of 0.1 change nothing
    assert kb_ftr_passages([0.4, 0.1], [120, 500], "night") == pytest.approx(math.sqrt(0.02), rel=1e-12)
    # day, three classes: sqrt((100 · 30 · 0.3² + 28 · 30 · 0.2² + 0) / 57600)
    hand = math.sqrt((100 * 30 * 0.09 + 28 * 30 * 0.04) / DAY_S)
    assert kb_ftr_passages([0.3, 0.2, 0.05], [100, 28, 50], "day") == pytest.approx(hand, rel=1e-12)
    assert kb_ftr_passages([], [], "day") == 0.0
    # more passages than 30 s cycles in the period cannot be
    with pytest.raises(ValueError):
        kb_ftr_passages([0.4], [961], "night")


def test_period_verdicts_follow_the_procedure():
    # residential, surface tram, night: A_u = 0.1 · 1.5, A_r = 0.05 · 1.5 (Table 1 × 1.5)
    a = period_assessment([0.4], [120], "night", "residential", "surface_tram")
    assert (a["a_u"], a["a_r"]) == (pytest.approx(0.15), pytest.approx(0.075))
    assert a["kb_fmax"] == 0.4 and a["kb_ftr"] == pytest.approx(math.sqrt(0.02))
    assert a["verdict"] == "not met"                       # 0.141 > A_r 0.075
    few = period_assessment([0.4], [20], "night", "residential", "surface_tram")
    assert few["kb_ftr"] == pytest.approx(math.sqrt(20 * 30 * 0.16 / NIGHT_S))  # 0.0577 <= 0.075
    assert few["verdict"] == "met"
    assert period_assessment([0.14, 0.05], [900, 60], "night", "residential", "surface_tram")["verdict"] == "met"
    # a class without passages does not set KB_Fmax
    assert period_assessment([5.0, 0.1], [0, 10], "night", "residential", "surface_tram")["kb_fmax"] == 0.1
    assert period_assessment([0.7], [1], "night", "residential", "surface_tram")["investigate"] is True


def test_exceedances_per_day_by_hand():
    t30, t40, t50 = ("t2006", 30.0), ("t2006", 40.0), ("t2006", 50.0)
    metrics = {t30: {"ppv_mm_s": 11.0, "dominant_frequency_hz": 30.0, "kb_fmax": 0.5},   # limit 10 → exceeds
               t40: {"ppv_mm_s": 11.0, "dominant_frequency_hz": 50.0, "kb_fmax": 0.5},   # limit 15 → below
               t50: {"ppv_mm_s": 6.0, "dominant_frequency_hz": math.nan, "kb_fmax": 0.2}}  # lowest 5 → exceeds
    traffic = {"day": [TrafficClass("t2006", 30 / 3.6, 60.0), TrafficClass("t2006", 40 / 3.6, 60.0)],
               "night": [TrafficClass("t2006", 30 / 3.6, 10.0), TrafficClass("t2006", 50 / 3.6, 5.0)]}
    a = receiver_assessment(metrics, traffic, 2, "foundation", "short_term", "residential", "surface_tram")
    assert a["exceedances_per_day"] == 60 + 10 + 5
    assert a["day"]["kb_ftr"] == pytest.approx(math.sqrt(120 * 30 * 0.25 / DAY_S))
    assert a["night"]["kb_ftr"] == pytest.approx(math.sqrt((10 * 30 * 0.25 + 5 * 30 * 0.04) / NIGHT_S))
    # line 3 at 40 Hz: 3 + 30/40 · (8 − 3) = 6.75 mm/s; line 1 foundation at 30 Hz: 30 mm/s
    assert repair.exceeds(6.8, 40.0, 3, "foundation", "short_term") == (True, pytest.approx(6.75))
    assert repair.exceeds(29.0, 30.0, 1, "foundation", "short_term") == (False, pytest.approx(30.0))
    assert repair.exceeds(19.0, 80.0, 2, "floor_slab", "short_term") == (False, pytest.approx(20.0))


def test_exceedance_range_by_hand():
    """Ten draws per class: all ten above the guideline (certain: ≥ 95 % of the draws), five (possible:
    > 5 %), none; 60, 20 and 7 passages a day. Certain 60, central 60 + 20 (the central PPVs), possible
    80. A repair to 'possible 20, certain 0' removes at least 60 − 20 = 40 and at most 80."""
    t30, t40, t50 = ("t2006", 30.0), ("t2006", 40.0), ("t2006", 50.0)
    draws = lambda ppv: {"ppv_mm_s": ppv, "dominant_frequency_hz": [30.0] * len(ppv), "kb_fmax": [0.1] * len(ppv)}  # noqa: E731
    metrics = {t30: {"ppv_mm_s": 12.0, "dominant_frequency_hz": 30.0, "kb_fmax": 0.1, "samples": draws([11.0] * 10)},
               t40: {"ppv_mm_s": 10.5, "dominant_frequency_hz": 30.0, "kb_fmax": 0.1,
                     "samples": draws([11.0] * 5 + [9.0] * 5)},
               t50: {"ppv_mm_s": 9.0, "dominant_frequency_hz": 30.0, "kb_fmax": 0.1, "samples": draws([9.0] * 10)}}
    traffic = {"day": [TrafficClass("t2006", 30 / 3.6, 60.0), TrafficClass("t2006", 40 / 3.6, 20.0)],
               "night": [TrafficClass("t2006", 50 / 3.6, 7.0)]}
    a = receiver_assessment(metrics, traffic, 2, "foundation", "short_term", "residential", "surface_tram")
    assert a["exceedances_per_day"] == 80 and a["exceedances_per_day_range"] == [60, 80]
    after = {"exceedances_per_day": 0.0, "exceedances_per_day_range": [0.0, 20.0]}
    b = repair._benefit(a, after)
    assert b["exceedances_removed_per_day_range"] == [40, 80] and b["benefit"] == "certain"
    assert repair._benefit({"exceedances_per_day_range": [0.0, 30.0]}, after)["benefit"] == "uncertain"
    assert repair._benefit({"exceedances_per_day_range": [0.0, 0.0]}, after)["benefit"] == "none"
    assert repair._benefit(a, {"exceedances_per_day": 0.0}) == {}        # no interval


# --------------------------------------------------------------------------- line files


def _site(tmp, name, kind, height_mm):
    p = tmp / f"{name}.yaml"
    p.write_text(yaml.safe_dump({
        "site": name, "din4150_3_line": 2, "defect": {"id": name, "type": kind, "height_mm": height_mm},
        "mobility_file": str(SEED_MOBILITY),
        "receivers": [{"sensor_id": s, "axis": "z", "location": "foundation"}
                      for s in ("track_edge", "sidewalk", "foundation")]}))
    return p


BASE_LINE = {
    "line": "test_line", "track": "ballasted",
    "din4150_2": {"area": "residential", "source": "surface_tram"},
    "traffic": {"day": [{"vehicle": "t2006", "passages": 40, "speeds_kmh": [20, 40]}],
                "night": [{"vehicle": "t2006", "passages": 8, "speeds_kmh": [40]}]},
    "repairs": {"replace": {"label": "replace joint", "residual_mm": 0}},
    "sites": [{"file": "small.yaml", "repair": "replace",
               "estimate": {"type": "step_up", "height_mm": 1.0, "height_mm_low": 0.8, "height_mm_high": 1.25}},
              {"file": "big.yaml", "repair": "replace"}],
}


def _line(tmp, doc, name="line.yaml"):
    _site(tmp, "small", "step_up", 1.0)
    _site(tmp, "big", "step_up", 3.0)
    p = tmp / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_shipped_lines_load():
    paths = sorted((ROOT / "config" / "lines").glob("*.yaml"))
    assert paths
    for p in paths:
        line = load_line(p)
        assert line.sites and line.passages_per_day() > 0
    ex = load_line(ROOT / "config" / "lines" / "example_line.yaml")
    assert [c.key for c in ex.traffic["night"]] == [("t2006", 30.0), ("t2006", 40.0), ("t2006", 50.0)]
    assert [c.passages for c in ex.traffic["night"]] == pytest.approx([8, 8, 8])
    assert sum(c.passages for c in ex.traffic["day"]) == pytest.approx(128)
    weld = next(s for s in ex.sites if s.site.name == "line4_w7_weld")
    assert weld.defect_source == "estimate" and set(weld.defects) == set(repair.STATES)
    assert weld.defects["repaired"].height_m == pytest.approx(0.2e-3)


def test_line_loads_with_its_defaults(tmp_path):
    line = load_line(_line(tmp_path, BASE_LINE))
    assert (line.area, line.source, line.duration) == ("residential", "surface_tram", "short_term")
    small, big = line.sites
    assert small.defects["as_is"].height_m == pytest.approx(1e-3) and small.defect_source == "estimate"
    assert small.defects["as_is_low"].height_m == pytest.approx(0.8e-3)
    assert big.defects["repaired"].kind == "none" and set(big.defects) == {"as_is", "repaired"}
    assert [c.passages for c in line.traffic["day"]] == [20.0, 20.0]


def _mutate(path, value):
    def f(doc):
        *head, last = path
        node = doc
        for k in head:
            node = node[k]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value
    return f


_DELETE = object()


BAD_LINES = [
    (_mutate(("sites", 1, "file"), "no_such_site.yaml"), "sites[1].file"),
    (_mutate(("traffic", "day", 0, "vehicle"), "no_such_tram"), "traffic.day[0].vehicle"),
    (_mutate(("traffic", "night", 0, "passages"), -3), "traffic.night[0].passages"),
    (_mutate(("traffic", "day", 0, "speeds_kmh"), [20, -5]), "traffic.day[0].speeds_kmh[1]"),
    (_mutate(("traffic", "day", 0, "speed_range_kmh"), [20, 40]), "traffic.day[0].speeds_kmh"),
    (_mutate(("traffic", "night", 0, "passages"), 961), "traffic.night"),
    (_mutate(("sites", 0, "repair"), "polish"), "sites[0].repair"),
    (_mutate(("repairs", "replace", "residual_mm"), 1.5), "sites[0].repair"),
    (_mutate(("sites", 0, "estimate", "height_mm_low"), 1.2), "sites[0].estimate.height_mm_low"),
    (_mutate(("din4150_2", "area"), "downtown"), "din4150_2.area"),
    (_mutate(("din4150_3",), {"duration": "long_term"}), "din4150_3.duration"),
    (_mutate(("sites",), []), "sites"),
    (_mutate(("line",), _DELETE), "line"),
    (_mutate(("trafic",), {}), "trafic"),
]


@pytest.mark.parametrize("change, field", BAD_LINES, ids=[f for _, f in BAD_LINES])
def test_bad_line_file_names_file_and_field(tmp_path, change, field):
    doc = copy.deepcopy(BASE_LINE)
    change(doc)
    p = _line(tmp_path, doc)
    with pytest.raises(ConfigError) as info:
        load_line(p)
    assert info.value.path == str(p) and info.value.field == field
    assert str(p) in str(info.value) and f"'{field}'" in str(info.value)


def test_cli_bad_line_is_a_one_line_error(tmp_path, capsys):
    from railvib.cli import main as railvib_main
    doc = copy.deepcopy(BASE_LINE)
    doc["traffic"]["day"][0]["vehicle"] = "no_such_tram"
    p = _line(tmp_path, doc)
    assert railvib_main(["repair", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and "traffic.day[0].vehicle" in err[0] and "no_such_tram" in err[0]


# --------------------------------------------------------------------------- a small line, simulated


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Two seed-like sites, step-up 1 mm (with an estimate's interval) and 3 mm, both repaired to
    plain track; `railvib repair --json --out` on two workers."""
    tmp = tmp_path_factory.mktemp("repair")
    p = _line(tmp, BASE_LINE)
    out = tmp / "out"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = repair_main([str(p), "--json", "--out", str(out), "--workers", "2", "--samples", "10"])
    assert rc == 0, stderr.getvalue()
    with open(out / "passages.csv") as fh:
        passages = list(csv.DictReader(fh))
    return json.loads(stdout.getvalue()), out, passages, stderr.getvalue()


def _classes(passages, site, state, receiver):
    return [r for r in passages if r["site"] == site and r["state"] == state and r["receiver"] == receiver]


def test_three_times_higher_defect_ranks_first(run):
    doc, _, passages, _ = run
    big, small = doc["repairs"]
    assert (big["site"], big["rank"], small["site"], small["rank"]) == ("big", 1, "small", 2)
    assert big["exceedances_removed_per_day"] > small["exceedances_removed_per_day"] or (
        big["exceedances_removed_per_day"] == small["exceedances_removed_per_day"]
        and max(big["kb_ftr_reduction_day"], big["kb_ftr_reduction_night"])
        > max(small["kb_ftr_reduction_day"], small["kb_ftr_reduction_night"]))
    # every receiver, every class: the 3 mm defect gives more than the 1 mm one
    for rec in ("track_edge/z", "sidewalk/z", "foundation/z"):
        b = {r["speed_kmh"]: r for r in _classes(passages, "big", "as_is", rec)}
        s = {r["speed_kmh"]: r for r in _classes(passages, "small", "as_is", rec)}
        for v in b:
            assert float(b[v]["ppv_mm_s"]) > float(s[v]["ppv_mm_s"])
            assert float(b[v]["kb_fmax"]) > float(s[v]["kb_fmax"])
        for period in ("day", "night"):
            kb_big, kb_small = (r["receivers"][rec]["before"][period]["kb_ftr"] for r in (big, small))
            assert kb_big > kb_small


def test_figures_by_hand_from_the_passages(run):
    """Exceedances and KB_FTr of the table recomputed from the per-class PPV, dominant frequency and
    KB_Fmax (passages.csv) with the guideline table and the KB_FTr formula."""
    doc, _, passages, _ = run
    for row in doc["repairs"]:
        rec = row["worst_receiver"]
        for state, suffix in (("as_is", "before"), ("repaired", "after")):
            cls = _classes(passages, row["site"], state, rec)
            assert len(cls) == 2  # 20 and 40 km/h
            exc = 0.0
            acc = {"day": 0.0, "night": 0.0}
            for c in cls:
                limit = np.interp(float(c["dominant_frequency_hz"]), *LINE2_FOUNDATION)
                n_day, n_night = float(c["passages_day"]), float(c["passages_night"])
                if float(c["ppv_mm_s"]) > limit:
                    exc += n_day + n_night
                kb = float(c["kb_fmax"])
                kb2 = kb * kb if kb > 0.1 else 0.0
                acc["day"] += n_day * 30 * kb2
                acc["night"] += n_night * 30 * kb2
            assert row[f"exceedances_per_day_{suffix}"] == pytest.approx(exc)
            assert row[f"kb_ftr_day_{suffix}"] == pytest.approx(math.sqrt(acc["day"] / DAY_S), rel=1e-4)
            assert row[f"kb_ftr_night_{suffix}"] == pytest.approx(math.sqrt(acc["night"] / NIGHT_S), rel=1e-4)
    big = doc["repairs"][0]
    assert big["exceedances_per_day_before"] > 0  # the 3 mm step exceeds at the track edge


def test_repair_to_zero_leaves_no_exceedance(run):
    doc, _, passages, _ = run
    plain = [float(r["ppv_mm_s"]) for r in passages if r["state"] == "repaired"]
    assert plain and max(plain) < min(LINE2_FOUNDATION[1])  # plain track below the lowest guideline, 5 mm/s
    for row in doc["repairs"]:
        assert row["repair"]["defect_after"] == "none"
        assert row["exceedances_per_day_after"] == 0
        for r in row["receivers"].values():
            assert r["after"]["exceedances_per_day"] == 0
            assert r["after"]["day"]["verdict"] == r["after"]["night"]["verdict"] == "met"
        for c in row["now_met"]:
            assert (c["before"], c["after"]) == ("not met", "met")
            assert row["receivers"][c["receiver"]]["before"][c["period"]]["verdict"] == "not met"


def test_interval_of_an_estimate_brackets_the_figures(run):
    doc, _, _, _ = run
    small = next(r for r in doc["repairs"] if r["site"] == "small")
    iv = small["interval"]
    assert (iv["height_mm_low"], iv["height_mm_high"]) == (0.8, 1.25)
    for key in ("kb_ftr_day", "kb_ftr_night"):
        lo, hi = iv[f"{key}_before"]
        assert lo < small[f"{key}_before"] < hi
    assert next(r for r in doc["repairs"] if r["site"] == "big")["interval"] is None


def test_json_and_csv_contract(run):
    doc, out, passages, err = run
    assert {"repairs", "line", "file", "settings", "traffic", "passages_per_day", "simulations", "elapsed_s",
            "warnings"} <= set(doc)
    assert doc["passages_per_day"] == 48 and doc["settings"]["area"] == "residential"
    # distinct passages: 2 speeds × (small: as is, low, high; big: as is; one plain track for both)
    assert doc["simulations"] == 2 * 5
    fields = {"rank", "site", "site_file", "defect", "repair", "worst_receiver", "exceedances_per_day_before",
              "exceedances_per_day_after", "exceedances_removed_per_day", "kb_ftr_day_before", "kb_ftr_day_after",
              "kb_ftr_night_before", "kb_ftr_night_after", "kb_ftr_reduction_day", "kb_ftr_reduction_night",
              "din4150_2_day_before", "din4150_2_day_after", "din4150_2_night_before", "din4150_2_night_after",
              "verdict_changes", "now_met", "interval", "receivers"}
    for k, row in enumerate(doc["repairs"], 1):
        assert fields <= set(row) and row["rank"] == k
        assert set(row["defect"]) >= {"type", "height_mm", "length_mm", "height_mm_low", "height_mm_high", "source"}
        assert set(row["repair"]) >= {"name", "label", "residual_mm", "defect_after"}
        assert row["exceedances_removed_per_day"] == pytest.approx(
            row["exceedances_per_day_before"] - row["exceedances_per_day_after"])
        # the interval (10 draws a class): certain <= central <= possible, before and after
        for when in ("before", "after"):
            lo, hi = row[f"exceedances_per_day_{when}_range"]
            assert lo <= row[f"exceedances_per_day_{when}"] <= hi
        assert row["benefit"] in ("certain", "uncertain", "none")
    assert "repair: 10/10 passages simulated" in err
    with open(out / "repairs.csv") as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0]) == list(repair._CSV_KEYS)
    assert [r["site"] for r in table] == [r["site"] for r in doc["repairs"]]
    assert float(table[0]["kb_ftr_day_before"]) == pytest.approx(doc["repairs"][0]["kb_ftr_day_before"], rel=1e-5)
    # every (site, state, class, receiver): small 4 states (as is, repaired, low, high), big 2; 2 classes; 3 receivers
    assert len(passages) == (4 + 2) * 2 * 3
    for p in passages:
        assert float(p["ppv_mm_s_low"]) < float(p["ppv_mm_s_high"]) and 0 <= float(p["exceeded_share"]) <= 1
    md = (out / "repairs.md").read_text().splitlines()
    assert md[0].startswith("| rank | site |") and len(md) == 2 + len(doc["repairs"])
    text = repair.format_table(doc["repairs"]).splitlines()
    assert text[0].split()[:2] == ["rank", "site"]
    assert text[2].split()[:2] == ["1", "big"] and text[3].split()[:2] == ["2", "small"]
    assert "small: over the height's interval 0.8–1.25 mm" in text[4]
