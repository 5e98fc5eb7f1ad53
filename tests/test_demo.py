"""The README's main job end to end on the simulated world: five processes over DDS, a bag, the
speed of each tram from its axle impacts beside the world's truth, the prediction beside the
measurement (errors reported, not asserted small), and the defect inferred beside the true one.
railvib is told nothing of the world's defect, ground or loads: the site file's defect is a guess
(1.5 mm), the world's is 1 mm (config/worlds/tram_line_seed.yaml)."""
import json
import math
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def test_railvib_demo_end_to_end(ros_env, tmp_path):
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "demo", "--out", str(tmp_path / "demo")], env=ros_env,
                         cwd=ROOT, capture_output=True, text=True, timeout=480)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    d = tmp_path / "demo"
    events = [json.loads(x) for x in (d / "alarms.jsonl").read_text().splitlines()]
    truth = [json.loads(x) for x in (d / "live_truth.jsonl").read_text().splitlines()]
    truth = [t for t in truth if t.get("kind") == "passage"]
    # alarms: DIN 4150-2 warnings for each tram at the track edge, each episode cleared
    alarms = [e["msg"] for e in events if e["topic"] == "/railvib/alarms"]
    edge = [a for a in alarms if a["standard"] == "DIN 4150-2" and a["sensor_id"] == "track_edge" and a["source"] == 0]
    assert [a["severity"] for a in edge] == [1, 3] * len(truth)   # WARNING, CLEAR per tram
    # passages: the speed from the axle impacts within 3 % of the world's, the vehicle identified
    final = {}
    for e in events:
        if e["topic"] == "/railvib/passages":
            final[e["msg"]["passage_id"]] = e["msg"]
    passages = sorted(final.values(), key=lambda m: m["start"]["sec"] + 1e-9 * m["start"]["nanosec"])
    assert len(truth) == 2 and len(passages) == len(truth)
    for p, t in zip(passages, truth):
        assert p["speed_method"] == "axle_spacing" and p["vehicle"] == "t2006"
        assert p["speed"] * 3.6 == pytest.approx(t["speed_kmh"], rel=0.03)
        # predicted beside measured at every receiver by the comparator (the site's guessed 1.5 mm
        # over-predicts: the errors are reported, not asserted small), consistent with the values
        for s in p["sensors"]:
            assert s["predicted_ppv"] is not None and s["measured_ppv"] is not None
            assert s["ppv_error_db"] == pytest.approx(20 * math.log10(s["predicted_ppv"] / s["measured_ppv"]), abs=1e-6)
            assert s["measured_vdb"] is not None and s["vdb_error_db"] is not None
            # ... and the prediction's 90 % interval (railvib.prediction.uncertainty), published live
            assert s["interval_confidence"] == 0.9 and s["interval_largest_source"]
            assert 0 < s["predicted_ppv_low"] < s["predicted_ppv_high"]
            assert s["predicted_kb_fmax_low"] < s["predicted_kb_fmax_high"] and s["predicted_vdb_low"] < s["predicted_vdb_high"]
            assert s["measured_ppv_inside_interval"] == (s["predicted_ppv_low"] <= s["measured_ppv"] <= s["predicted_ppv_high"])
    forces = [e["msg"] for e in events if e["topic"] == "/railvib/forces"]
    assert len(forces) == len(truth) and all(len(f["wheelsets"]) == 6 and f["rails"] == "both" for f in forces)
    assert [round(f["speed"], 6) for f in forces] == [round(p["speed"], 6) for p in passages]  # predicted at the estimate
    assert out.stdout.count("100.000 %") == 4   # bag completeness of the four sensors
    # the live defect watch (every 2 passages) made one estimate of the world's 1 mm, kept on disk
    (live_est,) = [json.loads(x) for x in (d / "defect_estimates.jsonl").read_text().splitlines()]
    assert live_est["passages"] == 2 and live_est["height_m"] == pytest.approx(1e-3, rel=0.25)
    # after the campaign: the defect inferred from 8 passages beside the true 1 mm
    inv = json.loads((d / "invert.json").read_text())
    assert inv["passages"] >= 5
    assert inv["defect"]["height_mm"] == pytest.approx(1.0, rel=0.15)
    assert inv["defect"]["height_mm_low"] <= 1.0 <= inv["defect"]["height_mm_high"]
    cmp_ = json.loads((d / "comparison.json").read_text())
    assert set(cmp_) == {"assumed", "inferred"} and "foundation/z" in cmp_["inferred"]["error_stats"]
    assert "dB" in out.stdout and "inferred:" in out.stdout and "true:" in out.stdout
    assert (d / "analysis.png").stat().st_size > 50_000 and (d / "mobility.png").stat().st_size > 20_000
    # the bag analyzed offline finds the same passages (same ids: the bag names its campaign) and peaks
    from railvib.analyze import analyze_bag
    from railvib.evaluation import EvaluationSettings
    bag = next((d / "demo").iterdir())
    offline = analyze_bag(bag, EvaluationSettings())
    assert [p["passage_id"] for p in offline["passages"]] == [p["passage_id"] for p in passages]
    # a receiver whose table verdict differs from its day line's has a note saying why (issue 23 item 12)
    day = {f"{pv['sensor_id']}/{a}": x["verdict"] for pv in offline["periods"] if pv["period"] == "day"
           for a, x in pv["axes"].items()}
    differ = sorted(n for n, c in offline["channels"].items() if n in day and c["din4150_2"]["verdict"] != day[n])
    assert sorted(x.split(":")[0] for x in offline["din4150_2_verdict_notes"]) == differ
    live_rows = {(s["sensor_id"], s["axis"]): s["measured_ppv"] for s in passages[0]["sensors"]}
    for sid, axis, ppv, _kb in offline["passages"][0]["sensors"]:
        assert ppv == pytest.approx(live_rows[(sid, axis)], rel=1e-9)
    # ... and reproduces the live comparison from the recorded forces (railvib analyze BAG --site)
    from railvib.prediction.site import load_site
    offline = analyze_bag(bag, EvaluationSettings(), site=load_site(d / "site.yaml"))
    comp = {c["passage_id"]: c for c in offline["comparison"]["passages"]}
    assert set(comp) == {p["passage_id"] for p in passages}
    for p in passages:
        live = {f"{s['sensor_id']}/{s['axis']}": s["ppv_error_db"] for s in p["sensors"]}
        for r in comp[p["passage_id"]]["receivers"]:
            assert r["error_db"]["ppv"] == pytest.approx(live[r["receiver"]], abs=1e-6)
